"""DLP pattern mode: 24 bit-planes per RGB frame, a simulated DLP bench, the plan's record."""

import numpy as np
import pytest

from engine.base.plan import Plan
from engine.devices.dlp_simulated import SimulatedDLPProjector, TriggeredCamera
from engine.devices.simulated import SimulatedBench
from engine.errors import SacError
from engine.patterns.sequence import generate
from engine.pipeline.dlp_run import run_dlp_in_memory
from engine.pipeline.frames import PlanFrames
from engine.pipeline.listener import ConfocalListener
from engine.pipeline.run import run_in_memory
from engine.projection.dlp import (ORDERS, bitplane_name, pack_bitplanes, step_bitplane,
                                   unpack_bitplanes)


@pytest.mark.parametrize("order", sorted(ORDERS))
def test_pack_and_unpack_round_trip_bit_exactly(order):
    rng = np.random.default_rng(3)
    patterns = rng.random((24, 37, 53)) < 0.5
    frame = pack_bitplanes(patterns, order=order)
    assert frame.shape == (37, 53, 3) and frame.dtype == np.uint8
    np.testing.assert_array_equal(unpack_bitplanes(frame, order=order), patterns)
    few = pack_bitplanes(patterns[:5], order=order)          # unused planes stay dark
    np.testing.assert_array_equal(unpack_bitplanes(few, order=order)[:5], patterns[:5])
    assert not unpack_bitplanes(few, order=order)[5:].any()


def test_the_documented_bit_plane_order():
    one = np.zeros((24, 1, 1), bool)
    one[0] = True                                   # DLPC350 pattern 0 is G0
    assert pack_bitplanes(one, order="dlpc350")[0, 0].tolist() == [0, 1, 0]
    one[:] = False
    one[15] = True                                  # pattern 15 is R7
    assert pack_bitplanes(one, order="dlpc350")[0, 0].tolist() == [128, 0, 0]
    assert [bitplane_name(k) for k in (0, 7, 8, 16, 23)] == ["G0", "G7", "R0", "B0", "B7"]
    assert bitplane_name(0, "rgb") == "R0"
    with pytest.raises(SacError, match="binary"):
        pack_bitplanes(np.full((2, 4, 4), 7, np.uint8))
    with pytest.raises(SacError, match="order"):
        pack_bitplanes(one, order="dlpc9000")


def test_the_plan_records_each_steps_bit_plane():
    plan = Plan(30, {"family": "permuted"}, dlp={"order": "dlpc350"})
    again = Plan.from_dict(plan.to_dict())
    assert again == plan
    assert step_bitplane(again, again.step(0)) == {"frame": 0, "plane": 0, "name": "G0"}
    assert step_bitplane(again, again.step(25)) == {"frame": 1, "plane": 1, "name": "G1"}
    assert step_bitplane(Plan(3), Plan(3).step(0)) is None and "dlp" not in Plan(3).to_dict()
    with pytest.raises(SacError, match="order"):
        Plan(3, dlp={"order": "nope"})


def test_simulated_dlp_gives_the_confocal_image_of_one_pattern_per_frame():
    """Floodlit + 23 trials = one packed frame of 24 bit-planes, against the same 24 binary
    frames shown one per frame: the same frames reach the camera, so the same image."""
    images = {}
    for mode in ("frames", "dlp"):
        bench = SimulatedBench("demo", "soldier", seed=5)
        cal = bench.calibration_truth()
        patterns = generate("pseudo-random", shape_rc=cal.ref_shape_rc, trials=23, tile_px=16,
                            margin_px=2)
        plan = Plan(23, patterns.params, dlp={"order": "dlpc350"} if mode == "dlp" else None)
        frames = PlanFrames(cal, patterns)
        listener = ConfocalListener(cal, patterns)
        if mode == "dlp":
            dlp = SimulatedDLPProjector(bench)
            camera = TriggeredCamera(bench.camera, dlp)
            camera.open()
            names = run_dlp_in_memory(dlp, camera, plan, frames, listener)
            assert names == [step_bitplane(plan, s)["name"] for s in plan.steps()]
        else:
            bench.camera.open()
            run_in_memory(bench.projector, bench.camera, plan, frames, listener)
        images[mode] = listener.accumulator.differential()
        listener.close()
    np.testing.assert_array_equal(images["dlp"].image, images["frames"].image)
    assert images["dlp"].valid.mean() > 0.5
