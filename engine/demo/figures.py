"""Figures of merit against the simulator's ground truth (the numbers in ``report.json``)."""

from __future__ import annotations

import cv2
import numpy as np

from engine.demo.hotspot import full_width_half_max, hot_spot_edge_mm, tile_fraction
from engine.errors import SacError
from engine.pipeline.products import single_view
from engine.recon.estimate import Estimate


def erode(mask: np.ndarray, px: int) -> np.ndarray:
    """Shrink a mask by ``px`` so blurred borders do not count as either side."""
    if px <= 0:
        return mask
    return cv2.erode(mask.astype(np.uint8), np.ones((2 * px + 1, 2 * px + 1), np.uint8)) > 0


def ncc(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Normalised cross-correlation of two images over ``mask``."""
    a = np.asarray(image, float)[mask]
    b = np.asarray(reference, float)[mask]
    a, b = a - a.mean(), b - b.mean()
    denom = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / denom) if denom > 0 else 0.0


def on_off_masks(truth, valid: np.ndarray, *, off_min_mm: float, border_px: int = 4):
    """On-plane target pixels and off-plane pixels beyond ``off_min_mm``, borders removed."""
    depth = np.nan_to_num(truth.depth_mm, nan=-np.inf)
    on = erode(truth.on_plane(tolerance_mm=1.0) & truth.target_visible, border_px) & valid
    off = erode(depth > off_min_mm, border_px) & valid
    return on, off


def contrast_masks(floodlit: np.ndarray, valid: np.ndarray, truth, *, off_min_mm: float):
    """(on, off) boolean masks of one view for the contrast figures: ``on_off_masks`` over the
    valid pixels the floodlit view lights at >= 5% of its 99th percentile (the dark ones would
    divide noise by nothing)."""
    valid = valid & (floodlit > 0.05 * np.percentile(floodlit[valid], 99))
    return on_off_masks(truth, valid, off_min_mm=off_min_mm)


def off_plane_residuals(bench, calibration, confocal: Estimate, floodlit: Estimate, *,
                        tile_px: int, margin_px: int, q_max: float = 0.02,
                        part: np.ndarray | None = None) -> np.ndarray:
    """(cameras,) float64: each coaxial camera's mean confocal value over its off-plane pixels
    (beyond the hot spot's edge) over its mean on the focal plane, as ``off_plane_residual`` in
    ``report.json`` is for the reference camera. ``confocal`` and ``floodlit`` hold every camera's
    view (an accumulator's ``normalized()`` / ``differential()`` and ``floodlit()``); ``bench`` is
    the ``SceneRenderer`` whose ground truth says which pixels are on the plane; ``q_max``:
    the hot spot's edge (``hot_spot_edge_mm``). ``part``: optional (V, rows, cols), a term of
    ``confocal.image`` whose off-plane mean is taken instead (over the confocal on-plane mean,
    the same pixels), to split a residual into its sources."""
    from engine.sim.truth import ground_truth

    out = []
    for k in range(len(calibration.cameras)):
        edge_mm = hot_spot_edge_mm(calibration, k, tile_px=tile_px, margin_px=margin_px, q_max=q_max)
        on, off = contrast_masks(floodlit.image[k], floodlit.valid[k] & confocal.valid[k],
                                 ground_truth(bench, camera=k), off_min_mm=edge_mm)
        numerator = confocal.image[k] if part is None else part[k]
        out.append(numerator[off].mean() / confocal.image[k][on].mean())
    return np.array(out, np.float64)


def contrast_figures(products, truth, *, off_min_mm: float) -> dict:
    """Off-plane residual of the normalised estimator and the differential estimator's gain
    in on-plane mean over off-plane mottle, for the reference camera, in albedo-free units
    (each divided by the floodlit view)."""
    cam = products.camera
    F = single_view(products.floodlit, cam)
    C = single_view(products.confocal["normalized"], cam)
    D = single_view(products.confocal["differential"], cam)
    on, off = contrast_masks(F.image, F.valid & C.valid & D.valid, truth, off_min_mm=off_min_mm)
    used = on | off
    c, d = C.image / np.where(used, F.image, 1), D.image / np.where(used, F.image, 1)
    snr_c = c[on].mean() / c[off].std()
    snr_d = d[on].mean() / d[off].std()
    return {"camera": cam, "on_pixels": int(on.sum()), "off_pixels": int(off.sum()),
            "normalized_on": float(C.image[on].mean()), "normalized_off": float(C.image[off].mean()),
            "off_plane_residual": float(C.image[off].mean() / C.image[on].mean()),
            "normalized_on_over_off_std": float(snr_c), "differential_on_over_off_std": float(snr_d),
            "differential_gain": float(snr_d / snr_c)}


def scanned_figures(scan_products, truth, *, off_min_mm: float) -> dict:
    cam = scan_products.camera
    S = single_view(scan_products.confocal["scanned"], cam)
    on, off = on_off_masks(truth, S.valid, off_min_mm=off_min_mm)
    F = single_view(scan_products.floodlit, cam).image
    ratio_on = S.image[on] / np.maximum(F[on], 1e-9)
    ratio_off = S.image[off] / np.maximum(F[off], 1e-9)
    seen = single_view(scan_products.floodlit, cam).valid
    return {"scanned_on_over_off": float(ratio_on.mean() / max(ratio_off.mean(), 1e-9)),
            "scanned_on_fraction_of_floodlit": float(ratio_on.mean()),
            # pixels the camera sees that the scan never extracted (its margins, in one pass)
            "scanned_without_value": float(np.mean(~S.valid[seen]))}


def matte_iou(alpha: np.ndarray, truth_mask: np.ndarray, valid: np.ndarray) -> float:
    a = (alpha > 0.5) & valid
    b = truth_mask & valid
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 0.0


def correlation_figures(images: dict, truth, valid: np.ndarray) -> dict:
    """NCC of each image with the target seen without occluders."""
    return {name: ncc(img.image if isinstance(img, Estimate) else img, truth.target_image, valid)
            for name, img in images.items()}


def band_figures(products, truth, calibration, *, tile_px: int, margin_px: int,
                 bin_mm: float = 2.0, span_mm: float = 40.0) -> dict:
    """The cross-section band: measured response vs true depth, and the predicted q(d), around
    the products' own focal plane (``products.focal_plane``; untilted: the offsets are depths
    from one plane parallel to the reference plane)."""
    plane = products.focal_plane
    if plane.tilted:
        raise SacError(f"band figures are for an untilted focal plane, got {plane.describe()}")
    focal_depth_mm = plane.depth_mm
    cam = products.camera
    F = single_view(products.floodlit, cam)
    C = single_view(products.confocal["normalized"], cam)
    # Every surface counts (a cross-section cuts whatever is there), lit well enough to judge.
    valid = F.valid & C.valid & (F.image > 0.05 * np.percentile(F.image[F.valid], 99)) & (truth.visible_object >= 0)
    valid = erode(valid, 2)
    offset = np.nan_to_num(truth.depth_mm, nan=np.inf) - focal_depth_mm
    ratio = C.image / np.where(valid, F.image, 1.0)
    centres = np.arange(-span_mm, span_mm + 1e-9, bin_mm)
    measured = np.full(centres.shape, np.nan)
    for i, c in enumerate(centres):
        sel = valid & (np.abs(offset - c) <= bin_mm / 2)
        if sel.sum() >= 100:
            measured[i] = float(np.mean(ratio[sel]))
    fine = np.linspace(-span_mm, span_mm, 401)
    q = tile_fraction(calibration, cam, fine, tile_px=tile_px, margin_px=margin_px, focal_depth_mm=focal_depth_mm)
    have = np.isfinite(measured)
    measured_fwhm = full_width_half_max(centres[have], np.maximum(measured[have], 0))
    predicted_fwhm = full_width_half_max(fine, q)
    return {"focal_depth_mm": focal_depth_mm, "measured_fwhm_mm": measured_fwhm,
            "predicted_fwhm_mm": predicted_fwhm,
            "fwhm_ratio": measured_fwhm / predicted_fwhm if predicted_fwhm else float("nan"),
            "profile_depth_mm": centres[have].tolist(), "profile_response": measured[have].tolist()}
