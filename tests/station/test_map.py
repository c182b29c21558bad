"""The map picture: written, and the boats where a hand calculation puts them."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from companion.geo import LocalFrame
from mission.station.map import AXES_RECT, SIZE_PX, MapScene, boat_colour, draw_map

FRAME = LocalFrame(30.6190, -96.3390)


def _pixel(east_m: float, north_m: float, view: tuple[float, float, float]) -> tuple[int, int]:
    """Row and column of a point: the axes fill AXES_RECT of a SIZE_PX square, the view
    is (east, north, half-width) in metres, image rows grow downwards."""
    e_c, n_c, half = view
    left, bottom, width, height = AXES_RECT
    col = (left + width * (east_m - (e_c - half)) / (2 * half)) * SIZE_PX
    row = (1.0 - (bottom + height * (north_m - (n_c - half)) / (2 * half))) * SIZE_PX
    return round(row), round(col)


def test_boats_are_painted_at_their_reported_positions(tmp_path: Path) -> None:
    # Three boats 12 m apart on a 40 m wide view: a metre is 0.84 * 800 / 40 = 16.8 px.
    spots = {1: (0.0, 0.0), 2: (12.0, 5.0), 3: (-8.0, -10.0)}  # (north, east) m
    boats = []
    for sid, (n, e) in spots.items():
        lat, lon = FRAME.to_lat_lon(n, e)
        boats.append({"system_id": sid, "lat_deg": lat, "lon_deg": lon, "heading_deg": 90.0})
    view = (0.0, 0.0, 20.0)
    path = draw_map(tmp_path / "map.png", MapScene(boats=boats, title="three boats"), FRAME,
                    view)
    img = cv2.imread(str(path))
    assert img is not None and img.shape == (SIZE_PX, SIZE_PX, 3)
    for sid, (n, e) in spots.items():
        row, col = _pixel(e, n, view)
        patch = img[row - 2:row + 3, col - 2:col + 3].reshape(-1, 3)[:, ::-1] / 255.0
        want = np.array(boat_colour(sid))
        # The hull's fill colour at its centre (the hull is ~20 px long here).
        assert np.min(np.abs(patch - want).sum(axis=1)) < 0.1, (sid, patch.mean(axis=0), want)
    # Open water between them is background.
    row, col = _pixel(10.0, -10.0, view)
    assert img[row, col].min() > 200
