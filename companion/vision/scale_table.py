"""Range from apparent size: the paper's scale table (Sec. 5, Fig. 9).

Rows of (target image height in px, range in m) measured on frames with ground truth by
`corral vision calibrate`, saved as text:

    # corral scale table: hull box height against range
    # height_px range_m
    212.0 1.00
    107.5 2.00

A pinhole camera sees height h ∝ 1 / range, so the table is interpolated linearly in
1/h, which is exact between rows for a pinhole and carries on past the last rows the
same way (extrapolation along the nearest segment's 1/h law).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HEADER = "# corral scale table: hull box height against range\n# height_px range_m\n"


class ScaleTableError(ValueError):
    pass


@dataclass(frozen=True)
class ScaleTable:
    height_px: tuple[float, ...]
    """Decreasing: nearer targets look taller."""
    range_m: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.height_px) != len(self.range_m) or len(self.height_px) < 2:
            raise ScaleTableError("a scale table needs at least two (height, range) rows")
        h, r = np.array(self.height_px), np.array(self.range_m)
        if not (np.all(np.diff(h) < 0) and np.all(np.diff(r) > 0)):
            raise ScaleTableError("scale table rows must run from near to far: range "
                                  "increasing, height decreasing")

    def range_for(self, height_px: float) -> float:
        """Range (m) of a target `height_px` tall, interpolated in 1/h."""
        if not (math.isfinite(height_px) and height_px > 0):
            raise ValueError(f"image height must be a positive number, not {height_px}")
        inv = 1.0 / np.array(self.height_px)  # increasing
        x = 1.0 / height_px
        if x <= inv[0]:
            i = 0
        elif x >= inv[-1]:
            i = len(inv) - 2
        else:
            i = int(np.searchsorted(inv, x)) - 1
        t = (x - inv[i]) / (inv[i + 1] - inv[i])
        return float(self.range_m[i] + t * (self.range_m[i + 1] - self.range_m[i]))

    def save(self, path: Path) -> None:
        rows = "".join(f"{h:.2f} {r:.3f}\n" for h, r in zip(self.height_px, self.range_m,
                                                             strict=True))
        path.write_text(HEADER + rows, encoding="utf-8")

    @classmethod
    def load(cls, path: Path) -> ScaleTable:
        """Parse a saved table; a bad file is an error naming its line."""
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ScaleTableError(f"{path}: {e}") from None
        heights: list[float] = []
        ranges: list[float] = []
        for n, line in enumerate(text.splitlines(), start=1):
            body = line.split("#", 1)[0].strip()
            if not body:
                continue
            fields = body.split()
            try:
                if len(fields) != 2:
                    raise ValueError
                h, r = float(fields[0]), float(fields[1])
            except ValueError:
                raise ScaleTableError(f"{path}:{n}: expected 'height_px range_m', got "
                                      f"{line.strip()!r}") from None
            if not (math.isfinite(h) and h > 0 and math.isfinite(r) and r > 0):
                raise ScaleTableError(f"{path}:{n}: height and range must be positive, "
                                      f"got {line.strip()!r}")
            if heights and not (h < heights[-1] and r > ranges[-1]):
                raise ScaleTableError(f"{path}:{n}: rows must run from near to far (range "
                                      f"up, height down), got {line.strip()!r} after "
                                      f"{heights[-1]:g} {ranges[-1]:g}")
            heights.append(h)
            ranges.append(r)
        if len(heights) < 2:
            raise ScaleTableError(f"{path}: a scale table needs at least two rows")
        return cls(tuple(heights), tuple(ranges))


DEFAULT_TABLE = Path(__file__).with_name("scale_table.txt")
"""The table `corral vision calibrate` built for the default camera and hull (CAM_* defaults)."""
