"""Coaxial probes per virtual projector (``--coaxial all``, in memory: the plan's steps and
their journal names are tests/base/test_plan.py's): every coaxial camera reconstructs
with the share and the blur its own projector's probes measured."""

import numpy as np

from engine.demo.acquire import confocal_run, single_projector_frame, views_under
from engine.demo.figures import off_plane_residuals
from engine.demo.run import RECIPES
from engine.devices.simulated import SimulatedBench


def test_every_coaxial_camera_gets_the_share_and_blur_of_its_own_projector():
    bench = SimulatedBench("demo", "blocks", seed=1)
    calib = bench.calibration_truth()
    listener = confocal_run(bench, calib, family="pseudo-random", trials=1, tile_px=8, margin_px=1,
                            seed=1, coaxial_probe="all")
    acc = listener.accumulator
    share, valid = acc.coaxial_share()
    F = acc.floodlit().image
    for k in (0, 10):   # a corner and the central camera (each check costs two renders)
        cam = calib.cameras[k]
        # the scene lit by camera k's own projector alone, over the floodlit scene
        own = views_under(bench, calib, single_projector_frame(calib, cam.coaxial_with))[k]
        bright = valid[k] & (F[k] > 0.3 * np.percentile(F[k][valid[k]], 99))
        ratio = own[bright] / F[k][bright]
        # shot noise of two frames; another projector's share differs by its shadows
        assert np.median(np.abs(share[k][bright] - ratio)) < 0.1 * np.median(ratio), k
        assert abs(np.median(share[k][bright]) - 1 / 16) > 0.004, k   # not the nominal 1/M
    # the coaxial light's blur, fitted per camera: the optics' 0.5 projector px (0.9 reference
    # px) and 0.6 camera px, sampling, foreshortened more in some views (1.9-4.0 px measured)
    assert all(0.8 < sigma < 5.0 for blur in acc.coaxial_blur_px for sigma in blur)
    kappa, beta = acc.coaxial_parts()
    assert 0.7 < kappa[:, acc.n1 > 0].mean() < 0.98 and 0.02 < beta[:, acc.n0 > 0].mean() < 0.3


def test_measured_shares_and_blur_leave_blocks_off_plane_dark_in_every_camera():
    # The design note's bias figure: each coaxial camera's off-plane mean over its on-plane mean.
    # With s = 1/M it is -0.4..-4.4% on blocks, with the shares alone -1.3..-3.7%
    # (bench/bench_coaxial_share.py, 8 seeds).
    bench = SimulatedBench("demo", "blocks", seed=0)
    calib = bench.calibration_truth()
    recipe = RECIPES["blocks"]
    acc = confocal_run(bench, calib, seed=0, coaxial_probe="all", **recipe).accumulator
    sizes = {"tile_px": recipe["tile_px"], "margin_px": recipe["margin_px"]}
    normalized = off_plane_residuals(bench.renderer, calib, acc.normalized(), acc.floodlit(), **sizes)
    differential = off_plane_residuals(bench.renderer, calib, acc.differential(), acc.floodlit(), **sizes)
    assert normalized.shape == differential.shape == (16,)
    # The differential estimator subtracts the off-plane light trial by trial: +-0.2% per run
    # (8 seeds: -0.12..+0.08% per camera, standard error 0.05%).
    assert np.all(np.abs(differential) < 0.002), differential
    # One run of the normalised estimator carries an offset from the pattern draw, common to all
    # cameras (+-0.3% over seeds, in the noise-free simulator too); over 8 seeds every camera's
    # mean is -0.05..+0.06% (standard error 0.12%), so one run is held to +-0.5%.
    assert np.all(np.abs(normalized) < 0.005), normalized
