"""The sequencer against fake ports: recorded frames equal the ground truth, faults are
retried or paused with a message, pause/cancel/resume keep every frame, memory is flat in N."""

import json
import threading
import time
import tracemalloc

import numpy as np
import pytest

from engine.base.plan import Plan
from engine.acquisition.sequencer import AcquisitionOptions, Sequencer
from engine.errors import SacError
from engine.sessions.reader import read_session
from engine.sessions.writer import SessionWriter

from .fakes import FakeCamera, FakeProjector, make_calibration, pattern_frames, truth_frames

SEED = 7


def make_run(folder, plan, calibration, *, faults=None, options=AcquisitionOptions(),
             resume=False, period_s=0.0, frame_for_step=None, record=True, **kwargs):
    writer = (SessionWriter.resume(folder, fsync=False) if resume else
              SessionWriter.create(folder, plan, calibration, rig={"name": "fake"},
                                   acquisition=options.to_dict(), fsync=False))
    projector = FakeProjector(calibration, record=record)
    camera = FakeCamera(projector, calibration, seed=SEED, faults=faults, period_s=period_s)
    seq = Sequencer(writer, projector=projector, camera=camera,
                    frame_for_step=frame_for_step or pattern_frames(SEED, calibration=calibration),
                    options=options,
                    **kwargs)
    return seq, projector, camera


def run_sync(*args, stop_on_fault=False, **kwargs):
    seq, projector, camera = make_run(*args, **kwargs)
    seq.setup()
    try:
        outcome = seq.run(stop_on_fault=stop_on_fault)
    finally:
        seq.teardown()
    return outcome, projector, camera


def journal(folder):
    return [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]


def assert_frames_equal_truth(folder, plan, calibration):
    truth = truth_frames(plan, calibration, seed=SEED)
    got = list(read_session(folder))
    assert [s.index for s, _ in got] == list(range(len(plan)))
    for (step, frame), expected in zip(got, truth):
        assert np.array_equal(frame, expected), f"step {step.index} differs from the truth"


@pytest.fixture
def calibration():
    return make_calibration()


def test_clean_run_records_the_truth_and_notifies_in_order(tmp_path, calibration):
    plan = Plan(12, {"kind": "test"}, dark=True)
    events, progress = [], []
    outcome, projector, camera = run_sync(tmp_path / "s", plan, calibration,
                                          listeners=[events.append],
                                          on_progress=progress.append)
    assert (outcome.state, outcome.written, outcome.total) == ("done", 14, 14)
    assert projector.shown == [s.frame_id for s in plan.steps()]
    assert camera.captures == 14 and projector.closed and camera.closed
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)
    entries = journal(tmp_path / "s")
    assert [e["seen_id"] for e in entries] == [s.frame_id for s in plan.steps()]
    assert all(e["attempts"] == 1 for e in entries)
    truth = truth_frames(plan, calibration, seed=SEED)
    assert [e.step.index for e in events] == list(range(14))
    assert all(np.array_equal(e.frame, t) for e, t in zip(events, truth))
    assert [p.done for p in progress] == list(range(1, 15))
    assert progress[-1].eta_s == 0 and progress[0].total == 14
    manifest = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert manifest["completed_utc"] and manifest["acquisition"]["verify"] == "auto"


@pytest.mark.parametrize("kind,reshown", [("timeout", True), ("dropped", True),
                                          ("wrong-size", True), ("stale", False),
                                          ("mixed", False)])
def test_single_faults_are_retried(tmp_path, calibration, kind, reshown):
    plan = Plan(10, {"kind": "test"})
    # capture 5 is the first attempt at step 4
    outcome, projector, _ = run_sync(tmp_path / "s", plan, calibration, faults={5: kind})
    assert outcome.state == "done"
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)
    assert [e["attempts"] for e in journal(tmp_path / "s")] == [1] * 4 + [2] + [1] * 6
    assert projector.shown.count(4) == (2 if reshown else 1)


def test_without_the_check_a_stale_frame_would_be_recorded(tmp_path, calibration):
    plan = Plan(10, {"kind": "test"})
    outcome, _, _ = run_sync(tmp_path / "s", plan, calibration, faults={5: "stale"},
                             options=AcquisitionOptions(verify="none"))
    assert outcome.state == "done"
    frames = [f for _, f in read_session(tmp_path / "s")]
    truth = truth_frames(plan, calibration, seed=SEED)
    assert np.array_equal(frames[4], truth[3]) and not np.array_equal(frames[4], truth[4])


def test_persistent_fault_pauses_with_a_message_and_keeps_what_was_written(tmp_path, calibration):
    plan = Plan(10, {"kind": "test"})
    options = AcquisitionOptions(max_retries=2)
    outcome, _, _ = run_sync(tmp_path / "s", plan, calibration, options=options,
                             faults=lambda n: "timeout" if n >= 6 else None, stop_on_fault=True)
    assert outcome.state == "paused" and outcome.written == 5
    assert "step 5" in outcome.message and "failed 3 times" in outcome.message
    assert "time-out" in outcome.message and "\n" not in outcome.message
    assert len(journal(tmp_path / "s")) == 5
    # the camera is fixed: resume completes the same session with the same frames
    outcome, _, _ = run_sync(tmp_path / "s", plan, calibration, options=options, resume=True)
    assert outcome.state == "done"
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)


def wait_for(predicate, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.005)


def test_threaded_pause_and_resume(tmp_path, calibration):
    plan = Plan(40, {"kind": "test"})
    states = []
    seq, _, camera = make_run(tmp_path / "s", plan, calibration, period_s=0.004,
                              on_state=lambda s, m: states.append(s))
    caller = threading.get_ident()
    threads = []
    seq.listeners.append(lambda e: threads.append(threading.get_ident()))
    seq.start()
    wait_for(lambda: seq.writer.next_index >= 5)
    seq.pause()
    wait_for(lambda: seq.state == "paused")
    # paused between steps: every frame captured so far is written, then nothing moves
    wait_for(lambda: seq.writer.next_index == camera.captures)
    held = seq.writer.next_index
    time.sleep(0.2)  # a window for a broken pause to show itself in, not a wait for an event
    assert seq.writer.next_index == held < len(plan)
    seq.resume()
    outcome = seq.wait(20)
    assert outcome.state == "done" and outcome.written == len(plan) == 41
    assert states[:2] == ["running", "paused"] and states[-1] == "done"
    assert caller not in threads
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)


def test_cancel_then_resume_gives_the_uninterrupted_frames(tmp_path, calibration):
    plan = Plan(40, {"kind": "test"})
    seq, _, _ = make_run(tmp_path / "s", plan, calibration, period_s=0.004)
    seq.start()
    wait_for(lambda: seq.writer.next_index >= 5)
    seq.cancel()
    outcome = seq.wait(10)
    # not a threshold: where the cancel landed, integer counts of written steps (by construction of the check)
    assert outcome.state == "cancelled" and 5 <= outcome.written < len(plan)
    assert len(journal(tmp_path / "s")) == outcome.written
    outcome, _, _ = run_sync(tmp_path / "s", plan, calibration, resume=True)
    assert outcome.state == "done"
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)


def test_fault_pause_in_a_thread_waits_for_resume(tmp_path, calibration):
    plan = Plan(12, {"kind": "test"})
    options = AcquisitionOptions(max_retries=2)
    messages = []
    seq, _, _ = make_run(tmp_path / "s", plan, calibration, options=options,
                         faults=lambda n: "dropped" if 6 <= n < 9 else None,
                         on_state=lambda s, m: messages.append((s, m)))
    seq.start()
    wait_for(lambda: seq.state == "paused")
    assert "step 5" in seq.message and "dropped" in seq.message
    # steps 0-4 were captured before step 5 failed: the writer finishes them, and only them
    wait_for(lambda: seq.writer.next_index >= 5)
    assert seq.writer.next_index == 5
    seq.resume()
    outcome = seq.wait(10)
    assert outcome.state == "done"
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)


def test_brightness_fallback_catches_a_stale_dark_frame(tmp_path):
    calibration = make_calibration(frame_id=False)
    plan = Plan(4, {"kind": "test"}, dark=True)
    # capture 2 is the floodlit step; "stale" returns the dark frame shown before
    outcome, _, _ = run_sync(tmp_path / "a", plan, calibration, faults={2: "stale"})
    assert outcome.state == "done"
    assert [e["attempts"] for e in journal(tmp_path / "a")][:2] == [1, 2]
    assert_frames_equal_truth(tmp_path / "a", plan, calibration)
    run_sync(tmp_path / "b", plan, calibration, faults={2: "stale"},
             options=AcquisitionOptions(verify="none"))
    frames = [f for _, f in read_session(tmp_path / "b")]
    assert np.array_equal(frames[1], frames[0])  # the floodlit slot holds the dark frame


def test_bad_projector_frame_and_options_are_clear_errors(tmp_path, calibration):
    plan = Plan(3, {"kind": "test"})
    seq, _, _ = make_run(tmp_path / "s", plan, calibration,
                         frame_for_step=lambda step: np.zeros((1, 10, 10), np.uint8))
    seq.setup()
    with pytest.raises(SacError, match="projector frame of step 0 has shape"):
        seq.run()
    seq.teardown()
    with pytest.raises(SacError, match="max_retries"):
        AcquisitionOptions(max_retries=-1)
    with pytest.raises(SacError, match="verify"):
        make_run(tmp_path / "t", plan, calibration, options=AcquisitionOptions(verify="magic"))
    with pytest.raises(SacError, match="needs a frame-id patch"):
        make_run(tmp_path / "u", plan, make_calibration(frame_id=False),
                 options=AcquisitionOptions(verify="frame-id"))


MEMORY_PROBE = r"""
import sys, tracemalloc
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from engine.base.plan import Plan
from engine.acquisition.sequencer import AcquisitionOptions
from acquisition.fakes import make_calibration, pattern_frames
from acquisition.test_sequencer import SEED, journal, run_sync

out = Path(sys.argv[2])
calibration = make_calibration(proj_rc=(256, 384), cam_rc=(240, 320))
inline = AcquisitionOptions(pipelined=False)


def run(trials, name):
    outcome, projector, _ = run_sync(out / name, Plan(trials, {"kind": "test"}), calibration,
                                     record=False, options=inline,
                                     frame_for_step=pattern_frames(SEED, shape_rc=(256, 384),
                                                                   calibration=calibration))
    assert outcome.state == "done" and projector.shows == trials + 1


def peak(trials, name):
    tracemalloc.start()
    try:
        run(trials, name)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        assert len(journal(out / name)) == trials + 1  # read untraced: it is N lines long


run(1000, "warm")
small = max(peak(10, f"small{k}") for k in range(3))
print(small, peak(1000, "large"))
"""


def test_memory_is_constant_in_the_number_of_trials(tmp_path):
    # Frames of 100-150 kB: large enough that the interpreter's own jitter of a few tens of kB
    # is small against one frame, small enough that 1000 trials take a few seconds. A leak of
    # 300 bytes per step would already fail.
    #
    # What is measured is growth with N and nothing else: in its own interpreter (tracemalloc
    # counts every thread, and in a full suite other tests' threads allocated meanwhile, which
    # failed this test under load), with the frames written inline (a writer thread's timing
    # changes which frames happen to be alive at the peak, not how memory grows with N), after
    # an untraced warm-up: CPython keeps freed tuples and floats on bounded free lists (2000
    # per size) that fill during the first thousand steps; filled while traced they would look
    # like growth with N although they are a fixed cache. The pipelined path adds at most
    # one queued frame by construction (a one-slot queue), whatever N is.
    import subprocess
    import sys
    from pathlib import Path

    tests = str(Path(__file__).resolve().parent.parent)
    proc = subprocess.run([sys.executable, "-c", MEMORY_PROBE, tests, str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    small, large = (int(v) for v in proc.stdout.split())
    assert large <= 1.2 * small, f"peak {large} B for 1000 trials vs {small} B for 10"


def test_a_failing_listener_stops_the_run_with_a_message_and_keeps_the_frames(tmp_path, calibration):
    plan = Plan(8, {"kind": "test"})

    def listener(event):
        if event.step.index == 4:
            raise ValueError("accumulator exploded")

    outcome, _, _ = run_sync(tmp_path / "s", plan, calibration, listeners=[listener])
    assert outcome.state == "failed" and outcome.written == 5
    assert "listener failed at step 4" in outcome.message and "exploded" in outcome.message
    outcome, _, _ = run_sync(tmp_path / "s", plan, calibration, resume=True)
    assert outcome.state == "done"
    assert_frames_equal_truth(tmp_path / "s", plan, calibration)


def test_a_disk_error_fails_the_run_with_a_message(tmp_path, calibration, monkeypatch):
    import engine.sessions.writer as writer_module

    real = writer_module.write_frame
    calls = []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(*args, **kwargs)

    monkeypatch.setattr(writer_module, "write_frame", flaky)
    outcome, _, _ = run_sync(tmp_path / "s", Plan(6, {"kind": "test"}), calibration)
    assert outcome.state == "failed" and outcome.written == 2
    assert "writing the session failed" in outcome.message and "No space" in outcome.message
    assert len(journal(tmp_path / "s")) == 2


def test_a_camera_of_the_wrong_size_is_refused_at_setup(tmp_path, calibration):
    seq, _, camera = make_run(tmp_path / "s", Plan(3, {"kind": "test"}), calibration)
    camera.frame_shape = (1, 30, 40)
    with pytest.raises(SacError, match=r"camera frame shape \(1, 30, 40\) does not match"):
        seq.setup()
    seq.teardown()


def test_a_setup_failure_on_the_worker_thread_ends_as_failed_with_the_message(tmp_path,
                                                                              calibration):
    seq, projector, camera = make_run(tmp_path / "s", Plan(3, {"kind": "test"}), calibration)
    camera.frame_shape = (1, 30, 40)
    seq.start()
    outcome = seq.wait(10)
    assert outcome.state == "failed" and "camera frame shape (1, 30, 40)" in outcome.message
    assert camera.closed and projector.closed and seq.state == "failed"
