"""The companion's vision: detect the target boat, track it, and say where it is.

The paper's pipeline (Sec. 4.1, Fig. 5): a slow, robust detector (FAST keypoints, SIFT
descriptors, PROSAC) finds the target against a reference image; a fast mean-shift
colour tracker follows it; Switch A hands over between them; range comes from a scale
table. `pipeline.VisionPipeline` wires them to a `FrameSource` and the runtime's worker.
"""
