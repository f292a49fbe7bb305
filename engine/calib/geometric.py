"""Geometric calibration steps built from the pieces: device homographies from Gray codes or
a ChArUco target, and their comparison with another estimate (e.g. the simulator's truth).

Homographies map full physical frames (not region crops), as ``engine.calib.structure``
wants; a region restricts which pixels take part.
"""

from __future__ import annotations

import numpy as np

from engine.calib.graycode import GrayCodeMap
from engine.calib.homography_fit import HomographyFit, fit_homography
from engine.calib.targets import CharucoSpec, RenderedTarget, detect_charuco, match_ids
from engine.errors import SacError
from engine.geometry.homography import apply_homography, orientation_sign


def _region_mask(shape_rc, region_rc) -> np.ndarray:
    mask = np.zeros(shape_rc, bool)
    r0, c0, h, w = region_rc
    mask[r0:r0 + h, c0:c0 + w] = True
    return mask


def projector_from_camera(code: GrayCodeMap, *, camera_region_rc=None, projector_region_rc=None,
                          centroids: bool = True, step: int = 1, ransac_px: float = 2.0,
                          min_points: int = 200, name: str = "projector") -> HomographyFit:
    """Homography camera frame -> projector frame from a decoded Gray-code map.

    Parameters
    ----------
    code : the camera's decoded map (full camera frame).
    camera_region_rc : only camera pixels in this region take part (a virtual camera).
    projector_region_rc : only correspondences landing in this projector region take part
        (a virtual projector whose region alone carried the code).
    centroids : fit one point per projector pixel, the centre of its camera footprint
        (``GrayCodeMap.centroids``): unbiased and sub-pixel. Otherwise every ``step``-th
        camera pixel; beware that subsampling a camera that oversamples the projector by the
        same factor aliases (every kept pixel sits on the same side of its stripe: a bias of
        a quarter of a projector pixel at 2x).
    min_points : refuse with fewer correspondences than this (name and count in the message).
    """
    mask = code.valid.copy()
    if camera_region_rc is not None:
        mask &= _region_mask(mask.shape, camera_region_rc)
    if projector_region_rc is not None:
        r0, c0, h, w = projector_region_rc
        mask &= (code.col_map >= c0) & (code.col_map < c0 + w) & \
                (code.row_map >= r0) & (code.row_map < r0 + h)
    if centroids:
        proj, cam, _ = code.centroids(mask=mask)
    else:
        cam, proj = code.correspondences(step=step, mask=mask)
    if len(cam) < min_points:
        raise SacError(f"{name}: only {len(cam)} Gray-code correspondences decoded in the region "
                       f"(need {min_points}); check exposure, focus and min_contrast")
    return fit_homography(cam, proj, ransac_px=ransac_px, name=name)


def camera_from_target(view: np.ndarray, target: RenderedTarget, spec: CharucoSpec = CharucoSpec(),
                       *, target_offset_cr=(0.0, 0.0), camera_region_rc=None,
                       ransac_px: float = 1.5, name: str = "camera") -> HomographyFit:
    """Homography from the displayed target's frame to a camera frame, via ChArUco.

    Parameters
    ----------
    view : the camera's capture (full frame).
    target : the rendered target (``render_charuco``) as it was displayed.
    target_offset_cr : where the target image's pixel (0, 0) was placed in the physical
        projector frame (col, row), so the fit maps physical projector pixels.
    camera_region_rc : detect in this crop of the view only (one virtual camera).
    """
    if camera_region_rc is not None:
        r0, c0, h, w = camera_region_rc
        crop = np.asarray(view)[r0:r0 + h, c0:c0 + w]
        shift = np.array([c0, r0], float)
    else:
        crop, shift = view, np.zeros(2)
    seen = detect_charuco(crop, spec, name=name)
    target_pts, cam_pts = match_ids(seen, target.corners_cr)
    return fit_homography(target_pts + np.asarray(target_offset_cr, float), cam_pts + shift,
                          ransac_px=ransac_px, name=name)


def compare_homographies(measured_frame_from_ref: np.ndarray, truth_frame_from_ref: np.ndarray, *,
                         ref_shape_rc: tuple[int, int], points: int = 21) -> dict:
    """How far a measured reference homography is from another, in reference pixels.

    A reference pixel ``x`` is sent into the frame by the measured map and back by the
    other's inverse; the distance to ``x`` is the error a rectified image would have there.
    Evaluated on a ``points`` x ``points`` grid over the reference grid.

    Returns
    -------
    {"mean_ref_px", "max_ref_px", "orientation_agrees"}.
    """
    rows, cols = ref_shape_rc
    grid = np.stack(np.meshgrid(np.linspace(0, cols - 1, points), np.linspace(0, rows - 1, points)),
                    -1).reshape(-1, 2)
    back = apply_homography(np.linalg.inv(truth_frame_from_ref),
                            apply_homography(measured_frame_from_ref, grid))
    err = np.linalg.norm(back - grid, axis=1)
    centre = (cols / 2.0, rows / 2.0)
    return {"mean_ref_px": float(err.mean()), "max_ref_px": float(err.max()),
            "orientation_agrees": orientation_sign(measured_frame_from_ref, centre)
            == orientation_sign(truth_frame_from_ref, centre)}


def align_reference(measured_frame_from_ref, truth_frame_from_ref, *, ref_shape_rc: tuple[int, int],
                    points: int = 11) -> tuple[np.ndarray, list[dict]]:
    """Compare homographies measured in an arbitrarily chosen reference frame with the truth.

    The paper's reference frame is arbitrary (say, one camera's pixels); the simulator's is
    its own grid. If measured reference coordinates are ``r' = S r``, then ``measured_k =
    truth_k @ inv(S)`` for every device: ``S`` is fitted over all devices at once and each
    device's remaining disagreement reported in reference pixels of the truth's grid.

    Parameters
    ----------
    measured_frame_from_ref, truth_frame_from_ref : sequences of (3, 3), one per device.

    Returns
    -------
    S : (3, 3) measured reference from truth reference.
    figures : per device, ``compare_homographies`` of ``measured @ S`` against the truth.
    """
    rows, cols = ref_shape_rc
    grid = np.stack(np.meshgrid(np.linspace(0, cols - 1, points), np.linspace(0, rows - 1, points)),
                    -1).reshape(-1, 2)
    src, dst = [], []
    for M, T in zip(measured_frame_from_ref, truth_frame_from_ref):
        src.append(grid)
        dst.append(apply_homography(np.linalg.inv(M), apply_homography(T, grid)))
    S = fit_homography(np.concatenate(src), np.concatenate(dst), ransac_px=1e9,
                       name="reference alignment").H
    return S, [compare_homographies(np.asarray(M) @ S, T, ref_shape_rc=ref_shape_rc)
               for M, T in zip(measured_frame_from_ref, truth_frame_from_ref)]
