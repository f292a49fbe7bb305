"""The design note's tables, measured through the idealised simulated bench.

A step scene: the left half of the field is a screen on the focal plane (points A), the right
half a screen 60 mm in front of it (points B, outside the hot spot). The demo rig's cameras are
coaxial with their projectors (share s = 1/M); the array rig's are not.
"""

import numpy as np
import pytest

from engine.demo.acquire import confocal_run
from engine.demo.figures import erode
from engine.devices.simulated import SimulatedBench
from engine.sim.renderer import SimOptions
from engine.sim.load import make_renderer
from engine.sim.truth import ground_truth

# Depth of the near half per rig: beyond the hot spot of 16-px tiles (the array's aperture is
# narrower, so its off-plane points must be farther out).
NEAR_MM = {"demo": 60.0, "array": 160.0}


def step_scene(near_mm):
    return {"schema": "sac-scene", "schema_version": 1, "name": "step", "objects": [
        {"type": "plane", "name": "near", "center_mm": [60, 0, near_mm], "size_mm": [300, 120],
         "texture": {"kind": "constant", "albedo": 0.7}},
        {"type": "plane", "name": "focal", "center_mm": [0, 0, 0], "size_mm": [300, 300],
         "texture": {"kind": "constant", "albedo": 0.85}}]}


def _measure(rig_name, *, margin_px, trials=64):
    near = NEAR_MM[rig_name]
    bench = SimulatedBench(renderer=make_renderer(rig_name, step_scene(near), options=SimOptions.idealised()))
    calib = bench.calibration_truth()
    # the fixed grid: the figures are read in tile interiors, the same pixels in every trial
    listener = confocal_run(bench, calib, family="permuted", trials=trials, tile_px=16, margin_px=margin_px,
                            grid_offsets="fixed")
    acc = listener.accumulator
    cam = calib.central_camera()
    truth = ground_truth(bench.renderer, camera=cam)
    depth = np.nan_to_num(truth.depth_mm, nan=-99)
    # Tile interiors only: idealised optics still sample projector pixels bilinearly at edges.
    rows, cols = (np.arange(n) % 16 for n in calib.ref_shape_rc)
    tiles = ((rows >= 3) & (rows <= 12))[:, None] & ((cols >= 3) & (cols <= 12))[None, :]
    valid = erode(listener.plan.valid[cam], 4)
    on = erode(np.abs(depth) < 0.5, 6) & valid & tiles
    # Near the centre, where every projector's footprint still reaches the near plane.
    rr, cc = np.mgrid[0:calib.ref_shape_rc[0], 0:calib.ref_shape_rc[1]]
    central = np.hypot(rr - calib.ref_shape_rc[0] / 2, cc - calib.ref_shape_rc[1] / 2) < 0.33 * calib.ref_shape_rc[0]
    off = erode(np.abs(depth - near) < 0.5, 6) & valid & tiles & central
    F = acc.floodlit().image[cam]
    ratios = {"E1": acc.extracted_mean()[cam] / F, "E0": acc.dark_mean()[cam] / F,
              "Sa/N": (acc.all_trials_sum()[cam] / acc.trial_count) / F,
              "C": acc.normalized().image[cam] / F, "D": acc.differential().image[cam] / F,
              "eq": acc.paper_coded().image[cam] / F}
    return {k: (float(v[on].mean()), float(v[off].mean())) for k, v in ratios.items()}, \
        calib.cameras[cam].coaxial_with is not None, len(calib.projectors), int(on.sum()), int(off.sum())


@pytest.fixture(scope="module", params=["demo", "array"])
def measured(request):
    return _measure(request.param, margin_px=2)


def test_tables_within_two_percent(measured):
    figures, coaxial, M, n_on, n_off = measured
    assert n_on > 2000 and n_off > 2000
    f = 0.5
    s = 1.0 / M if coaxial else 0.0
    expected = {"E1": (1.0, s + f * (1 - s)), "E0": (0.0, f * (1 - s)), "Sa/N": (f, f),
                "C": (1 - f, 0.0), "D": (1.0, 0.0)}
    for name, (on, off) in expected.items():
        got_on, got_off = figures[name]
        assert got_on == pytest.approx(on, abs=0.02), (name, "on", figures)
        assert got_off == pytest.approx(off, abs=0.02), (name, "off", figures)


def test_paper_equations_end_at_half_the_normalised_value():
    """Without margins (n1 = N f), eqs. (1)/(2) literally give M/4 where the note's form gives M/2."""
    figures, coaxial, M, _, _ = _measure("demo", margin_px=0, trials=32)
    eq_on, eq_off = figures["eq"]
    c_on, _ = figures["C"]
    assert coaxial
    assert eq_on == pytest.approx(0.25, abs=0.02)
    assert c_on == pytest.approx(0.5, abs=0.02)
    assert c_on / eq_on == pytest.approx(2.0, rel=0.05)
    assert abs(eq_off) < 0.02
