"""Basler pylon through its camera emulation (PYLON_CAMEMU): live display rate and acquisition
rate against the camera's own.

1. The emulator's raw rates at its full 1024x1040 Mono8: free-running frames per second, and
   software-triggered frames per second (trigger, wait, retrieve; nothing else).
2. Live view: free-running frames through ``PylonCamera.capture`` drawn into a pyqtgraph
   ``ImageItem`` (Qt offscreen) with the clipped pixels counted, frames displayed per second.
   Goal >= 30.
3. Acquisition: the sequencer with a null projector and the pylon camera on software trigger,
   frames written by the session writer (fsync on), steps per second as a fraction of the
   triggered rate of 1 measured just before, in several rounds (median). Goal >= 95 %.

Ratios and rates come from one run on this machine; its CPU model is printed.

Run: PYTHONPATH=. QT_QPA_PLATFORM=offscreen python bench/bench_pylon.py [--frames 200]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PYLON_CAMEMU", "1")
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402

from engine.devices.pylon_camera import PylonCamera  # noqa: E402
from timing import cpu_model  # noqa: E402  (bench/timing.py)


def raw_rates(frames: int) -> tuple[float, float]:
    from pypylon import pylon

    cam = pylon.InstantCamera(pylon.TlFactory.GetInstance().CreateFirstDevice())
    cam.Open()
    cam.PixelFormat.Value = "Mono8"
    cam.TriggerSelector.Value = "FrameStart"
    cam.TriggerMode.Value = "Off"
    cam.StartGrabbing(pylon.GrabStrategy_OneByOne)
    t0 = time.perf_counter()
    for _ in range(frames):
        cam.RetrieveResult(5000, pylon.TimeoutHandling_ThrowException).Release()
    free = frames / (time.perf_counter() - t0)
    cam.StopGrabbing()
    cam.TriggerMode.Value = "On"
    cam.TriggerSource.Value = "Software"
    cam.StartGrabbing(pylon.GrabStrategy_OneByOne)
    t0 = time.perf_counter()
    for _ in range(frames):
        cam.WaitForFrameTriggerReady(5000, pylon.TimeoutHandling_ThrowException)
        cam.ExecuteSoftwareTrigger()
        cam.RetrieveResult(5000, pylon.TimeoutHandling_ThrowException).Release()
    triggered = frames / (time.perf_counter() - t0)
    cam.StopGrabbing()
    cam.Close()
    return free, triggered


def live_rate(frames: int) -> tuple[float, tuple]:
    import pyqtgraph as pg
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([])
    view = pg.ImageView()
    view.resize(800, 800)
    view.show()
    clipped = 0
    with PylonCamera(pixel_format="Mono8", trigger="free", flush_frames=0) as cam:
        shape = cam.frame_shape
        t0 = time.perf_counter()
        for _ in range(frames):
            image = cam.capture(timeout_s=5).image[0]
            clipped = int(np.count_nonzero(image >= 255))
            view.setImage(image.T, autoLevels=False, levels=(0, 255), autoHistogramRange=False)
            app.processEvents()
        rate = frames / (time.perf_counter() - t0)
    view.close()
    return rate, (shape, clipped)


def acquisition_rate(frames: int, *, fsync: bool = True) -> float:
    from acquisition.fakes import make_calibration

    from engine.acquisition.sequencer import AcquisitionOptions, Sequencer
    from engine.base.plan import Plan
    from engine.devices.null_projector import NullProjector
    from engine.sessions.writer import SessionWriter

    from dataclasses import replace

    from engine.base.frames import FrameFormat

    calibration = replace(make_calibration(cam_rc=(1040, 1024)),
                          camera_format=FrameFormat(1, (1040, 1024), "uint8"))
    fmt = calibration.projector_format
    frame = np.zeros(fmt.array_shape, fmt.dtype)
    with tempfile.TemporaryDirectory() as tmp:
        writer = SessionWriter.create(Path(tmp) / "s", Plan(frames - 1, {"kind": "bench"}),
                                      calibration, fsync=fsync)
        seq = Sequencer(writer, projector=NullProjector(fmt.array_shape, fmt.dtype),
                        camera=PylonCamera(pixel_format="Mono8", trigger="software"),
                        frame_for_step=lambda step: frame,
                        options=AcquisitionOptions(verify="none"))
        seq.setup()
        t0 = time.perf_counter()
        outcome = seq.run(stop_on_fault=True)
        rate = outcome.written / (time.perf_counter() - t0)
        seq.teardown()
    assert outcome.state == "done", outcome
    return rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; pylon emulation")
    free, triggered = raw_rates(args.frames)
    print(f"1. emulator 1024x1040 Mono8: free-running {free:.1f} frames/s, software-triggered "
          f"{triggered:.1f} frames/s")
    live, (shape, clipped) = live_rate(args.frames)
    print(f"2. live view {shape[2]}x{shape[1]} displayed at {live:.1f} frames/s "
          f"({live / free:.0%} of free-running; goal >= 30 frames/s; {clipped} clipped px "
          f"in the last frame)")
    # The emulator's own rate drifts by a few per cent between seconds: each round measures
    # it right before the acquisition it is the baseline of, and the median ratio is reported.
    ratios = []
    for k in range(args.rounds):
        if k:
            triggered = raw_rates(args.frames)[1]
        acq = acquisition_rate(args.frames)
        ratios.append(acq / triggered)
        print(f"3. round {k + 1}: acquisition {acq:.1f} steps/s, triggered {triggered:.1f} "
              f"frames/s just before: {acq / triggered:.1%}")
    print(f"3. acquisition at {np.median(ratios):.1%} of the triggered rate, median of "
          f"{len(ratios)} rounds (goal >= 95 %), frames fsync'd")
    acq = acquisition_rate(args.frames, fsync=False)
    print(f"   without fsync {acq:.1f} steps/s = {acq / triggered:.0%} of the last triggered rate")

if __name__ == "__main__":
    main()
