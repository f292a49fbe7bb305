"""A camera lost mid-run through the real pylon driver (its emulator): the run pauses with one
line naming the resume command, the frames so far stay, and resuming completes the session
with exactly the frames of an uninterrupted run."""

import types

import numpy as np
import pytest

from .loop import HAVE_PYLON, LoopCamera

pytestmark = pytest.mark.skipif(not HAVE_PYLON, reason="pypylon not installed ('sac-confocal[pylon]')")

TRIALS = 5


@pytest.fixture(scope="module")
def sim():
    from engine.devices.simulated import SimulatedBench

    return SimulatedBench("demo", "blocks", seed=0)


def _args():
    return types.SimpleNamespace(pattern="sinuous", trials=TRIALS, tile_px=16, margin_px=2,
                                 fill=0.5, seed=0, depth_mm=0.0, dark=False, no_floodlit=False,
                                 coaxial=False)


def _run(folder, sim, tmp_path, *, fail_after=None, resume=False):
    from engine.acquisition.run import run_to_end
    from engine.acquisition.sequencer import AcquisitionOptions
    from engine.cli.acquire_cmd import frames_for_plan, plan_from_args
    from engine.devices.pylon_camera import PylonCamera
    from engine.sessions.writer import SessionWriter

    if resume:
        writer = SessionWriter.resume(folder)
        frame_for_step = frames_for_plan(writer.plan, writer.calibration)
    else:
        calibration = sim.calibration_truth()
        plan, _, frame_for_step = plan_from_args(_args(), calibration)
        writer = SessionWriter.create(folder, plan, calibration)
    camera = LoopCamera(sim.renderer, lambda: (sim.current_frame, sim.current_id),
                        PylonCamera(pixel_format="Mono16", frame_shape=(1, 1152, 1152)),
                        tmp_path / f"lit-{folder.name}", fail_after=fail_after)
    return run_to_end(writer, projector=sim.projector, camera=camera,
                      frame_for_step=frame_for_step,
                      options=AcquisitionOptions(max_retries=1, capture_timeout_s=2.0),
                      resume_command=f"sac acquire --resume --out {folder}")


def test_a_camera_closed_mid_run_pauses_and_resume_completes_bit_identically(sim, tmp_path):
    from engine.errors import SacError
    from engine.sessions.reader import read_session

    reference = tmp_path / "reference"
    _run(reference, sim, tmp_path)
    lost = tmp_path / "lost"
    with pytest.raises(SacError) as err:
        _run(lost, sim, tmp_path, fail_after=3)
    message = str(err.value)
    assert "\n" not in message and "was closed" in message
    assert f"the 3 frames before it are safe on disk; fix the device and run: sac acquire " \
           f"--resume --out {lost}" in message
    assert (lost / "journal.jsonl").read_text().count("\n") == 3
    _run(lost, sim, tmp_path, resume=True)
    got, want = list(read_session(lost)), list(read_session(reference))
    assert len(got) == len(want) == TRIALS + 1
    for (step_a, a), (step_b, b) in zip(got, want):
        assert step_a == step_b
        np.testing.assert_array_equal(a, b)
    import json
    entries = [json.loads(line) for line in (lost / "journal.jsonl").read_text().splitlines()]
    assert {e["meta"]["bit_depth"] for e in entries} == {16}
    assert all(e["meta"]["camera"].startswith("pylon:") and e["seen_id"] == e["frame_id"]
               for e in entries)
