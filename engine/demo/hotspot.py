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
from engine.recon.depth_of_field import depth_response


def tile_fraction(calibration: Calibration, camera: int, delta_mm: np.ndarray, *, tile_px: int,
                  margin_px: int = 0, focal_depth_mm: float = 0.0) -> np.ndarray:
    """q(delta) for each offset in ``delta_mm`` (1-D) from the focal plane, for square tiles
    of ``tile_px`` extracted ``margin_px`` inside their edges (``engine.recon.depth_of_field``)."""
    return depth_response(calibration, np.atleast_1d(delta_mm), tile_px=tile_px, camera=camera,
                          margin_px=margin_px, focal_depth_mm=focal_depth_mm)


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


def hot_spot_edge_mm(calibration, camera: int, *, tile_px: int, margin_px: int,
                     q_max: float = 0.02) -> float:
    """The smallest depth offset at which fewer than ``q_max`` of the rays still land in the
    tile (0: none; a pixel just beyond the default edge still sees up to 2 % of its on-plane
    response, the design's depth response, which a residual figure then counts)."""
    deltas = np.linspace(0.5, 100.0, 200)
    q = tile_fraction(calibration, camera, deltas, tile_px=tile_px, margin_px=margin_px)
    below = np.nonzero(q <= q_max)[0] if q_max == 0 else np.nonzero(q < q_max)[0]
    return float(deltas[below[0]]) if below.size else 100.0
