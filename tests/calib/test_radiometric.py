"""Camera and projector responses: real brackets against reference curves, synthetic devices."""

import cv2
import numpy as np
import pytest

from engine.calib.radiometric import (Response, camera_response_from_brackets, gamma_response,
                                      linear_response, linearise, predistort,
                                      projector_ramp_levels, projector_response_from_ramp)
from engine.errors import SacError


def _log_curve_error(ours, ref, *, at=128, codes=slice(32, 193)):
    """Max |log ours - log ref| over ``codes`` once both are normalised at code ``at``."""
    a = np.log(ours) - np.log(ours[at])
    b = np.log(ref) - np.log(ref[at])
    return float(np.abs(a - b)[codes].max()), float(np.corrcoef(a[codes], b[codes])[0, 1])


def test_frobisher_curve_matches_colour_hdri_reference(shared_data):
    folder = shared_data / "hdr-frobisher-colour"
    images = [cv2.imread(str(folder / f"IMG_{k}.jpg")) for k in (2600, 2601, 2602)]
    resp = camera_response_from_brackets(images, [0.125, 1.0, 8.0])  # EXIF times
    assert resp.linear.shape == (256, 3) and resp.max_code == 255
    ref = np.load(folder / "reference_npy" / "test_camera_response_function_Debevec1997_crfs.npy")
    ref = ref[:, ::-1]  # colour-hdri is RGB, OpenCV BGR
    for c in range(3):
        err, corr = _log_curve_error(resp.linear[:, c], np.maximum(ref[:, c], 1e-6),
                                     codes=slice(24, 193))
        # measured: max log error 0.083 (B), 0.148 (G), 0.093 (R) over codes 24-192, r >= 0.998,
        # the same to 4 digits with OpenCV's AVX2 or numpy's X86_V3 kernels off
        # (scripts/run-kernels); limits 1.5x that: 0.23 and 1 - r <= 0.005
        assert err < 0.23 and corr > 0.995, (c, err, corr)


@pytest.fixture(scope="module")
def memorial(shared_data):
    folder = shared_data / "hdr-memorial-debevec"
    rows = [line.split() for line in (folder / "image_list.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")]
    images = [cv2.imread(str(folder / r[0])) for r in rows]
    times = np.array([1.0 / float(r[2]) for r in rows])  # t = 1 / (1/shutter_speed)
    radiance = cv2.imread(str(folder / "memorial_std_header.hdr"), cv2.IMREAD_UNCHANGED)
    return images, times, radiance


def test_memorial_curve_matches_the_published_radiance_map(memorial):
    images, times, radiance = memorial
    assert len(images) == 16 and times[0] == 32.0 and times[-1] == 1.0 / 1024
    resp = camera_response_from_brackets(images, times)
    border = np.all(images[8] == [255, 0, 0], axis=-1)  # pure blue = shifted border areas
    log_e = np.log(np.maximum(radiance, 1e-8))
    for c in range(3):
        # the reference curve: the median of log(E t) over every pixel that shows code k
        codes = np.concatenate([im[..., c][~border] for im in images])
        log_et = np.concatenate([(log_e[..., c] + np.log(t))[~border] for t in times])
        order = np.argsort(codes, kind="stable")
        sorted_log = log_et[order]
        edges = np.searchsorted(codes[order], np.arange(257))
        ref = np.array([np.median(sorted_log[edges[k]:edges[k + 1]]) if edges[k + 1] > edges[k]
                        else np.nan for k in range(256)])
        err, corr = _log_curve_error(resp.linear[:, c], np.exp(ref))
        # measured: 0.212 (blue), 0.149, 0.126 over codes 32-192; correlation 0.998-0.999, the
        # same with OpenCV's AVX2 or numpy's X86_V3 kernels off; limits 1.5x: 0.32, 1 - r <= 0.01
        assert err < 0.32 and corr > 0.99, (c, err, corr)
    # merged with this response, the bracket reproduces Debevec's radiance map
    merged = cv2.createMergeDebevec().process(images, times.astype(np.float32),
                                              resp.linear.reshape(256, 1, 3).astype(np.float32))
    ok = ~border & (radiance.min(axis=-1) > 0)
    r = np.corrcoef(np.log(merged[ok].ravel() + 1e-9), np.log(radiance[ok].ravel()))[0, 1]
    assert r > 0.975  # measured 0.989 (1 - r = 0.011, limit 0.025), the same on every kernel set


def test_robertson_also_runs_and_fills_unseen_codes(memorial):
    images, times, _ = memorial
    resp = camera_response_from_brackets(images[::3], times[::3], method="robertson")
    assert np.all(np.isfinite(resp.linear)) and np.all(np.diff(resp.linear, axis=0) >= 0)


def _synthetic_bracket(gamma, rng, times, *, dtype=np.uint8):
    radiance = np.exp(rng.uniform(np.log(0.02), np.log(4.0), (120, 160)))
    top = np.iinfo(dtype).max
    return [np.clip(np.round(top * np.clip(radiance * t, 0, 1) ** (1 / gamma)
                             + rng.normal(0, 0.3 * top / 255, radiance.shape)), 0, top).astype(dtype)
            for t in times], radiance


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_gamma_camera_is_linearised(dtype):
    rng = np.random.default_rng(0)
    times = [1 / 16, 1 / 8, 1 / 4, 1 / 2, 1.0]
    images, radiance = _synthetic_bracket(2.2, rng, times, dtype=dtype)
    resp = camera_response_from_brackets(images, times)
    assert resp.max_code == np.iinfo(dtype).max
    lin = linearise(images[2], resp)
    ok = (images[2] > 0.05 * resp.max_code) & (images[2] < 0.95 * resp.max_code)
    ratio = lin[ok] / (radiance[ok] * times[2])
    # linear in light: the ratio to the true exposure is constant (the scale is arbitrary)
    assert np.std(np.log(ratio)) < 0.03
    raw = (images[2][ok].astype(float) / resp.max_code) / (radiance[ok] * times[2])
    assert np.std(np.log(raw)) > 0.3  # without linearisation it is far from constant


def test_linearise_lut_and_interpolation_agree():
    frame8 = np.arange(256, dtype=np.uint8).reshape(16, 16)
    g8 = gamma_response(2.2)
    # a LUT entry per 8-bit code: exact at the codes up to float rounding (by construction)
    np.testing.assert_allclose(linearise(frame8, g8), (np.arange(256) / 255.0).reshape(16, 16) ** 2.2,
                               atol=1e-6)
    frame16 = (np.arange(0, 65536, 97, dtype=np.uint32)).astype(np.uint16)
    g16 = gamma_response(2.2, max_code=65535, knots=1024)
    np.testing.assert_allclose(linearise(frame16, g16), (frame16 / 65535.0) ** 2.2, atol=2e-4)
    # the linear response is the identity: float rounding only (by construction)
    np.testing.assert_allclose(linearise(frame16, linear_response(max_code=65535)), frame16 / 65535.0,
                               atol=1e-6)
    with pytest.raises(SacError, match="codes up to 255"):
        linearise(frame16, g8)
    # a frame with more pixels than codes looks each code up in the curve interpolated at
    # every code: the same values as interpolating each pixel, to the last bit
    every = np.random.default_rng(0).permutation(np.arange(2 * 65536) % 65536).astype(np.uint16)
    for response in (g16, gamma_response(2.2, max_code=65535, knots=257)):
        per_pixel = np.interp(every, response.codes, response.linear[:, 0]).astype(np.float32)
        np.testing.assert_array_equal(linearise(every.reshape(2, 256, 256), response).ravel(), per_pixel)


def test_all_under_or_over_exposed_brackets_refused():
    dark = [np.full((50, 50), 3, np.uint8), np.full((50, 50), 6, np.uint8)]
    with pytest.raises(SacError, match="cam0: all 2 brackets are under-exposed"):
        camera_response_from_brackets(dark, [0.01, 0.02], name="cam0")
    bright = [np.full((50, 50), 252, np.uint8), np.full((50, 50), 255, np.uint8)]
    with pytest.raises(SacError, match="over-exposed"):
        camera_response_from_brackets(bright, [0.5, 1.0])
    with pytest.raises(SacError, match="distinct positive"):
        camera_response_from_brackets(dark, [0.01, 0.01])


def test_projector_gamma_measured_through_camera_and_inverted():
    proj_gamma, cam_gamma = 2.2, 1.8
    levels = projector_ramp_levels(17)
    light = 0.02 + 0.9 * (levels / 255.0) ** proj_gamma  # with a black level (stray light)
    camera = gamma_response(cam_gamma)
    seen = np.round(255 * light ** (1 / cam_gamma)).astype(np.uint8)  # the camera's codes
    resp = projector_response_from_ramp(levels, linearise(seen, camera))
    wanted = np.linspace(0, 1, 101)
    codes = predistort(wanted, resp)
    produced = ((codes / 255.0) ** proj_gamma)  # relative light, black level removed
    # linear in light within the ramp's interpolation and 8-bit quantisation
    assert np.abs(produced - wanted).max() < 0.02
    naive = (np.round(wanted * 255) / 255.0) ** proj_gamma
    assert np.abs(naive - wanted).max() > 0.2


def test_off_plane_residual_returns_to_linear_value_after_calibration():
    """The normalised estimator C = E1 - f F at an off-plane point (paper eq. 1, f = 1/2).

    The point receives light from M projectors, each independently lit with probability f;
    a linear camera gives E1 = f W and C = 0; a gamma camera does not; linearised, it does.
    """
    rng = np.random.default_rng(5)
    M, N, f = 16, 4000, 0.5
    lit = rng.random((N, M)) < f  # per trial, which projectors light the off-plane point
    extracted = rng.random(N) < f  # the trials in which the camera pixel's tile is extracted
    irradiance = lit.sum(axis=1) / M  # W = 1 when every projector is on
    camera = gamma_response(2.2)

    def residual(codes, flood_code, response):
        I = linearise(codes, response).astype(float)
        F = float(linearise(np.array([flood_code], np.uint8), response)[0])
        return (I[extracted].mean() - f * F) / F

    codes = np.round(255 * (0.9 * irradiance) ** (1 / 2.2)).astype(np.uint8)
    flood = np.uint8(round(255 * 0.9 ** (1 / 2.2)))
    lin_codes = np.round(255 * 0.9 * irradiance).astype(np.uint8)
    lin_flood = np.uint8(round(255 * 0.9))
    linear_value = residual(lin_codes, lin_flood, linear_response())
    uncalibrated = residual(codes, flood, linear_response())
    calibrated = residual(codes, flood, camera)
    assert abs(linear_value) < 0.02
    assert uncalibrated > 0.15  # a gamma camera lifts the off-plane mean: a false signal
    assert abs(calibrated - linear_value) < 0.02


def test_response_json_round_trip():
    resp = gamma_response(2.2, knots=33)
    back = Response.from_json(resp.to_json())
    np.testing.assert_array_equal(back.codes, resp.codes)
    np.testing.assert_array_equal(back.linear, resp.linear)
    assert back.kind == "gamma" and back.max_code == 255
    with pytest.raises(SacError, match="radiometry"):
        Response.from_json({"kind": "x", "codes": [1, 0], "linear": [0, 1], "max_code": 255})


def test_simulated_bench_gamma_camera_and_projector_calibrated_to_linear():
    """On the simulated demo bench with a gamma-2.2 camera (12-bit, black level 64) and a
    gamma-2.2 projector: the camera response from a bracket matches the simulator's, and
    patterns pre-distorted through the projector response measured with it are linear."""
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig_document, rig_from_dict
    from engine.sim.load import make_renderer
    from engine.sim.truth import calibration_from_truth

    doc = load_rig_document("demo")
    doc["camera"].update(response="gamma", response_gamma=2.2)
    doc["projector"]["gamma"] = 2.2
    rig = build_rig(rig_from_dict(doc))
    truth = calibration_from_truth(rig)
    cam_true = Response.from_json(truth.radiometry["camera"])
    fmt = truth.projector_format
    target = make_renderer(rig, "target", seed=0)  # a checker board: a range of radiances
    times = [0.05 * 2.0 ** k for k in range(-4, 3)]
    flood = np.full(fmt.array_shape, fmt.max_value, fmt.dtype)
    bracket = [target.render(flood, exposure_s=t)[0] for t in times]
    white = (1 << rig.spec.camera.bit_depth) - 1
    cam = camera_response_from_brackets(bracket, times, white_level=white,
                                        black_level=rig.spec.camera.black_level_dn)
    codes = np.linspace(64, 4000, 40)
    ours = np.interp(codes, cam.codes, cam.linear[:, 0])
    true = np.interp(codes, cam_true.codes, cam_true.linear[:, 0])
    # as a fraction of full scale (both 1 at code 4000), with 0 at the black level
    err = np.abs(ours / ours[-1] - true / true[-1])
    assert err.max() < 0.04, err.max()  # measured 0.024
    # the projector, measured through the recovered camera response on a plain screen
    screen = make_renderer(rig, "screen", seed=1)
    r0, c0, h, w = truth.cameras[5].region_rc
    centre = np.s_[r0 + h // 4:r0 + 3 * h // 4, c0 + w // 4:c0 + 3 * w // 4]

    def light(code):
        frame = screen.render(np.full(fmt.array_shape, code, fmt.dtype))[0]
        return float(linearise(frame[centre], cam).mean())

    levels = projector_ramp_levels(17, dtype=fmt.dtype)
    proj = projector_response_from_ramp(levels, [light(v) for v in levels])
    wanted = np.linspace(0.0, 1.0, 5)
    seen = np.array([light(c) for c in predistort(wanted, proj, dtype=fmt.dtype)])
    seen = (seen - seen[0]) / (seen[-1] - seen[0])
    assert np.abs(seen - wanted).max() < 0.03
    naive = np.array([light(c) for c in np.round(wanted * fmt.max_value).astype(fmt.dtype)])
    naive = (naive - naive[0]) / (naive[-1] - naive[0])
    assert np.abs(naive - wanted).max() > 0.2  # gamma 2.2: a half level gives a fifth of the light


def test_responses_from_a_calibration():
    from engine.calib.radiometric import camera_response_of, projector_response_of
    from engine.base.frames import FrameFormat
    from engine.calib.structure import Calibration

    def calib(radiometry, camera_format):
        return Calibration("r", (10, 10), 1.0, 100.0, (), (), FrameFormat(1, (8, 8), "uint8"),
                           camera_format, radiometry=radiometry)

    fmt16 = FrameFormat(2, (8, 8), "uint16")
    plain = calib({}, fmt16)
    np.testing.assert_allclose(linearise(np.array([0, 32768, 65535], np.uint16), camera_response_of(plain)),
                               [0.0, 32768 / 65535, 1.0], rtol=1e-6)
    assert projector_response_of(plain) is None
    twelve = calib({}, FrameFormat(1, (8, 8), "uint16", white_level=4095))  # 12-bit data
    np.testing.assert_allclose(linearise(np.array([0, 2048, 4095, 5000], np.uint16),
                                         camera_response_of(twelve)), [0, 2048 / 4095, 1, 1], rtol=1e-6)
    two = calib({"camera": [gamma_response(2.2, max_code=65535).to_json(),
                            linear_response(max_code=65535).to_json()],
                 "projector": gamma_response(2.0).to_json()}, fmt16)
    assert camera_response_of(two, 0).kind == "gamma" and camera_response_of(two, 1).kind == "linear"
    assert projector_response_of(two).kind == "gamma"
    with pytest.raises(SacError, match="no camera response for physical device 2"):
        camera_response_of(two, 2)


def test_our_response_is_at_least_as_good_as_opencvs_raw_curve_on_both_sets(shared_data, bench_module):
    """The product's curve (a smooth monotone fit of OpenCV's Debevec solve) against that
    solve as it comes, from the same samples (bench/bench_crf.py prints every figure)."""
    crf = bench_module("bench_crf")
    memorial = crf.load_memorial(shared_data)
    raw, ours = (crf.opencv_raw(memorial["images"], memorial["times"]),
                 crf.product(memorial["images"], memorial["times"]))
    assert np.all(np.diff(ours, axis=0) > 0)            # strictly increasing
    assert np.all(np.diff(raw, axis=0).min(axis=0) < 0)  # OpenCV's is not, in every channel
    # smooth: no larger kink in log light than OpenCV's curve has. The largest kinks are the same
    # one (0.3145803391130 in both: the fit keeps it), a tie that the last bits decide: under
    # OPENBLAS_CORETYPE=Sandybridge ours came out 9e-16 larger (scripts/run-kernels), so the
    # comparison allows float64 rounding
    kink = [np.abs(np.diff(np.log(c[8:248]), 2, axis=0)).max() for c in (ours, raw)]
    assert kink[0] <= kink[1] * (1 + 1e-9)
    # measured: merged-HDR log r 0.9891 vs 0.9813; single-frame spread 0.413 vs 0.691 pooled,
    # worst frame 1.489 vs 1.573
    assert crf.merged_log_r(memorial, ours) >= crf.merged_log_r(memorial, raw)
    (ours_pooled, ours_each), (raw_pooled, raw_each) = (crf.frame_spreads(memorial, c) for c in (ours, raw))
    assert ours_pooled <= raw_pooled and ours_each.max() <= raw_each.max()
    frobisher = crf.load_frobisher(shared_data)
    raw, ours = (crf.opencv_raw(frobisher["images"], frobisher["times"]),
                 crf.product(frobisher["images"], frobisher["times"]))
    # measured: pair spread 0.0441 both; curve error vs colour-hdri 0.094 / 0.150 / 0.095 both
    assert crf.pair_spreads(frobisher, ours)[0] <= crf.pair_spreads(frobisher, raw)[0]
    # (where OpenCV's curve is already monotone ours equals it: 1e-16 of rounding)
    assert all(a <= b + 1e-12 for a, b in zip(crf.reference_errors(frobisher, ours),
                                              crf.reference_errors(frobisher, raw)))
