"""The result type of every estimator, and clamping for display.

Estimators return raw, unclamped values (negative excursions included: statistics need them)
with a validity mask and a saturation mask beside them. Clamping is a separate step applied
only to what is shown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Estimate:
    """An image per view (or a combined image) with its masks.

    Attributes
    ----------
    image : (V, rows, cols) or (rows, cols) float32, raw values; 0 where not valid.
    valid : same shape, bool: the value means something (extracted, dark, in the camera's
        view, not saturated, as the estimator requires).
    saturated : same shape, bool: a frame the estimator used was saturated there (such pixels
        are also not valid, never averaged in silently).
    """

    image: np.ndarray
    valid: np.ndarray
    saturated: np.ndarray

    def masked(self, fill: float = np.nan) -> np.ndarray:
        """``image`` with ``fill`` where not valid (float32 copy)."""
        return np.where(self.valid, self.image, np.float32(fill)).astype(np.float32)


def make_estimate(image: np.ndarray, valid: np.ndarray, saturated: np.ndarray) -> Estimate:
    """Build an :class:`Estimate`, excluding saturated pixels and zeroing invalid ones."""
    valid = valid & ~saturated
    with np.errstate(invalid="ignore"):
        valid &= np.isfinite(image)
    image = np.where(valid, image, 0.0).astype(np.float32)
    # a copy: callers must not reach the accumulator's running masks
    return Estimate(image, valid, np.array(saturated, bool))


def clamp_for_display(image: np.ndarray, *, lo: float = 0.0, hi: float | None = None,
                      valid: np.ndarray | None = None) -> np.ndarray:
    """A display copy of ``image``: values below ``lo`` (and above ``hi``) clamped.

    The paper clamps negative confocal excursions to zero for display; the raw values stay in
    the :class:`Estimate`. Invalid pixels (``valid`` False) become ``lo``.

    Returns float32 of the same shape; ``image`` is not modified.
    """
    out = np.clip(np.asarray(image, np.float32), lo, hi if hi is not None else np.inf)
    if valid is not None:
        out = np.where(valid, out, np.float32(lo))
    return out.astype(np.float32, copy=False)
