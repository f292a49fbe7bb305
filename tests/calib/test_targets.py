"""Target detection on OpenCV's real sample photos, and rendered ChArUco targets."""

import cv2
import numpy as np
import pytest

from engine.calib.homography_fit import fit_homography
from engine.calib.targets import (CharucoSpec, chessboard_points_mm, detect_charuco,
                                  detect_chessboard, match_ids, render_charuco)
from engine.errors import SacError
from engine.geometry.homography import apply_homography

LEFT = [f"left{k:02d}.jpg" for k in (1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 12, 13, 14)]


def _yml(path, key):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    return fs.getNode(key).mat()


def test_chessboards_give_opencv_reference_intrinsics(shared_data):
    folder = shared_data / "opencv-calib" / "chessboard-stereo"
    obj = np.zeros((54, 3), np.float32)
    obj[:, :2] = chessboard_points_mm((9, 6), square_mm=25.0)
    img_pts = [detect_chessboard(cv2.imread(str(folder / f), cv2.IMREAD_GRAYSCALE),
                                 name=f).astype(np.float32) for f in LEFT]
    assert all(p.shape == (54, 2) for p in img_pts)
    K0 = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    rms, K, *_ = cv2.calibrateCamera([obj] * len(img_pts), img_pts, (640, 480), K0, None,
                                     flags=cv2.CALIB_FIX_ASPECT_RATIO)
    ref = _yml(folder / "left_intrinsics.yml", "camera_matrix")
    # measured: fx 532.8 px (reference 535.9), cx 342.5 (342.3), cy 233.7 (235.6), rms 0.20
    # px (0.39): sub-pixel refinement fits better than the sample did; 1% on fx
    assert K[0, 0] == pytest.approx(ref[0, 0], rel=1e-2)
    assert abs(K[0, 2] - ref[0, 2]) < 3.0 and abs(K[1, 2] - ref[1, 2]) < 3.0
    assert rms < 0.39


def test_chessboard_missing_names_image_and_count(shared_data):
    img = cv2.imread(str(shared_data / "opencv-calib" / "chessboard-stereo" / "left01.jpg"))
    with pytest.raises(SacError, match=r"cam1: chessboard 9x7 not found \(0 of 63 corners found\)"):
        detect_chessboard(img, inner_corners_cr=(9, 7), name="cam1")


def test_charuco_photo_pose_matches_tutorial(shared_data):
    folder = shared_data / "opencv-calib" / "charuco-aruco"
    spec = CharucoSpec((5, 7), 40.0, 20.0, "DICT_6X6_250")
    det = detect_charuco(cv2.imread(str(folder / "choriginal.jpg")), spec, name="choriginal")
    assert len(det.ids) == 24 and det.markers == 17
    board_mm, img = match_ids(det, spec.corner_points_mm())
    K = _yml(folder / "tutorial_camera_charuco.yml", "camera_matrix")
    D = _yml(folder / "tutorial_camera_charuco.yml", "distortion_coefficients")
    obj = np.column_stack([board_mm, np.zeros(len(board_mm))])
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, D)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    # the tutorial's figure 0.22 px, measured 0.216 (1.85x); its pose to 6 mm, measured 0.25 mm
    assert np.sqrt(((proj.reshape(-1, 2) - img) ** 2).sum(1).mean()) < 0.4
    np.testing.assert_allclose(tvec.ravel(), [-91.0, -189.0, 399.0], atol=6.0)  # mm
    # the plane-to-image homography (with the lens's distortion in it) still fits to ~1 px
    fit = fit_homography(board_mm, img, ransac_px=3.0, name="choriginal")
    assert fit.inlier_count == 24 and fit.rms_error_px < 1.5  # measured 0.218 px (6.9x)


def test_occluded_charuco_refused_with_count(shared_data):
    img = cv2.imread(str(shared_data / "opencv-calib" / "charuco-aruco" / "chocclusion.jpg"))
    with pytest.raises(SacError, match=r"proj0 view: ChArUco board 5x7 not found \(1 of 24 corners, 2 markers"):
        detect_charuco(img, name="proj0 view")


@pytest.mark.parametrize("mirrored", [False, True])
def test_rendered_target_corners_are_exact_and_survive_a_mirror(mirrored):
    spec = CharucoSpec()
    target = render_charuco((480, 400), spec)
    det = detect_charuco(target.image, spec, name="render")
    assert len(det.ids) == spec.corner_count
    ref, found = match_ids(det, target.corners_cr)
    assert np.abs(ref - found).max() < 0.05  # a rendered board: measured 0.0 (exact corners)
    # display it on a (possibly mirrored) virtual projector and image it
    cam_from_proj = np.array([[0.9, 0.1, 60.0], [-0.05, 0.95, 40.0], [1e-4, 5e-5, 1.0]])
    if mirrored:
        cam_from_proj = np.array([[-1, 0, 599], [0, 1, 0], [0, 0, 1.0]]) @ cam_from_proj
    view = cv2.warpPerspective(target.image, cam_from_proj, (600, 560), flags=cv2.INTER_LINEAR,
                               borderValue=255)
    view = cv2.GaussianBlur(view, (0, 0), 0.8)
    if mirrored:  # ArUco markers are chiral: a mirrored view is read through a flip
        seen = detect_charuco(view[:, ::-1], spec, name="mirror cam")
        seen = type(seen)(seen.corners_cr * [-1, 1] + [599, 0], seen.ids, seen.markers)
    else:
        seen = detect_charuco(view, spec, name="cam")
    proj_pts, cam_pts = match_ids(seen, target.corners_cr)
    fit = fit_homography(proj_pts, cam_pts, ransac_px=1.0)
    assert fit.orientation == (-1 if mirrored else 1)
    grid = target.corners_cr
    # measured 0.0199 px either way (10x)
    assert np.abs(apply_homography(fit.H, grid) - apply_homography(cam_from_proj, grid)).max() < 0.2
