"""Accumulator bookkeeping: constant memory, validity, saturation, bad input, separation, mattes."""

import numpy as np
import pytest

from engine.errors import SacError
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.estimate import clamp_for_display
from engine.recon.matte import confocal_ratio, holdout_matte, inverse_matte
from engine.recon.separation import separate_direct_global

from .idealised import accumulate, coded_patterns, make_bench

M = 8


def _bench(N=24, T=100, shape_rc=(40, 50), seed=0, **kw):
    rng = np.random.default_rng(seed)
    return make_bench(coded_patterns(rng, N=N, T=T, fill=0.5), M=M, shape_rc=shape_rc, seed=seed,
                      **kw)


def _acc(bench, **kw):
    return ConfocalAccumulator(bench.trials.shape[1:], projector_count=M, coaxial=[False, True], **kw)


def test_memory_is_constant_in_the_number_of_trials():
    bench = _bench(N=64, margin_fraction=0.2)
    acc = _acc(bench)
    sizes, ids = [], []
    for t in range(64):
        acc.add_trial(bench.trials[t], lit=bench.lit[t], extract=bench.extract[t])
        if t in (3, 63):
            sizes.append({k: v.nbytes for k, v in acc.arrays.items()})
            ids.append({k: id(v) for k, v in acc.arrays.items()})
    assert sizes[0] == sizes[1]
    assert ids[0] == ids[1]  # the same arrays, updated in place
    # measured at the suite's draw (scripts/threshold-figures): 172 000 B against 320 000 (1.86x)
    assert sum(sizes[1].values()) < 20 * bench.trials[0].nbytes  # not a stack of 64 trials
    assert acc.trial_count == 64
    np.testing.assert_array_equal(acc.n1, bench.extract.sum(axis=0))
    np.testing.assert_array_equal(acc.n0, (~bench.lit).sum(axis=0))
    # the sums are the definitions of the note, margins included
    I = bench.trials.astype(np.float64)
    np.testing.assert_allclose(acc.all_trials_sum(), I.sum(axis=0), rtol=1e-6)
    np.testing.assert_allclose(acc.arrays["S1"], (I * bench.extract[:, None]).sum(axis=0), rtol=1e-6)
    np.testing.assert_allclose(acc.arrays["S0"], (I * ~bench.lit[:, None]).sum(axis=0), rtol=1e-6)


def test_float64_sums_agree_with_float32():
    bench = _bench(N=40)
    a32 = accumulate(bench, _acc(bench))
    a64 = accumulate(bench, _acc(bench, dtype=np.float64))
    assert a64.arrays["S1"].dtype == np.float64
    for name in ("normalized", "differential", "paper_eq2", "synthesized_floodlit"):
        np.testing.assert_allclose(getattr(a64, name)().image, getattr(a32, name)().image,
                                   rtol=1e-5, atol=1e-4)


def test_validity_marks_never_extracted_and_never_dark_pixels():
    bench = _bench(N=6, T=20)
    acc = accumulate(bench, _acc(bench))
    never_ex = bench.extract.sum(axis=0) == 0
    never_dark = bench.lit.all(axis=0)
    assert never_ex.any() and never_dark.any()
    np.testing.assert_array_equal(acc.normalized().valid[0], ~never_ex)
    np.testing.assert_array_equal(acc.differential().valid[0], ~never_ex & ~never_dark)
    np.testing.assert_array_equal(acc.scanned_aperture().valid[1], ~never_ex)
    # invalid pixels hold 0, not a division by zero
    assert np.all(acc.normalized().image[0][never_ex] == 0)  # exact: the estimator writes 0 there, by construction


def test_camera_validity_masks_estimates():
    bench = _bench()
    seen = np.ones(bench.trials.shape[1:], bool)
    seen[0, :10] = False
    acc = accumulate(bench, _acc(bench, camera_valid=seen))
    for est in (acc.normalized(), acc.differential(), acc.synthesized_floodlit()):
        assert not est.valid[0, :10].any()
        assert est.valid[1, :10].mean() > 0.9  # measured 1.0


def test_saturated_pixels_are_flagged_not_averaged():
    bench = _bench()
    acc = _acc(bench)
    sat = np.zeros(bench.trials.shape[1:], bool)
    sat[0, 5, 5:9] = True
    for t in range(bench.trials.shape[0]):
        acc.add_trial(bench.trials[t], lit=bench.lit[t], extract=bench.extract[t],
                      saturated=sat if t == 3 else None)
    flood_sat = np.zeros_like(sat)
    flood_sat[0, 7, 7] = flood_sat[1, 8, 8] = True
    acc.add_floodlit(bench.floodlit, saturated=flood_sat)
    C = acc.normalized()
    assert C.saturated[0, 5, 5:9].all() and not C.valid[0, 5, 5:9].any()
    assert C.saturated[1, 8, 8] and not C.valid[1, 8, 8]
    assert C.saturated.sum() == 6
    # the non-coaxial differential does not use the floodlit (only the trials' flags); the
    # coaxial one subtracts s F, so the floodlit's flag counts there
    D = acc.differential()
    assert D.saturated[0, 5, 5:9].all() and not D.saturated[0, 7, 7] and D.valid[0, 7, 7]
    assert D.saturated[1, 8, 8] and D.saturated.sum() == 5
    np.testing.assert_array_equal(acc.saturated_trials, sat)


def test_display_clamping_keeps_raw_values():
    bench = _bench()
    acc = accumulate(bench, _acc(bench))
    C = acc.normalized()
    assert (C.image < 0).any()  # off-plane mottle goes below zero
    before = C.image.copy()
    shown = clamp_for_display(C.image, valid=C.valid)
    assert shown.min() == 0.0  # exact by construction: clamp_for_display clips below 0
    np.testing.assert_array_equal(C.image, before)
    np.testing.assert_array_equal(shown[C.image > 0], C.image[C.image > 0])


def test_direct_global_separation():
    """Each point also gets scattered light from 30 random tiles, 0.2 W0 in total."""
    bench = _bench(N=48, T=200, shape_rc=(60, 80), global_tiles=30, global_weight=0.2 * M / 30,
                   albedo_range=(0.5, 1.5))
    acc = accumulate(bench, _acc(bench))
    sep = separate_direct_global(acc)
    on = bench.on_plane & sep.direct.valid[0]
    direct, glob = sep.direct.image[0], sep.global_.image[0]
    # on the focal plane: direct = albedo W, global = the scattered light (its flood value)
    # measured at the suite's draw (scripts/threshold-figures): within 0.0014 (14x), 0.0089 (3.4x), 0.0028 (7x), 0.0051 (5.9x)
    np.testing.assert_allclose(np.mean(direct[on] / bench.direct[0][on]), 1.0, atol=0.02)
    np.testing.assert_allclose(np.mean(glob[on] / bench.global_[0][on]), 1.0, atol=0.03)
    # off the plane there is no direct part, and global is everything the point receives
    off = ~bench.on_plane & sep.direct.valid[0]
    assert abs(np.mean(direct[off] / bench.W[0][off])) < 0.02
    np.testing.assert_allclose(np.mean(glob[off] / bench.floodlit[0][off]), 1.0, atol=0.03)


def test_holdout_matte_isolates_the_focal_plane_despite_albedo():
    bench = _bench(N=32, T=150, shape_rc=(60, 80), albedo_range=(0.3, 1.7))
    acc = accumulate(bench, _acc(bench))
    F = acc.measured_floodlit()
    for est, on_value in ((acc.normalized(), 1 - acc.fill_fraction), (acc.differential(), 1.0)):
        ratio = confocal_ratio(est, F)
        # measured at the suite's draw (scripts/threshold-figures): 0.4919 for 0.4971 (1.1 %: 1.9x)
        assert np.median(ratio.image[0][bench.on_plane]) == pytest.approx(on_value, rel=0.02)
        alpha = holdout_matte(est, F, lo=on_value / 2)
        ok = est.valid[0]
        truth = bench.on_plane[ok]
        got = alpha[0][ok] > 0.5
        iou = (got & truth).sum() / (got | truth).sum()
        assert iou > 0.97  # measured 1.0
        np.testing.assert_array_equal(inverse_matte(alpha), 1 - alpha)
        soft = holdout_matte(est, F, lo=0.1 * on_value, hi=0.9 * on_value)
        assert soft.min() >= 0 and soft.max() <= 1
        assert np.median(soft[0][bench.on_plane & ok]) == 1.0
        assert np.median(soft[0][~bench.on_plane & ok]) == 0.0


# bad input -----------------------------------------------------------------------------------

def test_bad_input_errors_name_the_trial():
    bench = _bench()
    acc = _acc(bench)
    shape = bench.trials.shape[1:]
    lit, ex = bench.lit[0], bench.extract[0]
    acc.add_trial(bench.trials[0], lit=lit, extract=ex)
    acc.add_trial(bench.trials[1], lit=bench.lit[1], extract=bench.extract[1])
    with pytest.raises(SacError, match=r"trial 2: rectified views have shape"):
        acc.add_trial(bench.trials[2][:, :-1], lit=lit, extract=ex)
    with pytest.raises(SacError, match=r"trial 2: lit mask has shape"):
        acc.add_trial(bench.trials[2], lit=lit[:-1], extract=ex)
    with pytest.raises(SacError, match=r"trial 2: extract mask has pixels outside the lit mask"):
        acc.add_trial(bench.trials[2], lit=lit, extract=~lit)
    bad = bench.trials[2].copy()
    bad[1, 3, 4] = np.nan
    with pytest.raises(SacError, match=r"trial 2: view 1 holds non-finite"):
        acc.add_trial(bad, lit=lit, extract=ex)
    with pytest.raises(SacError, match=r"floodlit trial 0: view 0 holds non-finite"):
        inf = bench.floodlit.copy()
        inf[0, 0, 0] = np.inf
        acc.add_floodlit(inf)
    with pytest.raises(SacError, match=r"lit mask must be a boolean"):
        acc.add_trial(bench.trials[2], lit=lit * 3, extract=ex)
    with pytest.raises(SacError, match="no floodlit trial"):
        acc.paper_eq1()
    # a failed trial leaves the sums untouched
    assert acc.trial_count == 2
    np.testing.assert_array_equal(acc.n1, bench.extract[:2].sum(axis=0))
    assert shape == acc.shape[0:3]


def test_zero_trials_and_bad_parameters():
    acc = ConfocalAccumulator((2, 4, 5), projector_count=M)
    for ask in (acc.normalized, acc.differential, acc.scanned_aperture, acc.synthesized_floodlit):
        with pytest.raises(SacError, match="no coded trials"):
            ask()
    with pytest.raises(SacError, match="projector_count"):
        ConfocalAccumulator((2, 4, 5), projector_count=1)
    with pytest.raises(SacError, match="fill_fraction"):
        ConfocalAccumulator((2, 4, 5), projector_count=M, fill_fraction=1.0)
    with pytest.raises(SacError, match="coaxial has 3 entries"):
        ConfocalAccumulator((2, 4, 5), projector_count=M, coaxial=[True, False, False])
    with pytest.raises(SacError, match="not coaxial"):
        ConfocalAccumulator((2, 4, 5), projector_count=M, coaxial=[True, False]).add_coaxial_probe(
            np.ones((2, 4, 5), np.float32), views=[1])
    with pytest.raises(SacError, match="floodlit source"):
        acc.floodlit("guessed")
