"""The depths of a focal sweep, from the command line's ``A:B:STEP``."""

from __future__ import annotations

import math

import numpy as np

from engine.errors import SacError

MAX_DEPTHS = 1000


def parse_depths(text: str, *, focal_distance_mm: float | None = None, min_count: int = 3) -> np.ndarray:
    """Depths ``A, A + STEP, ... <= B`` (mm, in front of the reference plane) from ``"A:B:STEP"``.

    Parameters
    ----------
    text : ``"A:B:STEP"`` with A < B and STEP > 0 (mm); B is included when it falls on the grid.
    focal_distance_mm : when given, every depth must be less than it (a plane at or beyond the
        focal distance is at or behind the devices).

    Returns
    -------
    (K,) float64, increasing, K >= ``min_count``.
    """
    parts = str(text).split(":")
    if len(parts) != 3:
        raise SacError(f"--depths must be A:B:STEP in mm (e.g. -20:20:2), got {text!r}")
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise SacError(f"--depths must be three numbers A:B:STEP in mm, got {text!r}") from None
    if not all(math.isfinite(v) for v in (start, stop, step)):
        raise SacError(f"--depths must be finite numbers, got {text!r}")
    if step <= 0:
        raise SacError(f"--depths step must be positive (mm), got {step:g} in {text!r}")
    if stop < start or (stop == start and min_count > 1):
        raise SacError(f"--depths needs A < B (from the far depth A to the near depth B), got {text!r}")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    if count < min_count:
        raise SacError(f"--depths {text!r} gives {count} depth(s); a sweep needs at least {min_count}")
    if count > MAX_DEPTHS:
        raise SacError(f"--depths {text!r} gives {count} depths; at most {MAX_DEPTHS} are allowed")
    depths = start + step * np.arange(count)
    # "At" allows for rounding: a rig's focal distance is computed (1200.0000000000007 mm).
    if focal_distance_mm is not None and depths[-1] >= focal_distance_mm - 1e-6:
        raise SacError(f"--depths reaches {depths[-1]:g} mm, at or beyond the focal distance "
                       f"{focal_distance_mm:.1f} mm (depths must be less)")
    return depths
