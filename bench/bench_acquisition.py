"""Acquisition benchmarks: memory flat in the number of trials, throughput at the camera rate.

1. Peak traced memory (tracemalloc) of a 1000-trial acquisition over a 10-trial one, same
   small frames (240x320 camera, 256x384 projector), after an untraced warm-up (CPython's bounded free lists fill during the first
   thousand steps). Goal <= 1.2x.
2. Trials per second with a camera that takes 1/30 s per capture (it sleeps out the rest of its
   frame period), as a fraction of the camera rate, with the pipelined writer (frames written
   on the writer thread, fsync on) and, for comparison, with inline writing. Goal >= 95 %.

Uses the fake ports of the test suite (tests/acquisition/fakes.py): a projector that records
and a camera that returns the shown frame through a known transform, frame-id code included.

Run: /tmp/venv/bin/python bench/bench_acquisition.py [--frames-rc 720 960] [--trials 90]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from acquisition.fakes import FakeCamera, FakeProjector, make_calibration, pattern_frames  # noqa: E402

import numpy as np  # noqa: E402

from engine.base.plan import Plan  # noqa: E402
from engine.acquisition.sequencer import AcquisitionOptions, Sequencer  # noqa: E402
from engine.sessions.writer import SessionWriter  # noqa: E402


def acquire(folder, trials, calibration, *, period_s=0.0, pipelined=True, fsync=True,
            listeners=()):
    plan = Plan(trials, {"kind": "bench"})
    writer = SessionWriter.create(folder, plan, calibration, fsync=fsync)
    projector = FakeProjector(calibration, record=False)
    camera = FakeCamera(projector, calibration, seed=0, period_s=period_s)
    seq = Sequencer(writer, projector=projector, camera=camera,
                    frame_for_step=pattern_frames(0, shape_rc=calibration.projector_format.shape_rc,
                                                   calibration=calibration),
                    options=AcquisitionOptions(pipelined=pipelined), listeners=listeners)
    seq.setup()
    start = time.perf_counter()
    outcome = seq.run()
    elapsed = time.perf_counter() - start
    seq.teardown()
    assert outcome.state == "done", outcome
    return len(plan), elapsed


def median_period_s(folder) -> float:
    """Median interval between consecutive captures, from the journal's capture times: the
    loop's steady rate, without the stalls a shared machine's scheduler adds now and then."""
    import json

    times = [json.loads(line)["timestamp_s"]
             for line in (Path(folder) / "journal.jsonl").read_text().splitlines()]
    return float(np.median(np.diff(times)))


def traced_peak(folder, trials, calibration) -> int:
    tracemalloc.start()
    try:
        # a listener slower than the loop keeps the write queue full, so the 10-trial run
        # already reaches the pipeline's worst case and the ratio shows growth with N only
        acquire(folder, trials, calibration, fsync=False,
                listeners=[lambda event: time.sleep(0.001)])
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames-rc", type=int, nargs=2, default=(720, 960),
                        help="camera frame size for the throughput run")
    parser.add_argument("--trials", type=int, default=90)
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        small_cal = make_calibration(proj_rc=(256, 384), cam_rc=(240, 320))
        acquire(tmp / "warm", 1000, small_cal, fsync=False)
        # a short run's peak depends on thread timing lining up in its few steps: the highest
        # of five short runs
        small = max(traced_peak(tmp / f"m10_{k}", 10, small_cal) for k in range(5))
        large = traced_peak(tmp / "m1000", 1000, small_cal)
        print(f"peak memory, 1000 trials / 10 trials: {large / small:.3f} "
              f"({large / 1e3:.0f} kB / {small / 1e3:.0f} kB; goal <= 1.2)")

        rows, cols = args.frames_rc
        cal = make_calibration(proj_rc=(max(rows, 64), max(cols, 96)), cam_rc=(rows, cols))
        period = 1.0 / args.fps
        for pipelined in (True, False):
            # Three runs: the machine is shared, so report the best and the median run.
            fractions, steady = [], []
            for rep in range(args.repeats):
                folder = tmp / f"rate{pipelined}{rep}"
                steps, elapsed = acquire(folder, args.trials, cal, period_s=period,
                                         pipelined=pipelined)
                fractions.append(steps / elapsed / args.fps)
                steady.append(period / median_period_s(folder))
            fractions.sort()
            label = "pipelined writer" if pipelined else "inline writing  "
            print(f"{label}: trials/s over the {args.fps:g} frames/s camera rate: best "
                  f"{fractions[-1]:.3f}, median {fractions[len(fractions) // 2]:.3f} of "
                  f"{args.repeats} runs; steady (median interval) {np.median(steady):.3f} "
                  f"({rows}x{cols} uint16, fsync on; goal >= 0.95)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
