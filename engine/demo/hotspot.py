"""The depth of field of confocal imaging on a real rig (the design note's hot spot).

A point ``delta`` in front of the focal plane, seen by camera c through reference pixel x, is
lit by projector j's ray that meets the focal plane at ``x - mu (c_j - c_c)`` (plane +
parallax with mu = delta / (Z - delta)). Its normalised confocal response is ``(1 - f) W q``,
with q the fraction of the non-coaxial projectors whose ray lands in the tile x is extracted
with, averaged over the extraction positions inside a tile.
"""

from __future__ import annotations

import numpy as np

from engine.calib.structure import Calibration


def tile_fraction(calibration: Calibration, camera: int, delta_mm: np.ndarray, *, tile_px: int,
                  margin_px: int = 0, focal_depth_mm: float = 0.0, samples: int = 24) -> np.ndarray:
    """q(delta) for each offset in ``delta_mm`` (1-D), for square tiles of ``tile_px``."""
    cam = calibration.cameras[camera]
    others = [p for k, p in enumerate(calibration.projectors) if k != cam.coaxial_with]
    offsets = np.array([np.asarray(p.aperture_ref_px) - np.asarray(cam.aperture_ref_px) for p in others])
    z = calibration.focal_distance_mm - focal_depth_mm
    inner = margin_px + (np.arange(samples) + 0.5) / samples * (tile_px - 2 * margin_px)
    xs, ys = np.meshgrid(inner, inner)
    out = []
    for delta in np.atleast_1d(delta_mm):
        mu = delta / (z - delta)
        landed = []
        for d_col, d_row in -mu * offsets:
            bx, by = xs + d_col, ys + d_row
            landed.append((bx >= 0) & (bx < tile_px) & (by >= 0) & (by < tile_px))
        out.append(np.mean(landed))
    return np.array(out)


def full_width_half_max(x: np.ndarray, y: np.ndarray) -> float:
    """FWHM of a single-peaked profile sampled at increasing ``x`` (linear interpolation)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    peak = int(np.nanargmax(y))
    half = y[peak] / 2.0

    def crossing(indices):
        prev = peak
        for i in indices:
            if y[i] < half:
                return x[prev] + (half - y[prev]) * (x[i] - x[prev]) / (y[i] - y[prev])
            prev = i
        return np.nan

    return float(crossing(range(peak + 1, len(x))) - crossing(range(peak - 1, -1, -1)))
