"""argparse value types that refuse bad numbers where they enter, with a one-line error.

argparse turns the ArgumentTypeError into `corral X: error: argument --Y: ...`, exit 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

MAX_SYSTEM_ID = 254  # MAVLink ids run 1..255; 255 is the ground station's by convention
MAX_SEED = 2**63 - 1  # numpy's SeedSequence takes any non-negative integer; keep it an int64


def int_in(low: int, high: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is outside {low}..{high}")
        return value
    return parse


def finite_float(low: float, high: float = math.inf,
                 low_inclusive: bool = True) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        too_low = value < low if low_inclusive else value <= low
        if too_low or value > high:
            bound = ">=" if low_inclusive else ">"
            raise argparse.ArgumentTypeError(f"{value:g} must be {bound} {low:g}"
                                             + (f" and <= {high:g}" if high < math.inf else ""))
        return value
    return parse
