"""Pattern metrics against brute-force counts, and the paper's claims about its patterns."""

from math import comb

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.patterns import generate
from engine.patterns.sequence import from_params
from engine.patterns.metrics import metrics, tiles_below

FAST = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _brute_corr(signals):
    """Mean and max |r| over pairs of non-constant columns, by np.corrcoef."""
    keep = signals.std(axis=0) > 0
    R = np.abs(np.corrcoef(signals[:, keep].T))
    off = R[~np.eye(R.shape[0], dtype=bool)]
    return off.mean(), off.max()


@FAST
@given(family=st.sampled_from(["pseudo-random", "permuted", "sinuous", "random-tiles",
                               "multispot", "hadamard"]),
       tile=st.integers(4, 8), tiles_r=st.integers(2, 5), half_c=st.integers(1, 3),
       extra=st.integers(0, 3), margin=st.integers(0, 1), seed=st.integers(0, 10 ** 6))
def test_metrics_equal_a_brute_force_count(family, tile, tiles_r, half_c, extra, margin, seed):
    tiles_c = 2 * half_c
    # Tiled families on exact multiples (the permuted design needs an even tile count);
    # the others on a grid with a ragged edge.
    shape = (tiles_r * tile, tiles_c * tile) if family in ("permuted", "hadamard") \
        else (tiles_r * tile + extra, tiles_c * tile + extra)
    kw = dict(spacing_tiles=2) if family == "multispot" else {}
    if family in ("pseudo-random", "permuted"):
        kw["grid_offsets"] = "fixed"  # the tile checks below read the fixed grid's corners
    seq = generate(family, shape_rc=shape, tile_px=tile, margin_px=margin, seed=seed, **kw)
    m = metrics(seq)
    renders = [seq.trial(t) for t in range(len(seq))]
    lit = np.stack([r[0] for r in renders])
    extract = np.stack([r[1] for r in renders])
    assert np.array_equal(m.pixel_counts, extract.sum(axis=0))
    assert np.allclose(m.fill_per_trial, lit.mean(axis=(1, 2)))
    assert np.allclose(m.duty_per_trial, extract.mean(axis=(1, 2)))
    assert np.isclose(m.duty_factor, extract.mean())
    gr, gc = -(-shape[0] // tile), -(-shape[1] // tile)
    if seq.grid is not None:
        corner = lit[:, ::tile, ::tile].reshape(len(seq), gr * gc)  # each tile's first pixel
        assert np.array_equal(m.tile_counts, corner.sum(axis=0))
        # integer counts: the definition of tiles_below, exact
        assert tiles_below(m.tile_counts, 4) == int((corner.sum(axis=0) < 4).sum())
        signals = corner.astype(float)
    else:
        signals = np.array([[lit[t, r * tile:(r + 1) * tile, c * tile:(c + 1) * tile].mean()
                             for r in range(gr) for c in range(gc)] for t in range(len(seq))])
    if (signals.std(axis=0) > 0).sum() >= 2:
        mean, peak = _brute_corr(signals)
        assert np.isclose(m.tile_corr_mean, mean) and np.isclose(m.tile_corr_max, peak)
    summary = m.summary(below_k=3)
    px = extract.sum(axis=0)[m.extractable]
    # integer counts: the definition of pixels_below_k, exact
    assert summary["pixels_below_3"] == int((px < 3).sum())


def test_correlation_of_scan_and_s_matrix_equals_the_prediction():
    # One-hot columns over T trials: r = -1/(T-1) for every pair.
    scan = metrics(generate("scan", shape_rc=(40, 50), tile_px=10))
    T = 20
    assert np.isclose(scan.tile_corr_mean, 1 / (T - 1)) and np.isclose(scan.tile_corr_max, 1 / (T - 1))
    # S-matrix: k = (N+1)/2 ones per column, pairwise overlap (N+1)/4.
    had = generate("hadamard", shape_rc=(60, 75), tile_px=15)
    N = len(had)
    k, lam = (N + 1) / 2 / N, (N + 1) / 4 / N
    r = abs((lam - k * k) / (k * (1 - k)))
    m = metrics(had)
    assert np.isclose(m.tile_corr_mean, r) and np.isclose(m.tile_corr_max, r)


def test_paper_binomial_claim_for_pseudo_random_tiling():
    # 16 trials, 1000 tiles (25 x 40 tiles of 10 px), fill 1/2: the number of tiles lit in
    # fewer than 4 trials is Binomial(1000, P(Binom(16, 1/2) < 4)), about 10.6 on average.
    p = sum(comb(16, k) for k in range(4)) / 2 ** 16
    expected, var = 1000 * p, 1000 * p * (1 - p)
    counts = np.array([tiles_below(generate("pseudo-random", shape_rc=(250, 400), tile_px=10,
                                            trials=16, seed=s, grid_offsets="fixed"
                                            ).tile_matrix().sum(axis=0), 4)
                       for s in range(200)])
    # sampling statistics: within 4 standard errors; measured 0.345 against 0.917 (2.7x)
    assert abs(counts.mean() - expected) < 4 * np.sqrt(var / len(counts))
    # The spread over seeds is binomial too (sample variance within 4 sigma of its own
    # normal-theory spread, 2 var^2 / (n - 1)).
    assert abs(counts.var(ddof=1) - var) < 4 * np.sqrt(2 * var ** 2 / (len(counts) - 1))


def test_randomly_permuted_tiling_is_balanced_and_less_correlated_than_pseudo_random():
    permuted, pseudo = [], []
    for seed in range(3):
        kw = dict(shape_rc=(250, 400), tile_px=10, trials=16, fill=0.5, seed=seed,
                  grid_offsets="fixed")
        mp = metrics(generate("permuted", **kw))
        assert np.all(mp.tile_counts == 8)          # every tile exactly N f
        assert np.all(mp.fill_per_trial == 0.5)     # every trial exactly half the tiles
        permuted.append(mp.tile_corr_mean)
        mr = metrics(generate("pseudo-random", **kw))
        assert mr.tile_counts.min() < 8 < mr.tile_counts.max()
        pseudo.append(mr.tile_corr_mean)
    assert max(permuted) < min(pseudo)


def test_shifted_permuted_tiling_extracts_every_pixel_almost_equally_often():
    """Shifted per set of two complementary trials (fill 1/2): every pixel, margins included,
    is extracted once per set where its offset leaves it inside the tile: 8-10 times in 32
    trials of 8 px tiles with 1 px margins (9 = 16 x (6/8)^2 on average), where the fixed grid
    gives 16 or 0 and shifted pseudo-random tiles 0-18."""
    kw = dict(shape_rc=(128, 160), tile_px=8, margin_px=1, trials=32, fill=0.5, seed=4)
    seq = generate("permuted", **kw)
    assert seq.params["grid_offsets"] == "random"
    m = metrics(seq)
    assert np.all(m.tile_counts == 16)
    # integer counts on a fixed grid: 9 of 16, exact by construction (and the mean below)
    assert 8 <= m.pixel_counts.min() and m.pixel_counts.max() <= 10
    assert m.pixel_counts.mean() == pytest.approx(16 * (6 / 8) ** 2, rel=0.01)
    # by construction the designed counts have no spread (std 0): measured pseudo-random 2.14
    assert metrics(generate("pseudo-random", **kw)).pixel_counts.std() > 2 * m.pixel_counts.std()
    fixed = metrics(generate("permuted", **kw, grid_offsets="fixed")).pixel_counts
    assert set(np.unique(fixed)) == {0, 16}


def test_the_labs_default_permuted_design_leaves_no_pixel_unextracted():
    """8 trials of 16 px tiles, 2 px margins (the lab's first-start design): 4 sets of two
    complementary trials, so 4 grid offsets, a transversal of the pitch-4 lattice (one offset
    in each row class and each column class): every pixel's margin window meets one offset's
    row and one's column, so it is inside its tile for 2 or 3 of them (2.25 = 4 x (12/16)^2 on
    average). The 4 offsets drawn as for a long design left up to 1 pixel in 16 in the margin
    every time; a 2 x 2 grid half a tile apart gave counts 1, 2, 4 and a half-tile grid on the
    confocal image."""
    seq = generate("permuted", shape_rc=(256, 256), tile_px=16, margin_px=2, trials=8, seed=0)
    m = metrics(seq)
    assert np.all(m.tile_counts == 4)
    assert set(np.unique(m.pixel_counts)) == {2, 3}
    # exact by construction: 4 (12/16)^2 = 2.25, measured 2.25
    assert m.pixel_counts.mean() == pytest.approx(4 * (12 / 16) ** 2, rel=0.01)
    offsets = np.unique(seq.offsets_rc, axis=0)
    for axis in (0, 1):
        values = np.sort(offsets[:, axis])
        assert (values - values[0]).tolist() == [0, 4, 8, 12]
    # 16 trials: two transversals, 4-6 times; 6 trials (3 offsets) cannot reach every pixel
    kw = dict(shape_rc=(256, 256), tile_px=16, margin_px=2, seed=0)
    counts = metrics(generate("permuted", trials=16, **kw)).pixel_counts
    assert counts.min() == 4 and counts.max() == 6
    # integer counts: 6 trials cannot reach every pixel, exact by construction
    assert metrics(generate("permuted", trials=6, **kw)).pixel_counts.min() == 0


def test_shifted_grid_extracts_every_pixel_and_keeps_tile_counts():
    seq = generate("pseudo-random", shape_rc=(64, 72), tile_px=8, margin_px=1, trials=32, seed=3)
    assert seq.params["grid_offsets"] == "random" and seq.offsets_rc.shape == (32, 2)
    m = metrics(seq)
    extract = np.stack([seq.trial(t)[1] for t in range(len(seq))])
    assert np.array_equal(m.pixel_counts, extract.sum(axis=0))
    assert m.pixel_counts.min() > 0  # margins fall elsewhere in other trials
    # every residue of the shift along each axis equally often: the margins spread evenly
    for axis in (0, 1):
        assert np.bincount(seq.offsets_rc[:, axis], minlength=8).tolist() == [4] * 8
    # the expected extraction count is the same at every position in a tile (index-2 lattice)
    pos = np.zeros((8, 8))
    for dr, dc in seq.offsets_rc:
        inner = lambda d: ((np.arange(8) + d) % 8 >= 1) & ((np.arange(8) + d) % 8 < 7)
        pos += np.outer(inner(dr), inner(dc))
    # integer counts: every position equally often, exact by construction
    assert np.ptp(pos) == 0
    # plans from before shifted grids rebuild with the fixed grid
    old = dict(seq.params)
    old.pop("grid_offsets")
    assert from_params(old).offsets_rc is None
