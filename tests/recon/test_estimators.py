"""The estimators against the design note's idealised bench (confocal-math.md).

Points: half on the focal plane (A), half off it (B); view 0 non-coaxial, view 1 coaxial with
projector 0. Sizes are chosen so that the sampling error of every mean is well under the 2%
tolerance (about 10 000 points of each kind).
"""

import numpy as np
import pytest

from engine.recon.accumulator import ConfocalAccumulator

from .idealised import accumulate, coded_patterns, make_bench, scan_patterns

M, T, N, F_LIT = 16, 300, 32, 0.5
# the design note's tables to 2 % of the on-plane value: the means' sampling error over ~10 000
# points (module docstring); measured over seed offsets 0-1 (scripts/threshold-figures): the
# nearest, eq. (2) on the plane 3.956 for M/4 = 4 +- 0.08, is 1.83x inside, the others 2-30x
TOL = 0.02


def _acc(bench, **kw):
    return ConfocalAccumulator(bench.trials.shape[1:], projector_count=M, coaxial=[False, True], **kw)


@pytest.fixture(scope="module")
def coded():
    rng = np.random.default_rng(7)
    bench = make_bench(coded_patterns(rng, N=N, T=T, fill=F_LIT), M=M, shape_rc=(100, 200))
    return bench, accumulate(bench, _acc(bench))


def _means(image, bench):
    """Mean over on-plane and off-plane points of (V, rows, cols) -> ((V,), (V,))."""
    on = bench.on_plane
    return image[:, on].mean(axis=1), image[:, ~on].mean(axis=1)


def test_accumulated_means_reproduce_the_note_tables(coded):
    bench, acc = coded
    W, f, s = float(M), acc.fill_fraction, 1.0 / M
    assert abs(f - F_LIT) < 0.01   # the patterns' realised fill: measured 0.5021 (4.7x)
    E1_on, E1_off = _means(acc.extracted_mean(), bench)
    E0_on, E0_off = _means(acc.dark_mean(), bench)
    F_on, F_off = _means(acc.measured_floodlit().image, bench)
    Sa_on, Sa_off = _means(acc.all_trials_sum() / acc.trial_count, bench)
    table = {  # (E1, E0, F, Sa/N) for A and B, non-coaxial then coaxial
        "A": [(W, 0, W, f * W), (W, 0, W, f * W)],
        "B": [(f * W, f * W, W, f * W), ((s + f * (1 - s)) * W, f * (1 - s) * W, W, f * W)],
    }
    for view in (0, 1):
        got_A = (E1_on[view], E0_on[view], F_on[view], Sa_on[view])
        got_B = (E1_off[view], E0_off[view], F_off[view], Sa_off[view])
        np.testing.assert_allclose(got_A, table["A"][view], atol=TOL * W)
        np.testing.assert_allclose(got_B, table["B"][view], atol=TOL * W)


@pytest.mark.parametrize("view", [0, 1])
def test_normalized_estimator_gives_1_minus_f_W_on_and_0_off(coded, view):
    bench, acc = coded
    C = acc.normalized()
    on, off = _means(C.image, bench)
    expected_on = (1 - acc.fill_fraction) * M
    assert on[view] == pytest.approx(expected_on, rel=TOL)
    assert abs(off[view]) < TOL * expected_on
    assert C.valid[view].mean() > 0.99  # n1 = 0 only where never extracted: measured 1.0


def test_paper_equations_literal_show_the_factor_two(coded):
    """Eq. (1) on-plane ends at M/4 (not the paper's stated M/2); the normalised form gives M/2."""
    bench, acc = coded
    eq1_on, eq1_off = _means(acc.paper_eq1().image, bench)
    eq2_on, eq2_off = _means(acc.paper_eq2().image, bench)
    norm_on, _ = _means(acc.normalized().image, bench)
    # off the plane the pattern draw shows: over seed offsets 0-1 the off-plane means reach 0.057
    # (eq. 1), 0.072 (eq. 2) and 0.067 from the coaxial share below (1.4-1.8 % of M/4): 5 % of
    # M/4 is 2.8x (were 2 %, 1.12x at worst; the coaxial share's rel=0.1 was 0.025: 1.12x at
    # offset 0 already); the factor two within 1.4 % (rel 0.03: 2.1x; was TOL, 1.39x)
    assert eq1_on[0] == pytest.approx(M / 4, rel=TOL)
    assert abs(eq1_off[0]) < 0.05 * M / 4                 # eq. (1) is right for non-coaxial
    assert eq2_on[1] == pytest.approx(M / 4, rel=TOL)
    assert abs(eq2_off[1]) < 0.05 * M / 4                 # eq. (2) is right for coaxial
    # eq. (1) applied to the coaxial view leaves the coaxial share: (1/2)(s + f(1-s))W - W/4
    assert eq1_off[1] == pytest.approx(0.5 * (1 / M + 0.5 * (1 - 1 / M)) * M - M / 4,
                                       abs=0.05 * M / 4)  # measured: see above
    assert norm_on[0] / eq1_on[0] == pytest.approx(2.0, rel=0.03)  # measured: see above
    assert norm_on[0] == pytest.approx(M / 2, rel=TOL)
    # paper_coded picks eq. (2) for the coaxial camera
    coded_img = acc.paper_coded().image
    np.testing.assert_allclose(coded_img[1], acc.paper_eq2().image[1])
    np.testing.assert_allclose(coded_img[0], acc.paper_eq1().image[0])


@pytest.mark.parametrize("view", [0, 1])
def test_differential_estimator_gives_W_on_and_0_off(coded, view):
    bench, acc = coded
    on, off = _means(acc.differential().image, bench)
    assert on[view] == pytest.approx(M, rel=TOL)
    assert abs(off[view]) < TOL * M


def test_differential_beats_normalized_by_sqrt2_note_figures():
    """Note: M = 16, N = 32, T = 300: on/std(off) 15.7 (normalised) and 22.0 (differential).

    Averaged over four pattern draws (the spread between draws is about 2%). Measured (the design
    note's figures, scripts/threshold-figures): 15.44 (1.7 % off, 0.05 is 3x), 22.12 (0.5 %, 9x),
    their ratio 1.433 for sqrt(2) (1.3 %, 0.04 is 3x).
    """
    ratios = []
    for seed in range(4):
        rng = np.random.default_rng(100 + seed)
        bench = make_bench(coded_patterns(rng, N=N, T=T, fill=F_LIT), M=M, shape_rc=(100, 200),
                           seed=200 + seed)
        acc = accumulate(bench, _acc(bench))
        ratios.append([est.image[0][bench.on_plane].mean() / est.image[0][~bench.on_plane].std()
                       for est in (acc.normalized(), acc.differential())])
    normalized, differential = np.mean(ratios, axis=0)
    assert normalized == pytest.approx(15.7, rel=0.05)
    assert differential == pytest.approx(22.0, rel=0.05)
    assert differential / normalized == pytest.approx(np.sqrt(2), rel=0.04)


def test_synthesized_floodlit_matches_measured(coded):
    bench, acc = coded
    synth = acc.synthesized_floodlit().image
    F = acc.measured_floodlit().image
    assert synth.mean() / F.mean() == pytest.approx(1.0, abs=TOL)
    # off-plane points receive f W on average whatever their tile: per-point error is small
    # (measured median 0.032: 4.7x)
    off = ~bench.on_plane
    assert np.median(np.abs(synth[:, off] / F[:, off] - 1)) < 0.15
    # estimators can run without the floodlit trial: 5 % of the on-plane value (measured 7.996
    # for 8.034, 0.5 %: 10x; off 0.026 of 0.8: 30x)
    C = acc.normalized(floodlit="synthesized")
    on, offm = _means(C.image, bench)
    assert on[0] == pytest.approx((1 - acc.fill_fraction) * M, rel=0.05)
    assert abs(offm[0]) < 0.05 * M


def test_measured_coaxial_share_handles_unequal_projector_brightness():
    """Projector 0 (coaxial) four times brighter: s = 4/19, not 1/16."""
    rng = np.random.default_rng(3)
    weights = np.ones(M)
    weights[0] = 4.0
    bench = make_bench(coded_patterns(rng, N=N, T=T, fill=F_LIT), M=M, weights=weights,
                       shape_rc=(100, 150), albedo_range=(0.5, 1.5))
    assumed = accumulate(bench, _acc(bench))
    measured = accumulate(bench, _acc(bench), probe=True)
    W, f, s, s0 = weights.sum(), assumed.fill_fraction, bench.share, 1.0 / M
    off = ~bench.on_plane
    share, valid = measured.coaxial_share()
    # noise-free idealised bench (confocal-math.md): exact up to float32 rounding
    np.testing.assert_allclose(share[1][valid[1]], s, rtol=1e-5)
    # assuming s = 1/M leaves an off-plane residual (s - s0)(1 - f) W / (1 - s0) per unit albedo
    ratio_assumed = assumed.normalized().image[1] / bench.W[1] * W
    predicted = (s - s0) * (1 - f) * W / (1 - s0)
    assert ratio_assumed[off].mean() == pytest.approx(predicted, rel=0.05)  # measured 1.4 %: 3.5x
    for est in (measured.normalized(), measured.differential()):
        per_w = est.image[1] / bench.W[1] * W
        on_value = per_w[bench.on_plane].mean()
        assert abs(per_w[off].mean()) < TOL * on_value
    assert measured.normalized().image[1][bench.on_plane].mean() / bench.W[1][bench.on_plane].mean() \
        == pytest.approx(1 - f, rel=TOL)


def test_scanned_aperture_contrast_at_least_M():
    T_scan = 64
    bench = make_bench(scan_patterns(T_scan), M=M, shape_rc=(60, 100))
    acc = ConfocalAccumulator(bench.trials.shape[1:], projector_count=M, coaxial=[False, True])
    accumulate(bench, acc, floodlit=False)
    img = acc.scanned_aperture()
    assert img.valid.all()
    on, off = _means(img.image, bench)
    # noise-free scanned aperture: exact up to float32 rounding (the design note: on M, off 0)
    assert on == pytest.approx([M, M], rel=1e-6)
    assert off[0] == pytest.approx(0.0, abs=1e-6)            # non-coaxial: dark
    assert on[1] / off[1] == pytest.approx(M, rel=1e-6)       # coaxial: exactly M = 1/s


def test_fill_coefficient_is_the_lit_fraction_not_the_duty_factor():
    """With margins (20% of each tile lit but never extracted), f stays the lit fraction."""
    rng = np.random.default_rng(5)
    bench = make_bench(coded_patterns(rng, N=N, T=T, fill=F_LIT), M=M, shape_rc=(100, 150),
                       margin_fraction=0.2)
    acc = accumulate(bench, _acc(bench))
    f = acc.fill_fraction
    duty = bench.extract.mean()
    assert duty == pytest.approx(0.8 * f, rel=0.03)   # measured 0.5 % off: 6x
    C = acc.normalized()
    # margin points are never extracted: invalid, not zero-valued
    assert not C.valid[:, bench.in_margin].any()
    good = C.valid[0]
    on, off = bench.on_plane & good, ~bench.on_plane & good
    assert abs(C.image[0][off].mean()) < TOL * M
    wrong = _acc(bench, fill_fraction=duty)
    accumulate(bench, wrong)
    # using the duty factor leaves (f - p) W off the plane (measured 1.588 for 1.572: 1 %, 10x)
    assert wrong.normalized().image[0][off].mean() == pytest.approx((f - duty) * M, rel=0.1)
    assert C.image[0][on].mean() == pytest.approx((1 - f) * M, rel=TOL)


def test_normalized_uses_the_lit_fraction_realised_at_each_pixel():
    """Trials that light more than the nominal fill (random tiles: 0.5025 for 0.5), and by a
    different amount each: the nominal f leaves (f_real - f) W off the plane, the realised
    per-pixel fraction none."""
    rng = np.random.default_rng(11)
    fills = rng.uniform(0.45, 0.65, N)  # mean about 0.55, nominal 0.5
    patterns = np.zeros((N, T), bool)
    for t, f in enumerate(fills):
        patterns[t, rng.permutation(T)[:round(f * T)]] = True
    bench = make_bench(patterns, M=M, shape_rc=(100, 200))
    realised = accumulate(bench, _acc(bench))
    nominal = accumulate(bench, _acc(bench, fill_fraction=0.5))
    off = ~bench.on_plane & realised.normalized().valid[0]
    bias_nominal = nominal.normalized().image[0][off].mean() / M
    bias_realised = realised.normalized().image[0][off].mean() / M
    # measured 0.0508 for 0.0459 at the suite's draw: 10.6 % off, so rel 0.2 (1.9x; was 0.15,
    # 1.41x); the realised fill leaves 0.0010, 0.02 of it (5x)
    assert bias_nominal == pytest.approx(patterns.mean() - 0.5, rel=0.2)
    assert abs(bias_realised) < 0.1 * abs(bias_nominal)
    f_x = realised.realised_fill()
    assert f_x.min() < patterns.mean() < f_x.max()  # per pixel, not one number


def test_hadamard_design_leaves_no_off_plane_bias_once_its_overlap_is_counted():
    """S-matrix rows: any other tile is lit in exactly half of the trials that light the
    pixel's own tile, not (N+1)/(2N) of them: leaving the own tile out of each trial's lit
    fraction removes the -W/(2N) bias."""
    from engine.patterns.designs import s_matrix_row
    order = 31
    patterns = np.array([s_matrix_row(t, order=order, n_tiles=order) for t in range(order)])
    bench = make_bench(patterns, M=M, shape_rc=(100, 200))
    size = bench.lit[0].size
    plain = accumulate(bench, _acc(bench))
    counted = accumulate(bench, _acc(bench, own_area_px=size / order))
    off = ~bench.on_plane & plain.normalized().valid[0]
    bias_plain = plain.normalized().image[0][off].mean() / M
    bias_counted = counted.normalized().image[0][off].mean() / M
    assert bias_plain == pytest.approx(-1.0 / (2 * order), rel=0.15)
    assert abs(bias_counted) < 0.15 * abs(bias_plain)


def _exact_count_design(name):
    """(patterns (N, T), bench shape) of the three exact-count designs of docs/estimators.md."""
    from engine.patterns.designs import permuted_design, s_matrix_row
    if name == "permuted":
        return permuted_design(32, 300, 0.5, seed=1), (100, 210)
    if name == "hadamard":
        return np.array([s_matrix_row(t, order=31, n_tiles=31) for t in range(31)]), (62, 200)
    return scan_patterns(64), (64, 100)


def _off_over_on(image, valid, bench):
    on, off = bench.on_plane & valid, ~bench.on_plane & valid
    return image[off].mean() / image[on].mean()


@pytest.mark.parametrize("design", ["permuted", "hadamard", "scan"])
def test_differential_is_exact_on_exact_count_designs(design):
    """docs/estimators.md: lighting exactly K of T equal tiles per trial leaves E1 - E0 at
    -(1-s) W / (T-1) off the plane; weighting E0 by r = f/g (the fills realised in the pixel's
    extracted and dark trials) leaves 0, and the on-plane value W."""
    patterns, shape = _exact_count_design(design)
    T = patterns.shape[1]
    bench = make_bench(patterns, M=M, shape_rc=shape, equal_tiles=True)
    own = bench.lit[0].size / T
    plain = accumulate(bench, _acc(bench, fill_fraction=float(patterns.mean())))  # r = 1: E1 - E0
    exact = accumulate(bench, _acc(bench, own_area_px=own))
    for view in (0, 1):
        before = plain.differential()
        assert _off_over_on(before.image[view], before.valid[view], bench) == pytest.approx(
            -1 / (T - 1), rel=0.15)
        D = exact.differential()
        on = bench.on_plane & D.valid[view]
        assert D.image[view][on].mean() == pytest.approx(M, rel=1e-5)      # W, no idealised noise
        off = ~bench.on_plane & D.valid[view]
        if design == "permuted":
            # exact on average over the b_j: the mean of ~10 000 points keeps their mottle,
            # at most 0.068 % over 6 seeds (0.2 of the old bias): 1.5x margin
            assert abs(_off_over_on(D.image[view], D.valid[view], bench)) < 0.3 / (T - 1)
        else:
            # S-matrix (pairwise balanced columns) and scan: exact at every pixel
            assert np.abs(D.image[view][off]).max() < 1e-5 * M


def test_estimators_equal_the_formulas_of_the_docs():
    """Normalised and differential images against docs/estimators.md written out with plain
    numpy from the idealised renderer's own masks and views (unequal trial fills, margins,
    albedo, a coaxial view): E1, E0, f(x), g(x) and the coaxial forms, to float rounding."""
    rng = np.random.default_rng(21)
    patterns = np.zeros((N, T), bool)
    for t, f in enumerate(rng.uniform(0.3, 0.7, N)):
        patterns[t, rng.permutation(T)[:round(f * T)]] = True
    bench = make_bench(patterns, M=M, shape_rc=(60, 100), margin_fraction=0.2,
                       albedo_range=(0.5, 1.5), equal_tiles=True)
    own = bench.lit[0].size / T
    acc = accumulate(bench, _acc(bench, own_area_px=own))
    I = bench.trials.astype(np.float64)                       # (N, V, rows, cols)
    m, dark = bench.extract.astype(float), (~bench.lit).astype(float)
    n1, n0 = m.sum(0), dark.sum(0)
    l_t = bench.lit.reshape(N, -1).sum(1)
    A = bench.lit[0].size
    f = ((l_t - own) / (A - own))[:, None, None] * m
    g = (l_t / (A - own))[:, None, None] * dark
    with np.errstate(invalid="ignore", divide="ignore"):     # margins: never extracted
        E1 = (I * m[:, None]).sum(0) / n1
        E0 = (I * dark[:, None]).sum(0) / n0
        f, g = f.sum(0) / n1, g.sum(0) / n0
    F = bench.floodlit.astype(np.float64)
    s = np.array([0.0, 1.0 / M])[:, None, None]
    C = (E1 - (s + f * (1 - s)) * F) / (1 - s)
    D = (E1 - f / g * E0 - s * F) / (1 - s)
    for got, want in ((acc.normalized(), C), (acc.differential(), D)):
        ok = got.valid
        assert ok[:, ~bench.in_margin].all()
        # the docs' formulas in float64 against the float32 accumulator: rounding only, by construction
        np.testing.assert_allclose(got.image[ok], want[ok], rtol=1e-5, atol=1e-5 * M)


def test_multispot_at_its_own_spacing_leaves_nothing_off_the_plane():
    """docs/estimators.md: spots spaced beyond an off-plane point's reach never light its rays
    in the trials that extract it (f = 0) and light each of them in exactly one of its s^2 - 1
    dark trials (g = 1/(s^2 - 1)): with the lattice cell as the region the rays sample, both
    estimators are exactly 0 at every off-plane pixel and equal the scanned aperture (W) on the
    plane; the grid's others' lit fraction (the tile alone) subtracts light that never comes."""
    from engine.patterns.designs import multispot_row
    from engine.patterns.fill_model import FillModel

    s, grid = 5, (10, 15)
    patterns = np.array([multispot_row(t, grid_rc=grid, spacing_tiles=s) for t in range(s * s)])
    bench = make_bench(patterns, M=M, shape_rc=(60, 100), equal_tiles=True, grid_rc=grid,
                       reach_tiles=s - 1)
    a = bench.lit[0].size / patterns.shape[1]
    tile_only = accumulate(bench, _acc(bench, own_area_px=a))
    cell = accumulate(bench, _acc(bench, fill_model=FillModel(a, s * s * a, a)))
    scanned = cell.scanned_aperture()
    for est in (cell.normalized(), cell.differential()):
        np.testing.assert_array_equal(est.valid, scanned.valid)
        off = ~bench.on_plane
        # exact at every pixel by construction (docstring): float32 rounding only
        assert np.abs(est.image[:, off]).max() < 1e-5 * M
        np.testing.assert_allclose(est.image[:, bench.on_plane], M, rtol=1e-5)
    # the grid-wide fill: (K - 1)/(T - 1) subtracted, off/on -3.47 % on this bench
    old = tile_only.differential()
    assert _off_over_on(old.image[0], old.valid[0], bench) < -0.03


def test_measured_fill_model_of_a_tiled_pattern_is_its_tile():
    """The correlation measure of engine.patterns.fill_model applied to a tiled pattern gives
    the tile's area back (both own areas: 63.7 of 64 here, the windows' random content and
    their clipping at the grid's edge; asserted within 2 %, measured 0.5 % off: 4x)."""
    from engine.patterns.fill_model import measured_fill_model
    from engine.patterns.sequence import generate

    seq = generate("pseudo-random", shape_rc=(240, 320), trials=16, tile_px=8, margin_px=1,
                   grid_offsets="fixed", seed=0)
    model = measured_fill_model(iter(seq), radius_px=8)
    assert model.own_area_px == pytest.approx(64, rel=0.02)
    assert model.dark_area == pytest.approx(64, rel=0.02)


@pytest.mark.parametrize("fill,tile", [(0.5, 8), (0.25, 6)])
def test_sinuous_far_field_is_unbiased_with_its_measured_correlation_area(fill, tile):
    """docs/estimators.md: a sinuous pattern lights a pixel's neighbourhood with it (its
    correlation area, ~3 tiles at sigma = tile/2), so rays landing beyond it see less than the
    fill: the grid formula with no own area leaves -1.43 % (0.5, 8 px) and -1.06 % (0.25, 6 px)
    of the on-plane signal on the per-pixel idealised renderer; with the measured areas
    +0.33/+0.11 % and -0.11/-0.02 % (normalised / differential, this seed): at most 0.23 of
    the bias, asserted at 0.35 (1.5x)."""
    from engine.patterns.fill_model import FillModel
    from engine.patterns.sequence import generate

    from .idealised import make_pattern_bench

    seq = generate("sinuous", shape_rc=(96, 128), trials=16, tile_px=tile, margin_px=1, fill=fill, seed=2)
    bench = make_pattern_bench(list(seq), M=M, far_px=seq.correlation_radius_px, seed=3)
    for name in ("normalized", "differential"):
        found = []
        for model in (FillModel(), seq.fill_model):
            acc = accumulate(bench, ConfocalAccumulator(bench.trials.shape[1:], projector_count=M,
                                                        fill_model=model))
            est = getattr(acc, name)()
            found.append(_off_over_on(est.image[0], est.valid[0], bench))
        none, measured = found
        # -1.43 % and -1.06 % measured (docstring): -0.6 % is 1.77x under the smaller (was -0.8 %, 1.33x)
        assert none < -0.006
        assert abs(measured) < 0.35 * abs(none)
