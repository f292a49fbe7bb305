"""Moving scenes: the simulator renders each trial's time with truth per trial; the live window
follows a walking soldier."""

import numpy as np
import pytest

from engine.demo.figures import ncc
from engine.errors import SacError
from engine.live.session import LiveSession
from engine.live.simulated import SimulatedLiveSource
from engine.patterns.sequence import generate
from engine.sim.renderer import SimOptions
from engine.sim.motion import scene_at, velocities
from engine.sim.scene import load_scene_document

FAST = SimOptions(shadows=False)   # both runs alike; the bench builds twice as fast


def test_truth_follows_the_velocity_and_quantum():
    source = SimulatedLiveSource("demo", "soldier-walking", options=FAST)
    bench = source.renderer
    assert set(bench.velocities) == {"soldier", "arms"}
    # by construction: positions are quantised to the reference pixel (0.3 mm on the demo rig), so within half of it (0.15) plus rounding
    assert bench.offsets_at(1.0)["soldier"].tolist() == pytest.approx([3.0, 0.0, 0.0], abs=0.16)
    px = bench.rig.reference.px_mm
    t0, t1 = bench.truth_at(0.0), bench.truth_at(10 * px / 3.0)    # 10 reference pixels later
    cols0 = np.flatnonzero(t0.target_image.sum(axis=0) > 0)
    cols1 = np.flatnonzero(t1.target_image.sum(axis=0) > 0)
    # the soldier's silhouette moved 10 pixels along the reference grid's columns
    # by construction: a silhouette's edge moves in whole pixels, one pixel of rounding either way
    assert cols1.min() - cols0.min() == pytest.approx(10, abs=1)
    assert bench.renderers_built == 2


def test_a_bad_velocity_is_one_clear_error():
    doc = load_scene_document("soldier-walking")
    doc["objects"][0]["velocity_mm_s"] = [1, "fast", 0]
    with pytest.raises(SacError, match="velocity_mm_s"):
        velocities(doc)
    moved = scene_at(load_scene_document("soldier-walking"), {"soldier": np.array([1.0, 2.0, 0.0])})
    assert moved["objects"][0]["center_mm"] == [1.0, 2.0, 0.0]
    assert "velocity_mm_s" not in moved["objects"][0]


def _live_ncc(scene: str) -> float:
    source = SimulatedLiveSource("demo", scene, seed=2, options=FAST)
    cal = source.calibration
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=16, tile_px=16, margin_px=2)
    session = LiveSession(cal, patterns, source, window=32, rate_hz=100.0)
    for _ in range(32):
        session.step()
    images = session.images()
    truth = source.renderer.truth_at((session.trial - 1) / session.rate_hz)   # where it is now
    return ncc(images.confocal_sap.image, truth.target_image, images.confocal_sap.valid)


def test_live_image_of_the_walking_soldier_keeps_most_of_the_static_correlation():
    static, moving = _live_ncc("soldier"), _live_ncc("soldier-walking")
    assert static > 0.4
    assert moving >= 0.8 * static, (static, moving)
