"""Gray-code patterns and the full-frame decoder, on synthetic and real captures."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from engine.calib.gray_noise import (CaptureNoise, accept_at_error_rate, code_misread_probability,
                                    confidence_scale, extreme_variance)
from engine.calib.graycode import (bit_counts, decode_gray_code, decode_gray_per_pixel,
                                   decode_gray_threshold, gray_code_patterns, opencv_proj_pixels,
                                   pattern_count)
from engine.calib.homography_fit import fit_homography, reprojection_errors
from engine.errors import SacError
from engine.geometry.homography import apply_homography

KAMINO = "procam-graycode-kamino410"


@pytest.mark.parametrize("shape_rc", [(768, 1024), (37, 70), (600, 800)])
def test_patterns_decode_to_identity(shape_rc):
    stack = gray_code_patterns(shape_rc)
    n_col, n_row = bit_counts(shape_rc)
    assert stack.shape == (2 * (n_col + n_row) + 2, *shape_rc)
    assert 2 ** n_col >= shape_rc[1] > 2 ** (n_col - 1)
    code = decode_gray_code(stack, proj_shape_rc=shape_rc)
    rr, cc = np.mgrid[:shape_rc[0], :shape_rc[1]]
    assert code.valid.all()
    np.testing.assert_array_equal(code.col_map, cc)
    np.testing.assert_array_equal(code.row_map, rr)


def test_uint16_patterns_and_warped_capture_decode_through_homography():
    proj_rc, cam_rc = (96, 128), (150, 200)
    stack = gray_code_patterns(proj_rc, dtype="uint16")
    assert stack.dtype == np.uint16 and stack.max() == 65535
    # a mirrored camera view of the projector: cam_from_proj with negative determinant
    cam_from_proj = np.array([[-1.3, 0.05, 180.0], [0.02, 1.4, 8.0], [1e-5, 2e-5, 1.0]])
    views = np.stack([cv2.warpPerspective(f, cam_from_proj, cam_rc[::-1], flags=cv2.INTER_NEAREST)
                      for f in stack])
    code = decode_gray_code(views, proj_shape_rc=proj_rc, min_contrast=1000)
    inside = code.valid
    assert inside.mean() > 0.4
    cam, proj = code.correspondences()
    expected = apply_homography(np.linalg.inv(cam_from_proj), cam)
    # nearest-neighbour sampling: the decoded projector pixel is the nearest one
    # integer codes: the quantisation is at most half a pixel by construction (+ float rounding)
    assert np.abs(proj - expected).max() <= 0.5 + 1e-6


def test_wrong_count_and_colour_are_refused():
    stack = gray_code_patterns((64, 64))
    with pytest.raises(SacError, match="needs 24 Gray-code captures"):
        decode_gray_code(stack[:10], proj_shape_rc=(64, 64), name="cam0")
    with pytest.raises(SacError, match="grey"):
        decode_gray_code(np.zeros((24, 8, 8, 3), np.uint8), proj_shape_rc=(64, 64))


def _kamino(shared_data: Path) -> np.ndarray:
    files = sorted((shared_data / KAMINO / "capture_0").glob("graycode_*.png"))
    assert len(files) == 42
    return np.stack([cv2.imread(str(f), cv2.IMREAD_GRAYSCALE) for f in files])


@pytest.fixture(scope="module")
def kamino(shared_data):
    stack = _kamino(shared_data)
    return stack, decode_gray_code(stack, proj_shape_rc=(768, 1024))


def test_real_decode_agrees_with_opencv_per_pixel(kamino):
    stack, _ = kamino
    ours = decode_gray_code(stack[:40], proj_shape_rc=(768, 1024))  # OpenCV: no shadow mask
    rng = np.random.default_rng(1)
    pix = np.stack([rng.integers(0, 1024, 2000), rng.integers(0, 1280, 2000)], axis=1)
    ref, ok = opencv_proj_pixels(stack, pix, proj_shape_rc=(768, 1024))
    mine = ours.valid[pix[:, 0], pix[:, 1]]
    assert ok.sum() > 800
    np.testing.assert_array_equal(mine, ok)  # same validity decision, pixel for pixel
    np.testing.assert_array_equal(ours.col_map[pix[ok, 0], pix[ok, 1]], ref[ok, 0])
    np.testing.assert_array_equal(ours.row_map[pix[ok, 0], pix[ok, 1]], ref[ok, 1])


def test_real_board_plane_homography(kamino, shared_data):
    stack, code = kamino
    white = stack[40]
    # decoded fraction: the lit board and wall, minus black squares and the shadowed floor
    assert 0.45 < code.valid_fraction < 0.75
    assert code.col_map[code.valid].max() < 1024 and code.row_map[code.valid].max() < 768
    found, corners = cv2.findChessboardCorners(white, (7, 9))
    assert found
    corners = corners.reshape(-1, 2)
    hull = cv2.convexHull(corners.astype(np.float32)).astype(np.int32).reshape(-1, 2)
    board = np.zeros(white.shape, np.uint8)
    cv2.fillConvexPoly(board, hull, 1)
    cam, proj = code.correspondences(step=2, mask=board.astype(bool))
    fit = fit_homography(cam, proj, ransac_px=2.0, name="kamino projector")
    # integer stripe codes: residual is the quantisation of two uniform +-0.5 px errors,
    # rms sqrt(2/12) = 0.41 px (physics), plus whatever lens distortion leaves. Measured 0.4113
    # px on these frames (no draw; the same to 1e-11 under OPENCV_CPU_DISABLE=AVX2,FMA3,
    # NPY_DISABLE_CPU_FEATURES=X86_V3 and OPENBLAS_CORETYPE=Sandybridge; scripts/threshold-figures):
    # the band is 1.5x either side of it (was 0.35-0.6: 1.18x below, 1.46x above)
    assert fit.inlier_fraction > 0.99
    assert 0.27 < fit.rms_error_px < 0.62
    assert fit.orientation == 1
    # the repository's own method: a local homography around each corner (kamino410's
    # calibrate.py) gives projector corners that our single board homography reproduces
    dense = np.stack([code.col_map, code.row_map], axis=-1).astype(float)
    local = []
    for c, r in np.round(corners).astype(int):
        win = np.s_[r - 7:r + 8, c - 7:c + 8]
        ok = code.valid[win]
        rr, cc = np.nonzero(ok)
        src = np.stack([cc + c - 7, rr + r - 7], axis=1).astype(float)
        H, _ = cv2.findHomography(src, dense[win][ok])
        local.append(apply_homography(H, corners[len(local)]))
    gap = np.linalg.norm(np.array(local) - apply_homography(fit.H, corners), axis=1)
    assert gap.mean() < 0.5 and gap.max() < 1.5
    # the reference camera calibration is consistent with this view (pose from its intrinsics)
    fs = cv2.FileStorage(str(shared_data / KAMINO / "calibration_result.xml"), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("cam_int").mat(), fs.getNode("cam_dist").mat()
    obj = np.zeros((63, 3))
    obj[:, :2] = np.mgrid[0:7, 0:9].T.reshape(-1, 2) * 48.0
    _, rvec, tvec = cv2.solvePnP(obj, corners, K, D)
    proj_pts, _ = cv2.projectPoints(obj, rvec, tvec, K, D)
    assert np.sqrt(((proj_pts.reshape(-1, 2) - corners) ** 2).sum(1).mean()) < 0.5
    # off the board (wall and floor are other planes) many points leave the board's plane
    cam_all, proj_all = code.correspondences(step=8)
    assert np.median(reprojection_errors(fit.H, cam_all, proj_all)) > 3 * fit.rms_error_px


def test_mannequin_decoding_coverage_and_consistency(shared_data):
    folder = shared_data / "structured-light-kylemcdonald" / "graycode_mannequin"
    images = np.stack([cv2.imread(str(folder / f"{k}.jpg"), cv2.IMREAD_GRAYSCALE)
                       for k in range(1, 19)])
    rows = decode_gray_threshold(images[0::2], threshold=100)  # 1,3,5... encode rows
    cols = decode_gray_threshold(images[1::2], threshold=100)
    lit = images.max(axis=0) > 100
    assert 60_000 < lit.sum() < 100_000  # 79.6k lit pixels of 307k (SOURCE.txt)
    # over the screen (rows 60-300, cols 160-480; below it are the mannequins' legs) the
    # codes grow down and across the image: the projector is upright
    band_rows = [np.median(rows[r:r + 30][lit[r:r + 30]]) for r in range(60, 300, 30)]
    band_cols = [np.median(cols[:, c:c + 40][lit[:, c:c + 40]]) for c in range(160, 480, 40)]
    assert np.all(np.diff(band_rows) > 0) and np.all(np.diff(band_cols) > 0)
    # locally consistent: a lit pixel's code is within 2 of its 5x5 median nearly everywhere
    for code in (rows, cols):
        med = cv2.medianBlur(code.astype(np.uint16), 5).astype(int)  # codes < 512
        interior = cv2.erode(lit.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        assert np.mean(np.abs(code - med)[interior] <= 2) > 0.9


def test_noise_aware_validity_on_procam_captures_without_their_inverses(shared_data, bench_module):
    """kamino410's captures, positive frames only, checked by decoding with the inverse
    patterns of the same axis (bench/bench_graycode_validity.py): the pixels accepted while
    their expected share of wrong codes, derived from the measured noise, stays within 1 %
    (nothing fitted to these captures). Measured: 99.14 / 99.27 % (cols / rows) of the
    checkable accepted pixels right (old rule 96.4 / 95.7 %), the dim quartile kept right
    90.6 / 91.0 %, the accepted pixels the inverse decoding rejects 13.8 / 14.0 % (old 27-28 %)."""
    f = bench_module("bench_graycode_validity").procam(shared_data)
    for axis in ("cols", "rows"):
        new, old = f[(axis, "new")], f[(axis, "old")]
        assert new["right_of_checkable"] >= 0.987  # 1.5x the 0.86 % error seen (issue: 99 %)
        assert new["dim_kept"] >= 0.859  # 1.5x the 9.4 % loss seen (the issue asks 90 %)
        assert new["inverse_rejects"] <= 0.77 * old["inverse_rejects"]  # 1.5x the ratio 0.51 seen
        assert new["predicted_wrong_accepted"] <= 0.0101  # the rule's own promise (1 %)
        # the confidence tells the misread pixels: a sigma or so, the right ones over ten
        conf = f[(axis, "confidence")]
        assert conf["wrong"] < 2.0 < 5.0 < conf["right"]


def test_noise_aware_validity_on_the_mannequins_keeps_the_dim_decodable_surfaces(shared_data, bench_module):
    """kylemcdonald's mannequins (no inverse patterns): right = within 2 of the accepted 5x5
    median; the dim quartile is taken among the pixels a reference decodes (codes smooth and
    growing along their axis: not the floor, lit only by light scattered from the screen, nor
    the shadows). Measured: 97.67 / 98.42 % (rows / cols) right (old per-pixel rule 84 / 89 %),
    right and decodable 88.2 / 89.9 % (old 56 / 62 %), the decodable dim quartile kept right
    89.0 / 90.9 %."""
    f = bench_module("bench_graycode_validity").mannequins(shared_data)
    for axis in ("cols", "rows"):
        new, old = f[(axis, "new")], f[(axis, "old")]
        assert new["right_of_accepted"] >= 0.965  # 1.5x the 2.33 % error seen
        assert new["right_of_accepted"] > old["right_of_accepted"] + 0.05
        assert new["right_decodable"] > old["right_decodable"] + 0.17  # 1.5x below the 26 points seen
        assert new["dim_kept"] >= 0.835  # 1.5x the 11.0 % loss seen


def _synthetic_gray_capture(seed, *, noise, shape=(96, 240), up=8, scale=0.77, blur_px=0.5):
    """A 256 x 64 projector's positive Gray planes as a camera sees them: 0.77 (0.385 in rows)
    projector pixels per camera pixel with a sub-pixel offset, so stripe edges fall inside
    camera pixels; stripes blurred by a Gaussian of ``blur_px`` projector pixels; amplitude
    120 DN at the top falling to 6 DN at the bottom over a black level of 8 DN; noise of
    variance ``read_var + gain * level``. Returns (col planes, row planes, true col, true row)."""
    rng = np.random.default_rng(seed)
    patterns = gray_code_patterns((64, 256)).astype(np.float32) / 255
    r = np.arange(shape[0]) * scale * 0.5 + 0.37 * (seed + 1)
    c = np.arange(shape[1]) * scale + 0.37 * (seed + 1) + 10
    amp = np.geomspace(120, 6, shape[0])[:, None]

    def capture(pattern):
        fine = cv2.GaussianBlur(cv2.resize(pattern, None, fx=up, fy=up, interpolation=cv2.INTER_NEAREST),
                                (0, 0), blur_px * up)
        seen = fine[(r * up).astype(int)][:, (c * up).astype(int)]
        level = 8.0 + amp * seen
        noisy = level + rng.normal(size=level.shape) * np.sqrt(noise.read_var + noise.gain * level)
        return np.clip(np.round(noisy), 0, 255).astype(np.uint8)

    cols = np.stack([capture(patterns[2 * k]) for k in range(8)])
    rows = np.stack([capture(patterns[2 * (8 + k)]) for k in range(6)])
    return (cols, rows, np.broadcast_to(np.floor(c).astype(int), shape),
            np.broadcast_to(np.floor(r).astype(int)[:, None], shape))


def test_expected_error_rate_holds_where_the_truth_is_known():
    """On synthetic captures with sub-pixel stripe edges, blur and the noise model's noise,
    the pixels accepted at an expected 1 % of wrong codes are wrong 0.59-0.83 % of the time
    (6 seeds, both axes; the model's flat prior on an edge bit's level makes it a little
    cautious); every bit 0.5 sigma clear, a rule that ignores the noise's tails, is wrong
    far more often, so the bound can fail."""
    noise = CaptureNoise(0.6, 0.05)
    for seed in (0, 3):
        cols, rows, true_c, true_r = _synthetic_gray_capture(seed, noise=noise)
        lo, hi = np.minimum(cols.min(0), rows.min(0)), np.maximum(cols.max(0), rows.max(0))
        for planes, truth in ((cols, true_c), (rows, true_r)):
            code, valid, _, misread = decode_gray_per_pixel(planes, noise=noise, lo=lo, hi=hi, planes=14)
            assert 0.6 < valid.mean() < 0.85  # 72-74 % accepted
            assert np.mean(code[valid] != truth[valid]) <= 0.0125  # 1.5x the 0.83 % seen
            assert misread[valid].mean() <= 0.0101
            code, lax, _, _ = decode_gray_per_pixel(planes, noise=noise, lo=lo, hi=hi, planes=14,
                                                   min_confidence=0.5)
            assert np.mean(code[lax] != truth[lax]) > 0.02


def test_mid_level_noise_from_the_order_statistics():
    """The variance of the greatest of K standard normal values (the mid level's noise) equals
    a sample's: K = 10 gives 0.344 (sampled over 200k draws: within 0.01)."""
    draws = np.random.default_rng(1).standard_normal((200_000, 10)).max(axis=1)
    # Monte Carlo, 200 000 draws: the variance's standard error is ~0.0011 (v_10 = 0.344 x
    # sqrt(2 / n)), 0.01 is 9 of them
    assert abs(extreme_variance(10) - draws.var()) < 0.01
    # by definition: one sample's extreme is the sample (unit variance); float rounding only
    assert abs(extreme_variance(1) - 1.0) < 1e-6
    # an identity: float64 rounding only
    assert abs(confidence_scale(20) - np.sqrt(2) * np.sqrt(1 + extreme_variance(10) / 2)) < 1e-12
    # the code's misread probability from its bits: one weak bit at confidence = scale is Phi(-1)
    p = code_misread_probability([np.array([confidence_scale(20)]), np.array([40.0])], planes=20)
    # Phi(-1) = 0.158655 (the normal distribution, to its 6 printed digits)
    assert abs(p[0] - 0.158655) < 1e-5
    accepted, limit = accept_at_error_rate(np.array([0.0, 0.0, 0.01, 0.02, 0.5]), 0.01)
    assert accepted.tolist() == [True, True, True, True, False] and limit == 0.02  # mean 0.0075


def test_decoder_reports_each_pixels_confidence(shared_data):
    """decode_gray_code's confidence is the weakest bit's |pattern - inverse| in noise sigmas:
    the noise-aware validity (min_confidence) is exactly the pixels whose confidence reaches it
    (among those lit and inside the projector), and its pixels decode as the default rule's."""
    folder = shared_data / KAMINO / "capture_0"
    stack = np.stack([cv2.imread(str(folder / f"graycode_{k:02d}.png"), cv2.IMREAD_GRAYSCALE) for k in range(42)])
    default = decode_gray_code(stack, proj_shape_rc=(768, 1024))
    aware = decode_gray_code(stack, proj_shape_rc=(768, 1024), min_confidence=3.0)
    assert default.confidence.shape == stack.shape[1:] and default.noise == aware.noise
    assert 0.1 < aware.noise.read_var < 10 and 0 <= aware.noise.gain < 1  # DN^2, 8-bit camera
    assert np.all(aware.confidence[aware.valid] >= 3.0)
    both = default.valid & aware.valid
    assert both.mean() > 0.4
    np.testing.assert_array_equal(default.col_map[both], aware.col_map[both])
