"""The physical projector-to-camera map of a coaxial pair, and the projector regions from it.

Through a mirror array every screen point is lit by all virtual projectors at once, so a
Gray code shown on the whole projector frame cannot be decoded in the mirror views. But a
projector and a camera sharing a centre (a beam splitter) are related by one homography
between their physical frames, whatever the scene depth. It is measured where the camera
sees the projector's light directly, e.g. on the frame-id card next to the mirrors: a Gray
code shown in that patch only, decoded in the camera's view of the card. The projector
region of each mirror is then its camera region mapped back through that map.

A thin patch constrains rotation, scale and translation well but perspective badly, so the
default model is a similarity (``cv2.estimateAffinePartial2D``); "affine" and "homography"
are offered for patches that cover more of the frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.calib.graycode import decode_gray_code, gray_code_patterns
from engine.calib.homography_fit import fit_homography, reprojection_errors
from engine.calib.regions import Region, region_through_homography
from engine.errors import SacError


def patch_frames(patch_rc: Region, *, frame_shape_rc: tuple[int, int], dtype: str = "uint8") -> np.ndarray:
    """Projector frames showing a Gray code (+ white, black) inside ``patch_rc`` only.

    Returns (n, rows, cols) of ``dtype``; the caller adds the device-count axis.
    """
    r0, c0, h, w = patch_rc
    if r0 < 0 or c0 < 0 or r0 + h > frame_shape_rc[0] or c0 + w > frame_shape_rc[1]:
        raise SacError(f"patch_rc={tuple(patch_rc)} is not inside the {frame_shape_rc[0]}x"
                       f"{frame_shape_rc[1]} projector frame")
    codes = gray_code_patterns((h, w), dtype=dtype)
    frames = np.zeros((len(codes), *frame_shape_rc), dtype)
    frames[:, r0:r0 + h, c0:c0 + w] = codes
    return frames


def coaxial_map(captures, *, patch_rc: Region, camera_rc: Region, min_contrast: int = 20,
                model: str = "similarity", ransac_px: float = 1.0, name: str = "coaxial pair"
                ) -> tuple[np.ndarray, dict]:
    """``cam_from_proj`` (3x3, physical frames) from captures of :func:`patch_frames`.

    Parameters
    ----------
    captures : (n, rows, cols) camera frames (one physical camera), in the order shown.
    patch_rc : where the code was shown in the projector frame.
    camera_rc : where the camera sees the patch (e.g. ``frame_id["camera_rc"]``).
    model : "similarity", "affine" or "homography".

    Returns
    -------
    cam_from_proj : (3, 3) float64.
    figures : {"points", "inliers", "mean_px", "max_px"} in camera pixels.
    """
    caps = np.asarray(captures)
    r0, c0, h, w = camera_rc
    pr0, pc0, ph, pw = patch_rc
    code = decode_gray_code(caps[:, r0:r0 + h, c0:c0 + w], proj_shape_rc=(ph, pw),
                            min_contrast=min_contrast, name=name)
    # one sub-pixel correspondence per projector pixel (the camera usually oversamples)
    proj, cam, _ = code.centroids()
    if len(proj) < 20:
        raise SacError(f"{name}: only {len(proj)} projector pixels of the patch decoded in camera "
                       f"region {tuple(camera_rc)} (need 20); is the card lit and in view?")
    proj = proj + [pc0, pr0]
    cam = cam + [c0, r0]
    if model == "homography":
        fit = fit_homography(proj, cam, ransac_px=ransac_px, name=name)
        H, inliers = fit.H, fit.inliers
    elif model in ("similarity", "affine"):
        estimate = cv2.estimateAffinePartial2D if model == "similarity" else cv2.estimateAffine2D
        A, mask = estimate(proj, cam, method=cv2.RANSAC, ransacReprojThreshold=float(ransac_px))
        if A is None:
            raise SacError(f"{name}: no consistent {model} map between the patch and its view")
        H, inliers = np.vstack([A, [0.0, 0.0, 1.0]]), mask.ravel().astype(bool)
    else:
        raise SacError(f"model={model!r}: expected 'similarity', 'affine' or 'homography'")
    err = reprojection_errors(H, proj[inliers], cam[inliers])
    if inliers.sum() < 0.5 * len(proj):
        raise SacError(f"{name}: only {int(inliers.sum())} of {len(proj)} patch pixels fit one "
                       f"{model} within {ransac_px:g} px; is the camera really coaxial?")
    return H, {"points": int(len(proj)), "inliers": int(inliers.sum()),
               "mean_px": float(err.mean()), "max_px": float(err.max())}


def projector_regions(camera_regions, cam_from_proj: np.ndarray, *, proj_shape_rc: tuple[int, int],
                      min_overlap_px: float = 0.25) -> list[Region]:
    """Each camera region mapped back into the projector frame (same order).

    A camera region holds the camera pixels wholly inside a mirror's image, so it falls
    short of the mirror's projector region by up to a camera pixel; the projector region is
    taken as the projector pixels the mapped outline covers by more than ``min_overlap_px``.
    """
    proj_from_cam = np.linalg.inv(np.asarray(cam_from_proj, float))
    return [region_through_homography(r, proj_from_cam, shape_rc=proj_shape_rc,
                                      min_overlap_px=min_overlap_px) for r in camera_regions]
