"""Camera-space live sums: equal to today's warp-then-accumulate path where a trial's class is
constant over a pixel's footprint, windows equal to the batch of their trials, balanced blocks."""

import cv2
import numpy as np
import pytest

from engine.errors import SacError
from engine.live.camera_space import plan_camera_space
from engine.live.schedule import check_window, pattern_of_trial
from engine.live.window import LiveAccumulator
from engine.patterns.sequence import generate
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.handmade import grid_calibration
from engine.recon.rectify import plan_rectification
from engine.recon.stream import TrialStream


@pytest.fixture(scope="module")
def rig():
    cal = grid_calibration(grid_rc=(2, 2), camera_region_rc=(150, 180), ref_shape_rc=(120, 144),
                           seed=1)
    # the fixed grid: tile interiors (a class constant in every trial) exist to compare on
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=12, tile_px=12, margin_px=2,
                        grid_offsets="fixed")
    return cal, patterns


def smooth_frames(cal, n, seed=0, noise=0):
    """A textured (smooth) scene, 12-bit, with optional per-frame shot-like noise."""
    rng = np.random.default_rng(seed)
    shape = cal.camera_format.array_shape
    base = cv2.GaussianBlur(rng.random(shape[1:]).astype(np.float32), (0, 0), 3.0)
    base = 300 + 3000 * (base - base.min()) / np.ptp(base)
    return [np.clip(base + rng.normal(0, noise, base.shape) if noise else base, 0, 4095)
            .astype(np.uint16)[None] for _ in range(n)]


def interior(masks, radius=2):
    """Reference pixels whose class (extract / margin / dark) is the same over a
    (2 radius + 1)^2 neighbourhood in every trial."""
    k = np.ones((2 * radius + 1,) * 2, np.uint8)
    keep = np.ones(masks[0][0].shape, bool)
    for lit, extract in masks:
        for m in (extract, lit & ~extract, ~lit):
            u8 = m.astype(np.uint8)
            keep &= (cv2.erode(u8, k) == cv2.dilate(u8, k))
    return keep


def test_equals_todays_path_inside_tiles_and_stays_close_at_borders(rig):
    cal, patterns = rig
    frames = smooth_frames(cal, len(patterns))
    plan = plan_rectification(cal)
    today = TrialStream(plan, ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid),
                        workers=1)
    live = LiveAccumulator(plan_camera_space(cal, patterns))
    masks = [patterns.trial(p) for p in range(len(patterns))]
    for p, frame in enumerate(frames):
        today.add_trial(frame, lit=masks[p][0], extract=masks[p][1])
        live.add_trial(frame, p)
    acc, ref = live.accumulator(), today.accumulator
    inside = interior(masks)[None] & plan.valid
    level = ref.extracted_mean()[ref.extracted_valid()].mean()
    for mine, theirs, valid in ((acc.extracted_mean(), ref.extracted_mean(), ref.extracted_valid()),
                                (acc.dark_mean(), ref.dark_mean(), ref.dark_valid())):
        both = valid & inside
        assert both.sum() > 0.08 * valid.sum()   # the centres of the tiles
        # today's path warps uint16 frames to uint16: each sample is rounded to a whole grey
        # level there, never here
        # by construction: today's path rounds each sample to a whole grey level, half a level at most (+ float rounding)
        np.testing.assert_allclose(mine[both], theirs[both], rtol=0, atol=0.5 + 1e-3)
        # at class borders the two differ by how much of the neighbour each blends in
        border = valid & ~inside & plan.valid
        assert np.percentile(np.abs(mine - theirs)[border], 95) < 0.02 * level
    np.testing.assert_allclose(acc.synthesized_floodlit().image[plan.valid],
                               ref.synthesized_floodlit().image[plan.valid], atol=0.5 / patterns.fill + 1e-3)
    today.close()


@pytest.mark.parametrize("sums", ["pattern", "class"])
@pytest.mark.parametrize("period", [24, 12, 8])   # 24: one frame per pattern sum, replaced; 8 does not divide 24: add-and-subtract path
def test_window_equals_the_batch_of_its_trials_exactly(rig, period, sums):
    cal, _ = rig
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=period, tile_px=12,
                        margin_px=2)
    plan = plan_camera_space(cal, patterns)
    W, total = 24, 24 * 2 + 5
    frames = smooth_frames(cal, total, noise=40)
    row0, col0 = cal.cameras[0].region_rc[:2]
    frames[20][0, row0 + 40:row0 + 50, col0 + 40:col0 + 50] = plan.saturation_level  # leaves the window again
    window = LiveAccumulator(plan, window=W, sums=sums)
    for t in range(total):   # kept frames (no copy) and copied ones alternate in the ring
        window.add_trial(frames[t], pattern_of_trial(t, period), keep=t % 3 == 0)
    batch = LiveAccumulator(plan)
    for t in range(total - W, total):
        batch.add_trial(frames[t], pattern_of_trial(t, period))
    mine, theirs = window.camera_sums(), batch.camera_sums()
    for name in ("Sa", "S1", "S0", "n1", "n0"):
        np.testing.assert_array_equal(mine[name], theirs[name])   # integer sums: bit-exact
    a, b = window.accumulator(), batch.accumulator()
    np.testing.assert_array_equal(a.differential().image, b.differential().image)
    assert not a.saturated_trials.any()   # the saturated trial left the window
    assert window.trial_count == W and window.ring_bytes == W * frames[0].nbytes


@pytest.mark.parametrize("sums", ["pattern", "class"])
def test_replayed_frames_leaving_as_they_arrive_keep_the_sums_exact(rig, sums):
    """The GUI replays one recorded cycle: the frame leaving the window is the very one that
    arrives again (kept by reference), so the sums stay the batch's of the last W trials."""
    cal, patterns = rig
    P = len(patterns)
    plan = plan_camera_space(cal, patterns)
    frames = smooth_frames(cal, P, noise=40)
    frames[3][0, 40:50, 40:50] = plan.saturation_level
    window = LiveAccumulator(plan, window=2 * P, sums=sums)
    total = 5 * P + 3
    for t in range(total):
        window.add_trial(frames[t % P], t % P, keep=True)
    batch = LiveAccumulator(plan)
    for t in range(total - 2 * P, total):
        batch.add_trial(frames[t % P], t % P)
    mine, theirs = window.camera_sums(), batch.camera_sums()
    for name in ("Sa", "S1", "S0", "n1", "n0"):
        np.testing.assert_array_equal(mine[name], theirs[name])   # integer sums: bit-exact
    a, b = window.accumulator(), batch.accumulator()
    np.testing.assert_array_equal(a.saturated_trials, b.saturated_trials)
    np.testing.assert_array_equal(a.differential().image, b.differential().image)


def test_saturation_inside_the_window_is_flagged(rig):
    cal, patterns = rig
    plan = plan_camera_space(cal, patterns)
    live = LiveAccumulator(plan, window=12)
    frames = smooth_frames(cal, 12)
    row0, col0, rows, cols = cal.cameras[0].region_rc
    frames[5][0, row0 + rows // 2:row0 + rows // 2 + 5, col0 + cols // 2:col0 + cols // 2 + 5] = plan.saturation_level
    for t, frame in enumerate(frames):
        live.add_trial(frame, t)
    saturated = live.accumulator().saturated_trials
    assert saturated[0].any() and not saturated[1:].any()
    # by construction: a 5 x 5 patch at 1.25 camera px per reference px covers 16-64 reference pixels
    assert 16 <= saturated[0].sum() <= 64   # the 5x5 patch, 1.25 camera px per reference px


def test_every_window_of_whole_blocks_is_as_balanced_as_the_plan(rig):
    cal, patterns = rig
    P = len(patterns)
    plan_n1 = sum(patterns.trial(p)[1].astype(int) for p in range(P))
    for start in range(0, 2 * P):
        n1 = sum(patterns.trial(pattern_of_trial(t, P))[1].astype(int)
                 for t in range(start, start + 2 * P))
        np.testing.assert_array_equal(n1, 2 * plan_n1)
    assert check_window(24, 12) == 24
    with pytest.raises(SacError, match="not a multiple"):
        check_window(20, 12)


def test_bad_input_is_one_clear_error(rig):
    cal, patterns = rig
    plan = plan_camera_space(cal, patterns)
    live = LiveAccumulator(plan, window=12)
    with pytest.raises(SacError, match="shape"):
        live.add_trial(np.zeros((1, 10, 10), np.uint16), 0)
    with pytest.raises(SacError, match="pattern 99"):
        live.add_trial(smooth_frames(cal, 1)[0], 99)
    with pytest.raises(SacError, match="no trials"):
        live.accumulator()
    with pytest.raises(SacError, match="bin_factor"):
        plan_camera_space(cal, patterns, bin_factor=3)


@pytest.mark.parametrize("estimator", ["differential", "normalized"])
def test_live_images_are_the_accumulators_estimators(rig, estimator):
    from engine.live.images import live_images
    from engine.recon.sap import confocal_sap

    cal, patterns = rig
    live = LiveAccumulator(plan_camera_space(cal, patterns), window=12, fill_fraction=patterns.fill)
    for t, frame in enumerate(smooth_frames(cal, 12, noise=30)):
        live.add_trial(frame, t)
    mine = live_images(live, estimator=estimator)
    acc = live.accumulator()
    theirs = acc.differential() if estimator == "differential" else acc.normalized(floodlit="synthesized")
    np.testing.assert_array_equal(mine.views.valid, theirs.valid)
    np.testing.assert_allclose(mine.views.image, theirs.image, rtol=1e-4, atol=1e-2)
    combined = confocal_sap(theirs)
    np.testing.assert_allclose(mine.confocal_sap.image, combined.image, rtol=1e-4, atol=1e-2)
    # without the SAP, the differential estimator warps no all-trials sums: the same image
    lean = live_images(live, estimator=estimator, sap=False)
    np.testing.assert_array_equal(lean.views.image, mine.views.image)
    assert lean.sap is None


def test_narrow_pattern_sums_of_a_12_bit_camera_are_exact_and_widen_when_needed(rig):
    import dataclasses

    cal, patterns = rig
    cal12 = dataclasses.replace(cal, camera_format=dataclasses.replace(cal.camera_format,
                                                                      white_level=4095))
    plan = plan_camera_space(cal12, patterns)
    P, W = len(patterns), 2 * len(patterns)
    frames = smooth_frames(cal, 3 * W, noise=40)          # 12-bit values
    window = LiveAccumulator(plan, window=W)
    assert window._A.dtype == np.uint16                   # 2 frames x 4095 per pattern fit
    for t in range(2 * W):
        window.add_trial(frames[t], t % P)
    batch = LiveAccumulator(plan)
    for t in range(W, 2 * W):
        batch.add_trial(frames[t], t % P)
    for name in ("Sa", "S1", "S0"):
        np.testing.assert_array_equal(window.camera_sums()[name], batch.camera_sums()[name])
    hot = frames[2 * W].copy()
    hot[0, 5, 5] = 60000                                  # above the white level: widen
    window.add_trial(hot, 0)
    assert window._A.dtype == np.float32
    batch = LiveAccumulator(plan)
    for t in range(W + 1, 2 * W):
        batch.add_trial(frames[t], t % P)
    batch.add_trial(hot, 0)
    for name in ("Sa", "S1", "S0"):
        np.testing.assert_array_equal(window.camera_sums()[name], batch.camera_sums()[name])


def test_live_uses_the_lit_fraction_realised_at_each_pixel_as_offline_does(rig):
    """Pseudo-random trials light unequal fractions: live and offline reconstructions of the
    same frames use the same per-pixel fill, so their normalised images agree inside tiles."""
    from engine.live.images import live_images

    cal, _ = rig
    patterns = generate("pseudo-random", shape_rc=cal.ref_shape_rc, trials=12, tile_px=12,
                        margin_px=2, seed=3, grid_offsets="fixed")
    masks = [patterns.trial(p) for p in range(len(patterns))]
    assert np.ptp([lit.mean() for lit, _ in masks]) > 0.1    # the fill varies from trial to trial
    plan = plan_rectification(cal)
    offline = TrialStream(plan, ConfocalAccumulator.for_calibration(
        cal, camera_valid=plan.valid, own_area_px=patterns.own_area_px), workers=1)
    live = LiveAccumulator(plan_camera_space(cal, patterns), window=12)
    for p, frame in enumerate(smooth_frames(cal, 12, noise=30)):
        offline.add_trial(frame, lit=masks[p][0], extract=masks[p][1])
        live.add_trial(frame, p)
    acc, ref = live.accumulator(), offline.accumulator
    fill = ref.realised_fill()
    # the same counts in the same order: float64 rounding only, by construction
    np.testing.assert_allclose(acc.realised_fill(), fill, rtol=1e-12)
    seen = ref.n1 > 0
    assert np.abs(fill[seen] - ref.fill_fraction).max() > 0.03   # not the mean lit fraction
    mine, theirs = acc.normalized(floodlit="synthesized"), ref.normalized(floodlit="synthesized")
    inside = interior(masks)[None] & mine.valid & theirs.valid
    level = theirs.image[inside].std()
    np.testing.assert_allclose(mine.image[inside], theirs.image[inside], rtol=0, atol=1e-3 * level + 1)
    shown = live_images(live, estimator="normalized")
    np.testing.assert_allclose(shown.views.image, mine.image, rtol=1e-4, atol=1e-2)
    offline.close()


def test_an_8_degree_tilt_changes_the_live_image_as_it_changes_the_acquisitions(rig):
    """A LiveSession aimed at a tilted FocalPlane shows the acquisition's projector frames for
    that plane and accumulates what the acquisition's listener accumulates from the same camera
    frames (inside tiles, where camera space and the warp-first path agree to a grey level, as
    above); the untilted listener's means differ there by far more."""
    from engine.base.plan import Plan
    from engine.geometry.plane_induced import FocalPlane
    from engine.live.session import LiveSession
    from engine.pipeline.run import build_run

    cal, patterns = rig
    tilted = FocalPlane(2.0, 8.0, 0.0)
    frames = smooth_frames(cal, len(patterns))
    session = LiveSession(cal, patterns, lambda _frame, *, trial, time_s: frames[trial],
                          window=len(patterns), focal_plane=tilted)
    run = build_run(Plan.for_patterns(patterns, focal_plane=tilted, floodlit=False), cal,
                    patterns=patterns)
    flat = build_run(Plan.for_patterns(patterns, floodlit=False), cal, patterns=patterns).listener
    for p in range(len(patterns)):
        step = run.plan.step(p)
        np.testing.assert_array_equal(session.projector_frame(p), run.frames(step))
        session.step()
        run.listener.on_frame(step, frames[p])
        flat.on_frame(step, frames[p])
    masks = [patterns.trial(p) for p in range(len(patterns))]
    mine, theirs = session.live.accumulator(), run.listener.accumulator
    inside = interior(masks)[None] & run.listener.plan.valid & theirs.extracted_valid()
    assert inside.sum() > 0.08 * theirs.extracted_valid().sum()
    np.testing.assert_allclose(mine.extracted_mean()[inside], theirs.extracted_mean()[inside],
                               rtol=0, atol=0.5 + 1e-3)   # the uint16 rounding, as above
    untilted = np.abs(flat.accumulator.extracted_mean() - theirs.extracted_mean())[inside]
    assert np.median(untilted) > 10 * 0.5   # the tilt moves what each pixel sees
    for listener in (run.listener, flat):
        listener.close()
