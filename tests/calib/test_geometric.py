"""Device homographies measured from images of a synthetic projector-camera pair agree with
the geometry that made the images (a mirrored camera, Gray codes and ChArUco)."""

import cv2
import numpy as np
import pytest

from engine.calib.geometric import (align_reference, camera_from_target, compare_homographies,
                                    projector_from_camera)
from engine.calib.graycode import decode_gray_code, gray_code_patterns
from engine.calib.targets import CharucoSpec, render_charuco
from engine.errors import SacError
from engine.geometry.homography import device_from_plane
from engine.geometry.pinhole import PinholeDevice, intrinsics_from_fov, look_at
from engine.geometry.reference_plane import ReferencePlane

REF = ReferencePlane(center_mm=np.array([0.0, 0.0, 500.0]), col_axis=np.array([1.0, 0, 0]),
                     row_axis=np.array([0, 1.0, 0]), shape_rc=(200, 300), px_mm=1.0)
SIZE = (480, 640)


def _frame_from_ref(device):
    return device_from_plane(device, origin_mm=REF.origin_mm, col_axis_mm=REF.px_mm * REF.col_axis,
                             row_axis_mm=REF.px_mm * REF.row_axis)


@pytest.fixture(scope="module")
def pair():
    K = intrinsics_from_fov(size_rc=SIZE, fov_deg=40.0)
    proj = PinholeDevice.at(K=K, R=look_at(eye=np.array([-60.0, 0, 0]), target=REF.center_mm),
                            center_mm=[-60.0, 0, 0], size_rc=SIZE, name="proj")
    R = np.diag([-1.0, 1, 1]) @ look_at(eye=np.array([60.0, 10, 0]), target=REF.center_mm)
    cam = PinholeDevice.at(K=K, R=R, center_mm=[60.0, 10, 0], size_rc=SIZE, name="cam (mirrored)")
    H_p, H_c = _frame_from_ref(proj), _frame_from_ref(cam)
    return H_p, H_c, H_c @ np.linalg.inv(H_p)


def _view(frame, cam_from_proj, rng, noise=2.0):
    img = cv2.warpPerspective(frame.astype(np.float32), cam_from_proj, SIZE[::-1], flags=cv2.INTER_LINEAR)
    img = 0.8 * img + 20 + rng.normal(0, noise, img.shape)  # the screen's albedo, ambient, noise
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def test_graycode_homography_matches_truth(pair):
    H_p, H_c, cam_from_proj = pair
    rng = np.random.default_rng(0)
    views = np.stack([_view(f, cam_from_proj, rng) for f in gray_code_patterns(SIZE)])
    code = decode_gray_code(views, proj_shape_rc=SIZE, min_contrast=20)
    fit = projector_from_camera(code, name="proj")
    assert fit.orientation == -1  # a mirrored camera sees the projector's frame flipped
    # the camera is the reference here: the projector's measured reference homography
    measured = fit.H @ H_c
    cmp = compare_homographies(measured, H_p, ref_shape_rc=REF.shape_rc)
    # measured 0.009 / 0.012 ref px: the integer stripe codes average out over 60k points
    assert cmp["mean_ref_px"] < 0.05 and cmp["max_ref_px"] < 0.1 and cmp["orientation_agrees"]
    # ~ the codes' quantisation, sqrt(2/12) = 0.41 (physics): measured 0.35886-0.35899 px over
    # seed offsets 0-4 (scripts/threshold-figures; the same to 1e-11 on the other kernel sets of
    # docs/testing.md), the band 1.5x either side of it (was 0.25-0.5: 1.44x below, 1.39x above)
    assert 0.23 < fit.rms_error_px < 0.54


def test_charuco_homography_matches_truth(pair):
    H_p, H_c, cam_from_proj = pair
    rng = np.random.default_rng(1)
    spec = CharucoSpec()
    target = render_charuco((300, 260), spec)  # shown in a 300x260 part of the projector
    frame = np.zeros(SIZE, np.uint8)
    frame[90:390, 190:450] = target.image
    view = _view(frame, cam_from_proj, rng, noise=1.0)
    # ArUco is chiral: the mirrored camera's view is read flipped, as a bench would do
    flipped = camera_from_target(view[:, ::-1], target, spec, target_offset_cr=(190, 90), name="cam")
    flip = np.array([[-1.0, 0, SIZE[1] - 1], [0, 1, 0], [0, 0, 1]])
    measured = np.linalg.inv(flip @ flipped.H) @ H_c
    cmp = compare_homographies(measured, H_p, ref_shape_rc=REF.shape_rc)
    assert flipped.inlier_count >= 16
    assert cmp["mean_ref_px"] < 0.1 and cmp["max_ref_px"] < 0.3, cmp  # measured 0.028 / 0.105


def test_too_few_decoded_pixels_named(pair):
    _, _, cam_from_proj = pair
    rng = np.random.default_rng(2)
    views = np.stack([_view(f, cam_from_proj, rng) for f in gray_code_patterns(SIZE)])
    code = decode_gray_code(views, proj_shape_rc=SIZE, min_contrast=20)
    with pytest.raises(SacError, match=r"proj3: only \d+ Gray-code correspondences decoded in the region \(need 200\)"):
        projector_from_camera(code, projector_region_rc=(0, 0, 5, 5), name="proj3")


def test_demo_bench_reference_homographies_from_gray_codes():
    """As in the paper's section 4 on the simulated demo bench: a Gray code on one virtual
    projector at a time, decoded in the virtual cameras; the reference frame is camera 0's
    pixels (arbitrary), so the result is compared with the simulator's truth after the one
    re-parametrisation of the reference they all share."""
    from engine.geometry.homography import translation
    from engine.sim.load import make_renderer
    from engine.sim.truth import calibration_from_truth

    renderer = make_renderer("demo", "screen", seed=0)
    truth = calibration_from_truth(renderer.rig)
    fmt = truth.projector_format
    codes = {}
    for j in (0, 5):
        r0, c0, h, w = truth.projectors[j].region_rc
        caps = []
        for pattern in gray_code_patterns((h, w), dtype=fmt.dtype):
            frame = np.zeros(fmt.array_shape, fmt.dtype)
            frame[0, r0:r0 + h, c0:c0 + w] = pattern
            caps.append(renderer.render(frame)[0])
        codes[j] = decode_gray_code(np.stack(caps), proj_shape_rc=(h, w), min_contrast=8)
    cam0 = truth.cameras[0].region_rc
    measured, true = [], []
    for j in (0, 5):  # projector j: frame_from_ref = proj_from_cam0 (ref = camera 0's pixels)
        r0, c0 = truth.projectors[j].region_rc[:2]
        fit = projector_from_camera(codes[j], camera_region_rc=cam0, name=f"P{j}")
        measured.append(translation(c0, r0) @ fit.H)
        true.append(truth.projectors[j].frame_from_ref)
    r0, c0 = truth.projectors[0].region_rc[:2]
    for k in (3, 12):  # camera k: cam_k_from_proj0 o proj0_from_ref
        fit = projector_from_camera(codes[0], camera_region_rc=truth.cameras[k].region_rc, name=f"C{k}")
        measured.append(np.linalg.inv(translation(c0, r0) @ fit.H) @ measured[0])
        true.append(truth.cameras[k].frame_from_ref)
    _, figures = align_reference(measured, true, ref_shape_rc=truth.ref_shape_rc)
    # the goal is 0.3 reference px; measured 0.004-0.022 (max 0.044)
    assert max(f["mean_ref_px"] for f in figures) < 0.1, figures
    assert all(f["orientation_agrees"] for f in figures)
