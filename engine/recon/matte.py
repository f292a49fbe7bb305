"""Mattes from a confocal image: which reference pixels are on the focal plane.

``alpha = clip((C / F - lo) / (hi - lo), 0, 1)``: dividing the confocal image by the floodlit
one removes irradiance and albedo, leaving ``1 - f`` (normalised estimator) or 1 (differential)
on the focal plane and 0 off it. A threshold gives a binary matte. The holdout matte lights
what is on the focal plane; its inverse lights the rest. Turning a matte into projector frames
belongs to the pattern composition (``engine.projection``).
"""

from __future__ import annotations

import numpy as np

from engine.errors import SacError
from engine.recon.estimate import Estimate


def confocal_ratio(confocal: Estimate, floodlit: Estimate, *, min_floodlit: float = 1e-6
                   ) -> Estimate:
    """C / F where both are valid and F exceeds ``min_floodlit`` (too dark to judge otherwise).

    Inputs of equal shape, (rows, cols) or (V, rows, cols); returns the same shape.
    """
    if confocal.image.shape != floodlit.image.shape:
        raise SacError(f"confocal image shape {confocal.image.shape} does not match floodlit "
                       f"shape {floodlit.image.shape}")
    F = floodlit.image.astype(np.float64)
    valid = confocal.valid & floodlit.valid & (F > min_floodlit)
    ratio = np.where(valid, confocal.image / np.where(valid, F, 1.0), 0.0).astype(np.float32)
    return Estimate(ratio, valid, confocal.saturated | floodlit.saturated)


def contrast_matte(ratio: Estimate, *, lo: float, hi: float) -> np.ndarray:
    """``clip((ratio - lo) / (hi - lo), 0, 1)``; 0 where not valid. float32, ratio's shape."""
    if not hi > lo:
        raise SacError(f"matte contrast stretch needs hi > lo, got lo={lo}, hi={hi}")
    alpha = np.clip((ratio.image - lo) / (hi - lo), 0.0, 1.0)
    return np.where(ratio.valid, alpha, 0.0).astype(np.float32)


def threshold_matte(ratio: Estimate, *, threshold: float) -> np.ndarray:
    """Binary matte: 1 where ``ratio > threshold`` and valid, else 0. float32."""
    return (ratio.valid & (ratio.image > threshold)).astype(np.float32)


def holdout_matte(confocal: Estimate, floodlit: Estimate, *, lo: float, hi: float | None = None
                  ) -> np.ndarray:
    """The matte that lights what is on the focal plane.

    With ``hi`` it is the contrast stretch ``(lo, hi)``; without, a threshold at ``lo``.
    Returns float32 alpha in [0, 1].
    """
    ratio = confocal_ratio(confocal, floodlit)
    if hi is None:
        return threshold_matte(ratio, threshold=lo)
    return contrast_matte(ratio, lo=lo, hi=hi)


def inverse_matte(alpha: np.ndarray) -> np.ndarray:
    """The complement ``1 - alpha``: lights everything but the focal plane. float32."""
    alpha = np.asarray(alpha, np.float32)
    if alpha.size and (alpha.min() < 0 or alpha.max() > 1):
        raise SacError("matte values must lie in [0, 1]")
    return (1.0 - alpha).astype(np.float32)
