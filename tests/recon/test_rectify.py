"""Rectification against an analytic scene, validity, linearisation, saturation, streaming."""

from dataclasses import replace

import numpy as np
import pytest

from engine.errors import SacError
from engine.geometry.homography import apply_homography, orientation_sign
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.handmade import grid_calibration
from engine.recon.rectify import plan_rectification, rectify, saturation_mask
from engine.recon.stream import TrialStream

AMP = 500.0


def scene(cols, rows):
    """A smooth analytic radiance on the reference plane (wavelengths ~30 px)."""
    return 1000.0 + AMP * np.sin(2 * np.pi * cols / 37.0) * np.cos(2 * np.pi * rows / 29.0) + 0.5 * cols


def analytic_frames(cal, radiance=scene, *, encode=lambda v: v):
    """Physical frames: each region pixel shows the scene at the reference point it sees."""
    fmt = cal.camera_format
    frames = np.zeros(fmt.array_shape, np.float64)
    for cam in cal.cameras:
        row0, col0, rows, cols = cam.region_rc
        cc, rr = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
        ref = apply_homography(np.linalg.inv(cam.region_from_ref()), np.stack([cc, rr], -1))
        frames[cam.physical_index, row0:row0 + rows, col0:col0 + cols] = encode(
            radiance(ref[..., 0], ref[..., 1]))
    info = np.iinfo(fmt.dtype)
    return np.clip(np.rint(frames), info.min, info.max).astype(fmt.dtype)


@pytest.fixture(scope="module")
def rig():
    # margin < 0: the reference grid overflows each region, so part of it is unseen
    cal = grid_calibration(grid_rc=(2, 3), camera_region_rc=(150, 200), ref_shape_rc=(120, 160),
                           margin=-0.06, seed=4)
    return cal, plan_rectification(cal)


def _ref_grid(plan):
    rows, cols = plan.ref_shape_rc
    return np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))


def test_rectified_views_match_the_scene_including_mirrored_cameras(rig):
    cal, plan = rig
    assert {orientation_sign(c.frame_from_ref) for c in cal.cameras} == {1, -1}
    views = rectify(analytic_frames(cal), plan)
    assert views.shape == (6, 120, 160) and views.dtype == np.float32
    truth = scene(*_ref_grid(plan))
    for k in range(6):
        err = np.abs(views[k] - truth)[plan.valid[k]]
        # measured: mean <= 0.73 of 5 (6.8x), max <= 3.19 of 15 (4.7x)
    assert err.mean() < 0.01 * AMP and err.max() < 0.03 * AMP, k


def test_validity_is_exactly_the_part_of_the_reference_inside_each_region(rig):
    cal, plan = rig
    cc, rr = _ref_grid(plan)
    for k, cam in enumerate(cal.cameras):
        row0, col0, rows, cols = cam.region_rc
        frame_pts = apply_homography(cam.frame_from_ref, np.stack([cc, rr], -1))
        inside = ((frame_pts[..., 0] >= col0) & (frame_pts[..., 0] <= col0 + cols - 1)
                  & (frame_pts[..., 1] >= row0) & (frame_pts[..., 1] <= row0 + rows - 1))
        np.testing.assert_array_equal(plan.valid[k], inside)
        # the views' geometry, no draw: measured 0.79-0.81; 0.5 is 1.58x under (was 0.6, 1.32x)
    assert 0.5 < inside.mean() < 0.99  # part unseen, as the negative margin intends


def test_linearisation_hook_is_applied_before_warping(rig):
    cal, plan = rig
    top = 3000.0
    frames = analytic_frames(cal, encode=lambda v: 65535 * (v / top) ** (1 / 2.2))
    linear = rectify(frames, plan, linearize=lambda fr: top * (fr / 65535.0) ** 2.2)
    raw = rectify(frames, plan)
    truth = scene(*_ref_grid(plan))
    err_lin = np.abs(linear[0] - truth)[plan.valid[0]].mean()
    err_raw = np.abs(raw[0] * top / 65535.0 - truth)[plan.valid[0]].mean()
    assert err_lin < 0.01 * AMP  # measured 0.66 of 5 (7.6x); the raw one 800 (60x the bound below)
    assert err_raw > 20 * err_lin


def test_uint8_frames_are_not_rounded_by_the_warp():
    cal = grid_calibration(grid_rc=(1, 2), camera_region_rc=(150, 200), ref_shape_rc=(120, 160),
                           camera_dtype="uint8", seed=2)
    plan = plan_rectification(cal)
    frames = analytic_frames(cal, lambda c, r: 100 + 0.37 * c + 0.21 * r)  # a ramp, exact in bilinear
    views = rectify(frames, plan)
    cc, rr = _ref_grid(plan)
    err = np.abs(views - (100 + 0.37 * cc + 0.21 * rr))[plan.valid]
    assert err.mean() < 0.3  # quantisation of the frame only (a rounding warp gives ~0.4)
    assert len(np.unique(views[0][plan.valid[0]] % 1)) > 100


def test_saturation_is_mapped_to_the_reference_pixels_that_used_it(rig):
    cal, plan = rig
    frames = analytic_frames(cal)
    assert saturation_mask(frames, plan) is None
    cam = cal.cameras[4]
    target_cr = np.array([80.0, 60.0])
    col, row = apply_homography(cam.frame_from_ref, target_cr[None])[0]
    frames[0, int(round(row)) - 1:int(round(row)) + 2, int(round(col)) - 1:int(round(col)) + 2] = 65535
    sat = saturation_mask(frames, plan)
    assert sat[[0, 1, 2, 3, 5]].sum() == 0  # integer counts: exact
    hits = np.argwhere(sat[4])
    assert 1 <= len(hits) < 40
    assert np.abs(hits[:, ::-1] - target_cr).max() < 5  # measured 1.0 px


def test_bad_frames_and_regions_raise(rig):
    cal, plan = rig
    with pytest.raises(SacError, match=r"trial 5: camera frame array has shape \(1, 10, 10\)"):
        rectify(np.zeros((1, 10, 10), np.uint16), plan, what="trial 5")
    cam = replace(cal.cameras[0], region_rc=(250, 0, 150, 200))
    with pytest.raises(SacError, match="camera 'cam0': region_rc"):
        plan_rectification(replace(cal, cameras=(cam, *cal.cameras[1:])))
    with pytest.raises(SacError, match="linearize returned shape"):
        rectify(analytic_frames(cal), plan, linearize=lambda f: f[:, :-1])


def test_stream_matches_rectify_then_add_trial_and_flags_saturation(rig):
    cal, plan = rig
    rng = np.random.default_rng(0)
    base = analytic_frames(cal)
    reference = ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid)
    streams = [TrialStream(plan, ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid),
                           workers=w, keep_views=keep) for w, keep in ((1, True), (2, True), (2, False))]
    for t in range(5):
        frames = np.clip(base * rng.uniform(0.5, 1.5), 0, 65535).astype(np.uint16)
        if t == 2:
            frames[0, 10:14, 10:14] = 65535  # inside camera 0's region
        lit = rng.random(plan.ref_shape_rc) < 0.5
        extract = lit & (rng.random(plan.ref_shape_rc) < 0.9)
        reference.add_trial(rectify(frames, plan), lit=lit, extract=extract,
                            saturated=saturation_mask(frames, plan))
        for stream in streams:
            stream.add_trial(frames, lit=lit, extract=extract)
        np.testing.assert_allclose(streams[1].views, rectify(frames, plan))
    for stream in streams:
        for name in ("S1", "S0", "Sm", "n1", "n0", "sat_trials"):
            # the same sums accumulated in chunks: float rounding only, by construction
            np.testing.assert_allclose(stream.accumulator.arrays[name], reference.arrays[name],
                                       rtol=1e-6)
        assert stream.accumulator.saturated_trials[0].any()
        assert not stream.accumulator.saturated_trials[1:].any()
        stream.close()


def test_stream_rejects_non_finite_linearised_frames_without_touching_the_sums(rig):
    cal, plan = rig
    acc = ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid)

    def broken(frames):
        out = frames.astype(np.float32)
        out[0, 200, 300] = np.nan  # camera 4's region (row 150.., col 200..)
        return out

    lit = np.ones(plan.ref_shape_rc, bool)
    with TrialStream(plan, acc, linearize=broken) as stream:
        with pytest.raises(SacError, match=r"trial 0: view 4 \(cam4\) holds non-finite"):
            stream.add_trial(analytic_frames(cal), lit=lit, extract=lit)
    assert acc.trial_count == 0 and not acc.all_trials_sum().any()
    with pytest.raises(SacError, match="does not match the rectification plan"):
        TrialStream(plan, ConfocalAccumulator((2, 3, 4), projector_count=4))


def test_saturation_uses_the_sensor_white_level(rig):
    cal, _ = rig
    fmt = cal.camera_format
    if not hasattr(fmt, "white_level"):
        pytest.skip("FrameFormat has no white_level in this tree")
    cal12 = replace(cal, camera_format=replace(fmt, white_level=4095))
    plan = plan_rectification(cal12)
    frames = np.clip(analytic_frames(cal), 0, 4000).astype(np.uint16)
    assert saturation_mask(frames, plan) is None
    frames[0, 20:23, 20:23] = 4095  # a 12-bit sensor's white, far below 65535
    assert saturation_mask(frames, plan)[0].any()


def test_frames_from_views_is_the_inverse_of_rectification(rig):
    from engine.recon.handmade import frames_from_views

    cal, plan = rig
    truth = scene(*_ref_grid(plan)).astype(np.float32)
    views = rectify(frames_from_views(np.repeat(truth[None], 6, 0), cal), plan)
    inner = plan.valid & np.roll(plan.valid, 3, 1) & np.roll(plan.valid, -3, 1) \
        & np.roll(plan.valid, 3, 2) & np.roll(plan.valid, -3, 2)
    err = np.abs(views - truth)[inner]
    assert err.mean() < 0.02 * AMP  # measured 1.87 of 10 (5.3x)
