"""Switch A (the paper's Fig. 5): detection hands the target to tracking, loss hands it back.

A state machine with no I/O and no clock: the pipeline feeds it frames and detector
results. DETECT asks the detector where to look: a window around the last known
position for the first `WINDOW_TRIES` attempts after a loss (the target is most likely
still near it), then the whole frame. TRACK runs the tracker on every frame; the
detector keeps running beside it, and a detection the track disagrees with (the
tracker followed another boat of the same colour) restarts the track on the detector's
box: colour is fast, the artwork says which boat it is.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from companion.vision.detector import Detection
from companion.vision.hull import Box, centre, grow, inside
from companion.vision.tracker import HueTracker, TrackResult

WINDOW_TRIES = 3
AGREE_HEIGHT_RATIO = 1.4
WINDOW_MARGIN = 1.0
"""The re-detection window: the last box grown by its own size each way."""


class State(enum.Enum):
    DETECT = "detect"
    TRACK = "track"


@dataclass(frozen=True)
class Search:
    """Where the detector should look next: None is the whole frame."""

    window_px: Box | None
    target_height_px: float | None = None
    """How tall the target last looked: the detector's pyramid level comes from it."""


class SwitchA:
    def __init__(self, tracker: HueTracker | None = None) -> None:
        self.tracker = tracker or HueTracker()
        self.state = State.DETECT
        self.last_box: Box | None = None
        self._misses = 0
        self.handovers = 0
        """Detections that started (or restarted) a track."""
        self.losses = 0

    def search(self, shape: tuple[int, ...]) -> Search:
        h, w = shape[:2]
        box = self.tracker.box if self.state is State.TRACK else self.last_box
        if box is None or (self.state is State.DETECT and self._misses >= WINDOW_TRIES):
            return Search(None)
        return Search(grow(box, WINDOW_MARGIN, w, h), float(box[3] - box[1]))

    def on_detection(self, found: Detection | None, image_then: np.ndarray,
                     image_now: np.ndarray | None = None) -> TrackResult | None:
        """A detector result for the frame `image_then`; `image_now` is the newest frame
        (None: the same). A new track starts on the detection's own frame and catches up
        on `image_now` at once; its result is returned (None: no new track)."""
        if found is None:
            if self.state is State.DETECT:
                self._misses += 1
            return None
        if self.state is State.TRACK and self.tracker.box is not None \
                and agree(self.tracker.box, found.box_px, image_then):
            return None  # the track agrees with the artwork: carry on
        if not self.tracker.start(image_then, found.box_px):
            return None
        self.handovers += 1
        self.state = State.TRACK
        self.last_box = found.box_px
        self._misses = 0
        if image_now is not None and image_now is not image_then:
            return self.on_frame(image_now)
        return TrackResult(found.box_px, 1.0, False)

    def on_frame(self, image: np.ndarray) -> TrackResult | None:
        """Track on a new frame (TRACK only); None while detecting."""
        if self.state is not State.TRACK:
            return None
        result = self.tracker.update(image)
        if result.lost:
            self.state = State.DETECT
            self.losses += 1
            self._misses = 0
        else:
            self.last_box = result.box_px
        return result


def agree(track: Box, detected: Box, image: np.ndarray) -> bool:
    """The same target: the detection's centre in the track's box (grown a quarter), and
    heights within `AGREE_HEIGHT_RATIO` (another hull, nearer or farther, looks taller or
    shorter)."""
    h_t, h_d = track[3] - track[1], detected[3] - detected[1]
    return (inside(centre(detected), grow(track, 0.25, image.shape[1], image.shape[0]))
            and 1 / AGREE_HEIGHT_RATIO <= h_t / max(h_d, 1) <= AGREE_HEIGHT_RATIO)

