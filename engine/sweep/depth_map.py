"""Depth of peak confocal response per reference pixel, with a confidence."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import SacError


@dataclass(frozen=True)
class DepthMap:
    """What a sweep says about the surface seen through each reference pixel.

    Attributes
    ----------
    depth_mm : (rows, cols) float32, depth of the peak response, sub-step by a parabola through
        the peak and its two neighbours; NaN where no depth responds (see ``confidence``).
    confidence : (rows, cols) float32 >= 0: (peak - mean of the other depths) in units of the
        on-plane response (about 1 for a surface in the swept range, about 0 for noise);
        0 where the peak is at either end of the sweep, or the profile is incomplete.
    peak_response : (rows, cols) float32, the peak in units of the on-plane response.
    """

    depth_mm: np.ndarray
    confidence: np.ndarray
    peak_response: np.ndarray


def parabola_offset(below: np.ndarray, peak: np.ndarray, above: np.ndarray) -> np.ndarray:
    """Vertex of the parabola through (-1, below), (0, peak), (1, above), in steps, in [-0.5, 0.5]."""
    curvature = below - 2.0 * peak + above
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = 0.5 * (below - above) / curvature
    return np.clip(np.where(curvature < 0, offset, 0.0), -0.5, 0.5)


def peak_depth(responses: np.ndarray, depths_mm: np.ndarray, *, on_plane: float = 1.0,
               min_confidence: float = 0.0) -> DepthMap:
    """The depth map of a stack of cross-sections.

    Parameters
    ----------
    responses : (K, rows, cols) float32, C / F at each depth (NaN where nothing is lit).
    depths_mm : (K,) increasing, evenly spaced depths.
    on_plane : the response of a surface exactly on the focal plane (``1 - fill`` for the
        normalised estimator), which makes ``confidence`` and ``peak_response`` unit-free.
    min_confidence : below it the depth is NaN (and confidence kept as measured).
    """
    responses = np.asarray(responses, np.float32)
    depths_mm = np.asarray(depths_mm, float)
    if responses.ndim != 3 or responses.shape[0] != depths_mm.size or depths_mm.size < 3:
        raise SacError(f"a depth map needs (K >= 3, rows, cols) responses for K depths, got "
                       f"{responses.shape} for {depths_mm.size} depths")
    step = np.diff(depths_mm)
    if not np.all(step > 0) or not np.allclose(step, step[0], rtol=1e-6):
        raise SacError("sweep depths must be increasing and evenly spaced")
    if not on_plane > 0:
        raise SacError(f"on_plane response must be positive, got {on_plane!r}")
    K = depths_mm.size
    complete = np.all(np.isfinite(responses), axis=0)
    r = np.where(complete, responses, 0.0) / np.float32(on_plane)
    k = np.argmax(r, axis=0)
    rows, cols = np.indices(k.shape)
    peak = r[k, rows, cols]
    rest = (r.sum(axis=0) - peak) / (K - 1)
    interior = (k > 0) & (k < K - 1)
    below = r[np.clip(k - 1, 0, K - 1), rows, cols]
    above = r[np.clip(k + 1, 0, K - 1), rows, cols]
    depth = depths_mm[k] + parabola_offset(below, peak, above) * step[0]
    confidence = np.where(complete & interior, np.maximum(peak - rest, 0.0), 0.0)
    usable = complete & interior & (confidence > 0) & (confidence >= min_confidence)
    return DepthMap(np.where(usable, depth, np.nan).astype(np.float32),
                    confidence.astype(np.float32),
                    np.where(complete, peak, np.nan).astype(np.float32))
