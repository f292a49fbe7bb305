"""Pattern families: the masks obey their definitions, designs are balanced, seeds repeat."""

import json
from fractions import Fraction

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from engine.errors import SacError
from engine.patterns import FAMILIES, PatternSequence, from_params, generate

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
RANDOM_FAMILIES = ("pseudo-random", "permuted", "random-tiles", "sinuous")


@st.composite
def layouts(draw):
    tile = draw(st.integers(4, 12))
    rows = draw(st.integers(2 * tile, 6 * tile))
    cols = draw(st.integers(2 * tile, 6 * tile))
    margin = draw(st.integers(0, (tile - 1) // 2))
    return dict(shape_rc=(rows, cols), tile_px=tile, margin_px=margin,
                seed=draw(st.integers(0, 2 ** 31)))


def _kwargs(family, layout):
    kw = dict(layout)
    if family == "permuted":  # a balanced design needs an even tile count at fill 1/2
        rows, cols = kw["shape_rc"]
        kw["shape_rc"] = (rows, (-(-cols // kw["tile_px"]) // 2) * 2 * kw["tile_px"])
    if family == "multispot":
        kw["spacing_tiles"] = 2
    return kw


def _all_trials(seq):
    return [seq.trial(t) for t in range(len(seq))]


@FAST
@given(layout=layouts(), family=st.sampled_from([f for f in FAMILIES if f not in ("mask", "hadamard", "designed")]))
def test_extraction_lies_within_lit_and_same_seed_gives_same_patterns(layout, family):
    seq = generate(family, **_kwargs(family, layout))
    again = from_params(json.loads(json.dumps(seq.params)))  # the JSON params alone rebuild it
    for t in reversed(range(min(len(seq), 12))):  # any order: trials are independent
        lit, extract = seq.trial(t)
        assert lit.shape == extract.shape == seq.shape_rc and lit.dtype == extract.dtype == bool
        assert not np.any(extract & ~lit)
        lit2, extract2 = again.trial(t)
        assert np.array_equal(lit, lit2) and np.array_equal(extract, extract2)


@FAST
@given(layout=layouts(), family=st.sampled_from(RANDOM_FAMILIES))
def test_another_seed_gives_other_patterns(layout, family):
    kw = _kwargs(family, layout)
    a = generate(family, **kw)
    b = generate(family, **{**kw, "seed": kw["seed"] + 1})
    assert any(not np.array_equal(a.trial(t)[0], b.trial(t)[0]) for t in range(len(a)))


@FAST
@given(layout=layouts(), fill=st.sampled_from([0.2, 0.5, 0.7]))
# 0.7 * 15 * 11 rounds to 116 and 0.7 * 165 to 115: the families once counted the first way
@example(layout=dict(shape_rc=(15, 11), tile_px=4, margin_px=0, seed=0), fill=0.7)
def test_fill_within_tolerance(layout, fill):
    rows, cols = layout["shape_rc"]
    size, tile = rows * cols, layout["tile_px"]
    # Sinuous: exactly the requested number of pixels (quantile threshold).
    sinuous = generate("sinuous", fill=fill, **layout)
    assert all(lit.sum() == round(fill * size) for lit, _ in _all_trials(sinuous))
    # Randomly placed tiles stop as soon as the fill is reached: overshoot < one tile.
    placed = generate("random-tiles", fill=fill, **layout)
    for lit, _ in _all_trials(placed):
        assert round(fill * size) <= lit.sum() < round(fill * size) + tile * tile
    # Pseudo-random: the lit fraction of tiles over all trials is binomial: within 5 sigma.
    coins = generate("pseudo-random", fill=fill, trials=32, **layout).tile_matrix()
    sigma = np.sqrt(fill * (1 - fill) / coins.size)
    assert abs(coins.mean() - fill) < 5 * sigma


@FAST
@given(tiles_r=st.integers(1, 8), tiles_c=st.integers(1, 8), blocks=st.integers(1, 6),
       frac=st.sampled_from([Fraction(1, 2), Fraction(1, 4), Fraction(3, 4), Fraction(1, 3),
                             Fraction(2, 3)]),
       seed=st.integers(0, 1000))
def test_permuted_tiling_is_exactly_balanced(tiles_r, tiles_c, blocks, frac, seed):
    n = frac.denominator
    tiles_c = tiles_c * n  # the tile count must be a multiple of n
    trials = blocks * n
    seq = generate("permuted", shape_rc=(tiles_r * 4, tiles_c * 4), tile_px=4,
                   trials=trials, fill=float(frac), seed=seed, grid_offsets="fixed")
    M = seq.tile_matrix()
    assert M.shape == (trials, tiles_r * tiles_c)
    assert np.all(M.sum(axis=0) == trials * frac)           # every tile, N f trials
    assert np.all(M.sum(axis=1) == tiles_r * tiles_c * frac)  # every trial, T f tiles
    assert seq.fill == float(frac)
    # shifted per set of n trials (the default): the grid has a row and column more, and
    # any tile count; each set lights every tile m times and shares one grid offset
    seq = generate("permuted", shape_rc=(tiles_r * 4, tiles_c * 4), tile_px=4,
                   trials=trials, fill=float(frac), seed=seed)
    M, sets = seq.tile_matrix(), trials // n
    T = (tiles_r + 1) * (tiles_c + 1)
    assert M.shape == (trials, T) and np.all(M.sum(axis=0) == trials * frac)
    cut = -(-T // n) * n - T      # design columns left out beyond the grid's tiles (< n)
    assert np.all(np.abs(M.sum(axis=1) - T * frac) <= cut)
    for i in range(sets):
        assert np.all(M[i::sets].sum(axis=0) == frac.numerator)
        assert len({tuple(o) for o in seq.offsets_rc[i::sets]}) == 1


def test_permuted_swaps_break_the_block_structure():
    M = generate("permuted", shape_rc=(64, 64), tile_px=4, trials=16, seed=1,
                 grid_offsets="fixed").tile_matrix()
    blocks = generate("permuted", shape_rc=(64, 64), tile_px=4, trials=16, seed=1,
                      mix_rounds=0, greedy_swaps=0, grid_offsets="fixed").tile_matrix()
    # The block design has only 2 distinct columns; after the swaps nearly all are distinct.
    assert len({c.tobytes() for c in blocks.T}) == 2
    # measured 247 distinct of 256: 9 repeats against the 25.6 allowed (2.8x, on the repeats)
    assert len({c.tobytes() for c in M.T}) > 0.9 * M.shape[1]


@FAST
@given(spacing=st.integers(1, 4), tiles_r=st.integers(4, 9), tiles_c=st.integers(4, 9))
def test_scan_and_multispot_light_every_tile_once_at_the_spacing(spacing, tiles_r, tiles_c):
    shape = (tiles_r * 5, tiles_c * 5)
    scan = generate("scan", shape_rc=shape, tile_px=5).tile_matrix()
    assert np.array_equal(scan, np.eye(tiles_r * tiles_c, dtype=bool))  # lexicographic
    spacing = min(spacing, tiles_r, tiles_c)
    M = generate("multispot", shape_rc=shape, tile_px=5, spacing_tiles=spacing).tile_matrix()
    assert len(M) == spacing ** 2 and np.all(M.sum(axis=0) == 1)
    for row in M:
        r, c = np.divmod(np.flatnonzero(row), tiles_c)
        gap = np.maximum(abs(r[:, None] - r[None]), abs(c[:, None] - c[None]))
        assert np.all(gap[~np.eye(len(r), dtype=bool)] >= spacing)


def test_hadamard_s_matrix_properties():
    seq = generate("hadamard", shape_rc=(60, 75), tile_px=15)  # 4 x 5 = 20 tiles -> N = 31
    M = seq.tile_matrix().astype(int)
    N = len(seq)
    assert N == 31
    assert np.all(M.sum(axis=0) == (N + 1) // 2)
    overlap = M.T @ M
    assert np.all(overlap[~np.eye(20, dtype=bool)] == (N + 1) // 4)
    full = generate("hadamard", shape_rc=(7, 1), tile_px=1, trials=7).tile_matrix()
    assert np.all(full.sum(axis=1) == 4) and np.all(full.sum(axis=0) == 4)
    # Every trial of the subset stays near half full (rows are windows of an m-sequence).
    # integer counts of a fixed sequence (no draw, no float): 8-13 of 20, exact by construction
    assert M.sum(axis=1).min() >= 0.25 * 20 and M.sum(axis=1).max() <= 0.75 * 20


@pytest.mark.parametrize("k", range(2, 17))
def test_m_sequences_are_maximal_and_two_level(k):
    from engine.patterns.designs import m_sequence
    order = 2 ** k - 1
    s = m_sequence(order).astype(int)
    assert s.sum() == (order + 1) // 2
    # Period exactly `order`: no proper divisor period.
    assert all(not np.array_equal(s, np.roll(s, p)) for p in range(1, order) if order % p == 0)
    shifts = [1, 2, order // 3, order - 1] if order > 3 else [1, 2]
    assert all((s & np.roll(s, p)).sum() == (order + 1) // 4 for p in shifts)


@FAST
@given(layout=layouts())
def test_margins_shrink_tiles_or_erode(layout):
    m, tile = layout["margin_px"], layout["tile_px"]
    for offsets in ("fixed", "random"):
        seq = generate("pseudo-random", **layout, grid_offsets=offsets)
        dr, dc = (0, 0) if seq.offsets_rc is None else seq.offsets_rc[0]
        lit, extract = seq.trial(0)
        rr, cc = np.mgrid[:lit.shape[0], :lit.shape[1]]
        rr, cc = rr + dr, cc + dc  # a shifted grid: pixel (r, c) sits at (r + dr, c + dc) of it
        inside = ((rr % tile >= m) & (rr % tile < tile - m) & (cc % tile >= m) & (cc % tile < tile - m))
        assert np.array_equal(extract, lit & inside)
        # whole tiles: lit is constant over each tile of the shifted grid
        tiles = (rr // tile) * 10_000 + cc // tile
        for j in np.unique(tiles)[:20]:
            assert len(np.unique(lit[tiles == j])) == 1
    lit, extract = generate("sinuous", **layout).trial(1)
    # Brute force erosion: a pixel is extracted iff its whole (2m+1)^2 square (clipped to the
    # grid) is lit.
    padded = np.pad(lit, m, constant_values=True)
    full = np.ones_like(lit)
    for dr in range(2 * m + 1):
        for dc in range(2 * m + 1):
            full &= padded[dr:dr + lit.shape[0], dc:dc + lit.shape[1]]
    assert np.array_equal(extract, lit & full)


def test_flood_dark_and_matte(tmp_path):
    flood, dark = generate("flood", shape_rc=(20, 30)), generate("dark", shape_rc=(20, 30))
    assert flood.trial(0)[0].all() and flood.fill == 1.0
    assert not dark.trial(0)[0].any() and dark.fill == 0.0
    matte = np.linspace(0, 1, 600, dtype=np.float32).reshape(20, 30)
    seq = generate("mask", shape_rc=(20, 30), mask=matte, trials=3, tile_px=4, margin_px=1)
    assert len(seq) == 3 and not seq.is_binary
    assert np.array_equal(seq.image(2), matte)
    # the matte's 0.5 is the mask's definition, not a threshold
    assert np.array_equal(seq.trial(0)[0], matte >= 0.5)
    assert np.array_equal(PatternSequence.from_params(json.loads(json.dumps(seq.params))).image(0), matte)
    png = tmp_path / "matte.png"
    cv2.imwrite(str(png), np.rint(matte * 255).astype(np.uint8))
    loaded = generate("mask", shape_rc=(20, 30), mask_path=str(png))
    # an 8-bit PNG: half a code (0.5 / 255) by construction, plus float rounding
    assert np.abs(loaded.image(0) - matte).max() <= 0.5 / 255 + 1e-6
    assert from_params(loaded.params).params["mask_path"] == str(png)


def test_sequences_are_lazy():
    # A million trials cost nothing until rendered; the last renders like the first.
    for family in ("pseudo-random", "sinuous", "random-tiles"):
        seq = generate(family, shape_rc=(64, 64), trials=10 ** 6, seed=5)
        lit, _ = seq.trial(10 ** 6 - 1)
        assert np.array_equal(lit, seq.trial(10 ** 6 - 1)[0])
        # measured 0.0093 from half (27x)
        assert abs(lit.mean() - 0.5) < 0.25


@pytest.mark.parametrize("family, kwargs, word", [
    ("pseudo-random", dict(tile_px=0), "tile_px"),
    ("pseudo-random", dict(tile_px=-4), "tile_px"),
    ("pseudo-random", dict(shape_rc=(0, 64)), "shape_rc"),
    ("pseudo-random", dict(shape_rc=(64, -1)), "shape_rc"),
    ("pseudo-random", dict(trials=0), "trials"),
    ("pseudo-random", dict(fill=0.0), "fill"),
    ("sinuous", dict(fill=1.0), "fill"),
    ("random-tiles", dict(fill=1.5), "fill"),
    ("pseudo-random", dict(tile_px=8, margin_px=4), "margin_px"),
    ("pseudo-random", dict(margin_px=-1), "margin_px"),
    ("pseudo-random", dict(seed=-1), "seed"),
    ("permuted", dict(trials=15), "trials"),
    ("permuted", dict(fill=0.3, trials=16), "fill"),
    ("permuted", dict(shape_rc=(24, 24), tile_px=8, fill=0.5, grid_offsets="fixed"), "tile count"),
    ("scan", dict(trials=65), "trials"),
    ("multispot", dict(spacing_tiles=4, trials=17), "trials"),
    ("hadamard", dict(trials=64), "trials"),
    ("hadamard", dict(trials=31), "tiles"),
    ("nope", {}, "family"),
    ("sinuous", dict(spacing_tiles=2), "spacing_tiles"),
    ("mask", dict(mask=np.zeros((3, 3))), "mask"),
    ("mask", dict(mask=np.full((64, 64), 2.0)), "mask"),
    ("mask", dict(mask_path="/nonexistent/m.png"), "mask_path"),
])
def test_bad_input_names_the_parameter(family, kwargs, word):
    kw = dict(shape_rc=(64, 64), tile_px=8)
    kw.update(kwargs)
    with pytest.raises(SacError, match=word) as info:
        generate(family, **kw)
    assert "\n" not in str(info.value)


def test_the_families_table_drives_generate_the_cli_the_gui_and_the_docs():
    from pathlib import Path

    from engine.cli.main import build_parser
    from engine.lab.patterns import ACQUISITION_FAMILIES
    from engine.patterns.families import REGISTRY, cli_options

    assert set(FAMILIES) == set(REGISTRY)
    assert set(ACQUISITION_FAMILIES) == {n for n, f in REGISTRY.items() if f.acquisition}
    for name, row in REGISTRY.items():  # generate builds what the row describes
        kw = {"spacing_tiles": 2} if name == "multispot" else {"mask": np.ones((32, 32))} if name == "mask" else \
            {"colours": 3, "colour_step": [1, 1]} if name == "designed" else {}
        seq = generate(name, shape_rc=(32, 32), tile_px=8, **kw)
        assert seq.family == name and (seq.grid is not None) == row.tiled
        assert ("fill" in seq.params) == row.uses_fill
    note = (Path(__file__).resolve().parents[2] / "docs" / "patterns.md").read_text()
    table = note.split("| family | trials N |")[1].split("\n\n")[0]
    rows = [line for line in table.splitlines() if line.startswith("| `")]
    assert rows == [f.doc_row() for f in REGISTRY.values()]
    # every family option sac patterns offers is a flag there
    args = build_parser().parse_args(["patterns", "--family", "scan"])
    assert cli_options() and all(hasattr(args, o.cli.lstrip("-").replace("-", "_")) for _, o in cli_options())


@pytest.mark.parametrize("family,tile,margin,options", [("multispot", 16, 2, {"spacing_tiles": 3}),
                                                        ("multispot", 8, 1, {"spacing_tiles": 2}),
                                                        ("scan", 8, 1, {})])
def test_three_passes_of_a_scan_extract_every_pixel_margins_included(family, tile, margin, options):
    """One pass never extracts the margins (1 - (1 - 2m/tile)^2 of the plane: 44 % for 16 px
    tiles with 2 px margins); three passes shifted by tile/3 along the diagonal extract every
    pixel, each tile still lit once per pass, and the pass's multispot lattice keeps its spots
    s tiles apart (docs/patterns.md)."""
    shape = (48, 64)
    one = generate(family, shape_rc=shape, tile_px=tile, margin_px=margin, **options)
    three = generate(family, shape_rc=shape, tile_px=tile, margin_px=margin, passes=3, **options)
    # a shifted grid has one more row and column of tiles for the scan to visit
    assert len(three) == 3 * (len(one) if family == "multispot" else three.grid.n_tiles)
    n1_one = sum(ext.astype(int) for _, ext in one)
    n1 = sum(ext.astype(int) for _, ext in three)
    # exact by construction: the margins' share 1 - (1 - 2 m / t)^2, measured 0.4375
    assert (n1_one == 0).mean() == pytest.approx(1 - (1 - 2 * margin / tile) ** 2, abs=0.02)
    # integer counts, exact by construction
    assert n1.min() >= 1 and n1.max() <= 3
    lit = sum(lit.astype(int) for lit, _ in three)
    assert np.all(lit == 3)                                  # every pixel lit once per pass
    assert from_params(three.params).trial(len(three) - 1)[1].tobytes() == three.trial(len(three) - 1)[1].tobytes()
