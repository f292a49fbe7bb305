"""The designed family (engine.patterns.codes, engine.patterns.designer): its overlaps, its
prediction, its bad input. Thresholds come from the code's algebra (exact integers) and the
binomial spread of pseudo-random overlaps (docs/patterns.md, "Designed for the rig")."""

from __future__ import annotations

import numpy as np
import pytest

from engine.errors import SacError
from engine.patterns import from_params, generate
from engine.patterns.codes import hadamard_matrix, hadamard_orders, tile_colours
from engine.patterns.designer import (collision_weights, design_for_rig, fewest_colours,
                                      predicted_residual)
from engine.recon.handmade import grid_calibration


@pytest.fixture(scope="module")
def calib():
    # 3 x 3 coaxial devices 400 reference px apart on a 96 x 96 grid, 1 m away: a point 10 mm
    # off the plane sees its rays 4 px (one tile) apart per pitch, 30 mm 12 px
    return grid_calibration(grid_rc=(3, 3), camera_region_rc=(96, 96), projector_region_rc=(64, 64),
                            ref_shape_rc=(96, 96), ref_px_mm=0.5, focal_distance_mm=1000.0,
                            aperture_pitch_px=400.0, coaxial=True)


def test_hadamard_orders_are_orthogonal_and_normalised():
    for n in hadamard_orders()[:12]:
        H = hadamard_matrix(n).astype(int)
        assert np.array_equal(H.T @ H, n * np.eye(n, dtype=int)), n
        assert (H[0] == 1).all() and (H[:, 0] == 1).all()


def test_designed_tiles_overlap_exactly_by_colour():
    # per set: every tile lit N/2 times, two colours together N/4, one colour N/2 (f = 1/2)
    seq = generate("designed", shape_rc=(64, 64), trials=24, tile_px=8, margin_px=1, seed=3,
                   colours=11, colour_step=[1, 3], code_order=12)
    M = seq.tile_matrix().astype(int)
    colour = tile_colours(seq.grid.grid_rc, colours=11, step_rc=(1, 3))
    for s in range(2):
        G = M[12 * s:12 * (s + 1)].T @ M[12 * s:12 * (s + 1)]
        same = colour[:, None] == colour[None, :]
        assert (np.diag(G) == 6).all()
        assert (G[same] == 6).all() and (G[~same] == 3).all()
    assert len(np.unique(seq.offsets_rc, axis=0)) == 2  # one grid offset per set
    again = from_params(seq.params)
    assert all(np.array_equal(again.trial(t)[1], seq.trial(t)[1]) for t in range(24))
    # one set cannot move: tile interiors 6 of 12 trials, margins never, unless extracted
    # where the neighbouring tile is lit too (an edge: 3 of 12, both tiles' columns overlap)
    one = dict(shape_rc=(64, 64), trials=12, tile_px=8, margin_px=1, colours=11, colour_step=[1, 3])
    n1 = sum(generate("designed", **one).trial(t)[1].astype(int) for t in range(12))
    inner = (np.arange(64) % 8 >= 1) & (np.arange(64) % 8 < 7)
    # integer counts, exact by construction (6 of 12 trials extract each inner pixel)
    assert (n1[np.ix_(inner, inner)] == 6).all() and (n1[~inner] == 0).all()
    n1 = sum(generate("designed", **one, extract_margins=True).trial(t)[1].astype(int) for t in range(12))
    assert (n1[3, 8:64:8][:-1] == 3).all() and (n1[np.ix_(inner, inner)] == 6).all()


def test_exact_design_leaves_no_predicted_residual_beyond_the_hot_spot(calib):
    lo_hi = (10.0, 30.0)
    deltas, weights = collision_weights(calib, depth_range_mm=lo_hi, tile_px=4)
    need = fewest_colours(deltas, weights)
    design = design_for_rig(calib, depth_range_mm=lo_hi, trials=40, tile_px=4, exact=True)
    assert design.same_colour_share == 0.0 and design.colours >= need
    seq = generate("designed", shape_rc=(96, 96), trials=40, tile_px=4, seed=1, **design.options)
    rival = generate("pseudo-random", shape_rc=(96, 96), trials=40, tile_px=4, seed=1)
    for depth in (14.0, 26.0):
        r = predicted_residual(seq, calib, depth, camera=4)
        q = predicted_residual(rival, calib, depth, camera=4)
        inner = np.isfinite(r) & np.isfinite(q)
        inner[:16], inner[-16:], inner[:, :16], inner[:, -16:] = False, False, False, False
        # rays of 8 projectors, each 4 + tiles away: the code's overlaps are exact (0 to
        # rounding); pseudo-random overlaps spread binomially, sd sqrt(2 / (N M')) = 0.079
        assert np.abs(r[inner]).max() < 1e-6
        assert np.std(q[inner]) > 0.079 / 1.5


def test_bad_input_says_what_is_possible(calib):
    with pytest.raises(SacError, match="reaches depths below"):
        design_for_rig(calib, depth_range_mm=(-40.0, 2000.0), trials=12, tile_px=4)
    with pytest.raises(SacError, match="multiple of a Hadamard order"):
        design_for_rig(calib, depth_range_mm=(10.0, 30.0), trials=10, tile_px=4)  # before any work
    with pytest.raises(SacError, match=r"needs trials >= \d+"):
        design_for_rig(calib, depth_range_mm=(-60.0, 60.0), trials=4, tile_px=4, exact=True)
    one = grid_calibration(grid_rc=(1, 1), camera_region_rc=(96, 96), projector_region_rc=(64, 64),
                           ref_shape_rc=(96, 96), aperture_pitch_px=40.0)
    with pytest.raises(SacError, match="1 projector"):
        design_for_rig(one, depth_range_mm=(10.0, 30.0), trials=12, tile_px=4)
    with pytest.raises(SacError, match="fill"):
        generate("designed", shape_rc=(64, 64), trials=12, tile_px=8, fill=0.3, colours=3,
                 colour_step=[1, 1])


def test_cli_design_prints_the_prediction_and_refuses_in_one_line(capsys):
    from engine.cli.main import main

    design = ["patterns", "--design", "rig", "--rig", "demo", "--camera", "9", "--tile-px", "16",
              "--margin-px", "2"]
    assert main(design + ["--depth-range=-40:40", "--trials", "12"]) == 0
    out = capsys.readouterr().out
    assert "predicted same-colour share" in out and "family: designed" in out
    for args in (["--depth-range=-40:4000", "--trials", "12"], ["--depth-range=-40:40", "--trials", "10"],
                 ["--depth-range=40:-40", "--trials", "12"]):
        try:
            code = main(design + args)
        except SystemExit as exc:  # argparse refuses the range itself
            code = exc.code
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, err


def _one_set_plane(seed, view, *, probe_blur_px=None):
    """A one-set designed code (64 x 64, 8 px tiles, 11 colours) and an accumulator fed one
    view per trial, ``view(lit)`` (floodlit 1); ``probe_blur_px``: the view is coaxial (share
    1/4) and gets its flood probe and a pattern probe blurred by that sigma first."""
    from engine.recon.accumulator import ConfocalAccumulator
    from engine.recon.coaxial_blur import blurred

    seq = generate("designed", shape_rc=(64, 64), trials=12, tile_px=8, margin_px=1, seed=seed,
                   colours=11, colour_step=[1, 3], code_order=12, fill=0.5)
    acc = ConfocalAccumulator((1, 64, 64), projector_count=4, coaxial=[probe_blur_px is not None],
                              fill_model=seq.fill_model, dtype=np.float64)
    acc.add_floodlit(np.ones((1, 64, 64), np.float32))
    if probe_blur_px is not None:
        acc.add_coaxial_probe(np.full((1, 64, 64), 0.25, np.float32))
        probe = seq.trial(0)[0].astype(np.float32)
        acc.add_coaxial_pattern_probe(0.25 * blurred(probe, probe_blur_px)[None], probe, views=[0])
    for t in range(len(seq)):
        lit, extract = seq.trial(t)
        acc.add_trial(np.asarray(view(lit), np.float32)[None], lit=lit, extract=extract)
    return acc


def test_off_plane_ray_on_another_colour_leaves_no_residual():
    # a view whose rays land one tile to the right (another colour: step b = 3 mod 11): over a
    # pixel's extracted trials that tile is lit in exactly half (the columns' orthogonality),
    # so the estimators must subtract exactly 1/2. Each trial's lit count also holds the
    # pixel's own colour class, lit with it: counting it made f about (K+1)/(2K) and the residual
    # -0.032..-0.040 F on this grid (docs/patterns.md, "Designed for the rig").
    acc = _one_set_plane(1, lambda lit: np.roll(lit, -8, axis=1))
    C = acc.normalized()
    inner = C.valid[0].copy()
    inner[:, 56:] = False                      # the last tile column's rays leave the grid
    assert inner.sum() == 7 * 8 * 36
    assert np.abs(C.image[0][inner]).max() < 1e-6   # exact integers over 6 trials each
    assert np.abs(acc.differential().image[0][inner]).max() < 1e-6


def test_fixed_grid_on_plane_gain_follows_the_measured_blur():
    # a one-set design keeps each pixel at one place in its tile: through a blur the on-plane
    # C / F is periodic with the tiles (an edge pixel loses light to a neighbour dark in half
    # its trials). Dividing by on_plane_gain((kappa, from the fitted blur), f) gives (1 - f)
    # everywhere. Synthetic plane, every projector blurred by sigma 1.5 px, share 1/4, no noise.
    from engine.recon.coaxial_blur import blurred
    from engine.recon.estimators import on_plane_gain

    acc = _one_set_plane(2, lambda lit: blurred(lit.astype(np.float32), (1.5, 1.5)),
                         probe_blur_px=(1.5, 1.5))
    # measured: the fit (golden-section steps to 0.02 px) gives 1.4977, 0.0023 off; 0.05 allowed
    assert np.allclose(acc.coaxial_blur_px[0], (1.5, 1.5), atol=0.05)
    C = acc.normalized()
    inner = C.valid[0].copy()
    inner[:8], inner[-8:], inner[:, :8], inner[:, -8:] = False, False, False, False  # grid edge
    raw = C.image[0][inner]
    # the ripple, tile centre vs corner pixels: 0.358..0.490 (0.13) for seeds 0-3; 1.6x margin
    assert raw.max() - raw.min() > 0.08
    flat = raw / on_plane_gain(acc.coaxial_parts()[0][0], acc.realised_fill())[inner]
    # the fitted sigma is 1.4977 (its 0.02 px steps): worst |flat - 1/2| 0.0006 over seeds 0-3
    assert np.abs(flat - 0.5).max() < 0.005
