"""The width of the confocal band: measured from a sweep, predicted from the rig's geometry."""

from __future__ import annotations

import numpy as np

from engine.calib.structure import Calibration
from engine.demo.hotspot import full_width_half_max, tile_fraction
from engine.sweep.depth_map import DepthMap


def measured_band(responses: np.ndarray, depths_mm: np.ndarray, depth_map: DepthMap, *,
                  min_confidence: float, bin_mm: float | None = None,
                  min_samples: int = 50) -> dict:
    """FWHM of the response versus depth, from the sweep alone (no ground truth).

    Every confident pixel's profile is normalised by its peak and placed at the offsets
    ``depth - recovered depth``; the sub-step peak positions spread the samples over the
    offsets, so the pooled mean profile is sampled far finer than the depth step.

    Parameters
    ----------
    responses : (K, rows, cols) C / F per depth; depths_mm : (K,).
    depth_map : from ``peak_depth`` on the same responses.
    min_confidence : pixels below it are left out.
    bin_mm : bin width of the pooled profile (default: a quarter of the depth step).

    Returns
    -------
    dict: ``fwhm_mm`` (NaN when the profile does not fall to half on both sides), ``pixels``,
    ``profile_offset_mm`` and ``profile_response`` (the pooled profile, peak-normalised).
    """
    depths_mm = np.asarray(depths_mm, float)
    step = float(depths_mm[1] - depths_mm[0])
    bin_mm = step / 4 if bin_mm is None else float(bin_mm)
    use = np.isfinite(depth_map.depth_mm) & (depth_map.confidence >= min_confidence)
    if not use.any():
        return {"fwhm_mm": float("nan"), "pixels": 0, "profile_offset_mm": [],
                "profile_response": []}
    r = np.asarray(responses, float)[:, use]                          # (K, P)
    peak = np.max(r, axis=0)
    offsets = depths_mm[:, None] - depth_map.depth_mm[use][None, :]   # (K, P)
    values = r / peak[None, :]
    span = depths_mm[-1] - depths_mm[0]
    edges = np.arange(-span - bin_mm / 2, span + bin_mm, bin_mm)
    which = np.digitize(offsets.ravel(), edges) - 1
    sums = np.bincount(which, weights=values.ravel(), minlength=edges.size)[:edges.size - 1]
    counts = np.bincount(which, minlength=edges.size)[:edges.size - 1]
    centres = (edges[:-1] + edges[1:]) / 2
    have = counts >= min_samples
    profile = sums[have] / counts[have]
    fwhm = full_width_half_max(centres[have], np.maximum(profile, 0.0)) if have.sum() >= 3 else np.nan
    return {"fwhm_mm": float(fwhm), "pixels": int(use.sum()),
            "profile_offset_mm": centres[have].round(4).tolist(),
            "profile_response": profile.round(5).tolist()}


def predicted_band(calibration: Calibration, camera: int, *, tile_px: int, margin_px: int,
                   focal_depth_mm: float = 0.0, span_mm: float | None = None) -> dict:
    """FWHM of the predicted response q(d) of ``camera`` (the design note's hot spot) around
    the focal plane ``focal_depth_mm``, from the calibration's device positions."""
    span = span_mm or 8.0 * tile_px * calibration.ref_px_mm
    for _ in range(8):  # widen until q has fallen below half on both sides
        offsets = np.linspace(-span, span, 801)
        q = tile_fraction(calibration, camera, offsets, tile_px=tile_px, margin_px=margin_px,
                          focal_depth_mm=focal_depth_mm)
        if max(q[0], q[-1]) < 0.5 or span_mm:
            break
        span *= 2
    return {"fwhm_mm": full_width_half_max(offsets, q), "camera": int(camera),
            "focal_depth_mm": float(focal_depth_mm), "tile_px": int(tile_px),
            "margin_px": int(margin_px)}
