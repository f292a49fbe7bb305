"""Display levels that do not lie: percentile auto levels from a bounded sample, and the
share of pixels the levels clip."""

from __future__ import annotations

import numpy as np

AUTO_PERCENTILES = (0.5, 99.5)
SAMPLE_PX = 1 << 16


def sample(image: np.ndarray, *, max_px: int = SAMPLE_PX) -> np.ndarray:
    """Finite values of ``image`` on a regular grid of at most ~``max_px`` pixels (1-D).

    A strided grid, not a random draw: the same image always gives the same levels, and the
    cost stays fixed (~1 ms) however large the frame.
    """
    image = np.asarray(image)
    step = max(1, int(np.ceil(np.sqrt(image.size / max(1, max_px)))))
    grid = image[::step, ::step] if image.ndim == 2 else image.reshape(-1)[::step * step]
    values = grid.reshape(-1)
    if values.dtype.kind == "f":
        values = values[np.isfinite(values)]
    return values


def auto_levels(image: np.ndarray, *, percentiles=AUTO_PERCENTILES,
                max_px: int = SAMPLE_PX) -> tuple[float, float]:
    """``(lo, hi)`` at the given percentiles of the finite pixels of ``image`` (rows, cols).

    An image with no finite pixel gives (0, 1); a flat one ``(v, v + 1)``, so hi > lo always.
    """
    values = sample(image, max_px=max_px)
    if values.size == 0:
        return 0.0, 1.0
    lo, hi = (float(v) for v in np.percentile(values, percentiles))
    if not hi > lo:
        hi = lo + (abs(lo) * 1e-3 if lo else 1.0)
    return lo, hi


def clipped_fraction(image: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """Shares of the finite pixels at or below ``lo`` and at or above ``hi`` (what the
    display draws as black / white with no detail)."""
    values = sample(image)
    if values.size == 0:
        return 0.0, 0.0
    return float(np.mean(values <= lo)), float(np.mean(values >= hi))
