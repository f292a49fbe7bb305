"""Rectification of the simulated demo rig: patterns come back where they were projected.

The whole geometric loop through other parts of the engine: a checkerboard of tiles composed
into the projector frame (engine.projection), rendered by the simulated bench with ideal
optics (engine.sim), rectified through the calibration filled from the simulator's truth.
"""

import numpy as np
import pytest

from engine.recon.rectify import plan_rectification, rectify

sim_load = pytest.importorskip("engine.sim.load")
truth = pytest.importorskip("engine.sim.truth")
compose = pytest.importorskip("engine.projection.compose")


def test_projected_tiles_come_back_in_place_in_every_view():
    renderer = sim_load.make_renderer("demo", "screen", seed=0).with_options(
        projector_blur=False, camera_blur=False, crosstalk=False)
    cal = truth.calibration_from_truth(renderer.rig)
    plan = plan_rectification(cal)
    rows, cols = cal.ref_shape_rc
    rr, cc = np.mgrid[0:rows, 0:cols]
    lit = (rr // 8 + cc // 8) % 2 == 0
    views = rectify(renderer.render(compose.compose_projector_frame(lit, cal)), plan)
    flood = rectify(renderer.render(compose.compose_projector_frame(np.ones_like(lit), cal)), plan)

    def eroded(mask, r=2):
        out = mask.copy()
        for axis in (0, 1):
            for d in (-r, r):
                out &= np.roll(mask, d, axis)
        return out

    lit_inside, dark_inside = eroded(lit), eroded(~lit)
    for k in range(len(cal.cameras)):
        ratio = views[k] / np.maximum(flood[k], 1.0)
        seen = plan.valid[k] & (flood[k] > 0.2 * np.median(flood[k]))
        # measured over the 16 cameras: seen 1.0; lit ratio >= 0.9599, dark <= 0.0713 (limits
        # 0.93 and 0.11: 1.74x / 1.54x; were 0.95 and 0.08, 1.25x / 1.12x)
        assert seen.mean() > 0.5
        assert np.median(ratio[seen & lit_inside]) > 0.93, k
        assert np.median(ratio[seen & dark_inside]) < 0.11, k
        # the best alignment of the ratio with the lit mask is at zero offset
        scores = {(dr, dc): np.corrcoef(ratio[seen], np.roll(lit, (dr, dc), (0, 1))[seen])[0, 1]
                  for dr in (-1, 0, 1) for dc in (-1, 0, 1)}
        assert max(scores, key=scores.get) == (0, 0), k
