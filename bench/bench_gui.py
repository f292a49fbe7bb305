"""GUI figures (printed, no asserts): the live view's displayed rate for 3072x2048 uint16
frames, and the GUI thread's stalls during a 64-trial acquisition on the simulated bench,
in several runs, alone and with a second process keeping one core busy.

    QT_QPA_PLATFORM=offscreen python bench/bench_gui.py [--frames 60] [--trials 64] [--runs 3]

Live view: frames go through ``engine.lab.live.live_frame`` (strided to <= 1024 px a side,
drawn at the frame's size) into an image pane with auto levels per frame and are repainted
synchronously; the baseline is the same frames drawn at full size.

Stall: a 2 ms timer on the GUI thread records every gap between its ticks while the
acquisition runs (live view, rectified grid, products, progress all updating). The runs use
the lab's simulated bench, whose camera renders in a child process; a last run per case
renders on the acquisition's thread instead (the former path), as the baseline of the ratio. Each gap is
split with the thread's scheduler statistics (``/proc/thread-self/schedstat``): the GUI
thread's own CPU time (our drawing code), its time waiting on the run queue (other processes
had the cores: machine load) and the rest, asleep (waiting for the GIL held by the
acquisition's threads, or for the timer). That split is what explains why two machines give
different stalls: the same code stalls longer where the run queue is long.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
SCHEDSTAT = "/proc/thread-self/schedstat"


def machine() -> str:
    """CPU model, cores, clock, load: what the figures depend on."""
    model, mhz = platform.processor() or "unknown CPU", ""
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
        model = next(l.split(":", 1)[1].strip() for l in info.splitlines()
                     if l.startswith("model name"))
        clocks = [float(l.split(":", 1)[1]) for l in info.splitlines() if l.startswith("cpu MHz")]
        mhz = f", {np.mean(clocks):.0f} MHz" if clocks else ""
    except (OSError, StopIteration):
        pass
    load = os.getloadavg()
    return (f"{model}, {os.cpu_count()} logical CPUs{mhz}; load average {load[0]:.1f} / "
            f"{load[1]:.1f} / {load[2]:.1f} (1/5/15 min); Python {platform.python_version()}")


def sched() -> tuple[float, float]:
    """(on-CPU s, waiting-on-run-queue s) of the calling thread (zeros where unavailable)."""
    try:
        with open(SCHEDSTAT) as f:
            cpu_ns, wait_ns, _ = f.read().split()
        return int(cpu_ns) * 1e-9, int(wait_ns) * 1e-9
    except OSError:
        return 0.0, 0.0


def live_rate(app, frames, *, reduce: bool) -> float:
    from engine.lab.live import live_frame
    from sacapp import imaging

    view = imaging.make_view("bench", "bench")
    view.resize(1200, 800)
    view.show()
    app.processEvents()
    t0 = time.perf_counter()
    for frame in frames:
        imaging.show(view, live_frame(frame) if reduce else frame[0])
        view.repaint()
        app.processEvents()
    rate = len(frames) / (time.perf_counter() - t0)
    view.close()
    return rate


def stall_during(app, done) -> np.ndarray:
    """Every gap of a 2 ms GUI-thread timer while the event loop runs until ``done()``:
    (n, 3) rows (wall s, on-CPU s, run-queue wait s)."""
    from PySide6.QtCore import QTimer

    rows, last = [], [None]

    def tick():
        now = (time.monotonic(), *sched())
        if last[0] is not None:
            rows.append([a - b for a, b in zip(now, last[0])])
        last[0] = now

    timer = QTimer(interval=2)
    timer.timeout.connect(tick)
    timer.start()
    while not done():
        app.processEvents()
        time.sleep(0.001)
    timer.stop()
    return np.array(rows).reshape(-1, 3)


def after(seconds: float):
    end = time.monotonic() + seconds
    return lambda: time.monotonic() >= end


def describe(gaps: np.ndarray) -> str:
    wall, cpu, queue = gaps.T * 1e3
    asleep = np.maximum(wall - cpu - queue, 0)
    worst = np.argsort(wall)[::-1][:3]
    parts = ", ".join(f"{wall[i]:.0f} ms = {cpu[i]:.0f} GUI work + {queue[i]:.0f} run queue "
                      f"+ {asleep[i]:.0f} asleep" for i in worst)
    p50, p90, p99 = np.percentile(wall, [50, 90, 99])
    return (f"longest {wall.max():.1f} ms; median {p50:.1f}, 90th {p90:.1f}, 99th {p99:.1f} ms; "
            f"{int((wall > 0.03e3).sum())} over 30 ms, {int((wall > 0.05e3).sum())} over 50 ms "
            f"of {wall.size} gaps\n      worst: {parts}\n      totals: GUI work "
            f"{cpu.sum() / 1e3:.1f} s, run-queue wait {queue.sum() / 1e3:.1f} s, "
            f"asleep {asleep.sum() / 1e3:.1f} s")


def acquisition_run(app, trials: int, tmp: str, k: int, *,
                    in_process: bool = False) -> tuple[np.ndarray, str]:
    """One acquisition in a fresh window on the lab's bench (camera rendered in a child
    process, as ``sacapp`` does), or with ``in_process`` on the same bench rendered on the
    acquisition's thread (the former path: the baseline)."""
    from PySide6.QtCore import QSettings

    from engine.devices.simulated import SimulatedBench
    from lab_bench import demo_bench
    from sacapp.main_window import MainWindow

    bench = SimulatedBench(renderer=demo_bench().renderer) if in_process else demo_bench()
    window = MainWindow(settings=QSettings(f"{tmp}/b{k}.ini", QSettings.Format.IniFormat),
                        bench=bench, session_root=f"{tmp}/s{k}", fsync=False)
    window.resize(1600, 1000)
    window.show()
    window.pattern_panel.trials.setValue(trials)
    stall_during(app, after(1.0))  # first layout and paint
    t0 = time.monotonic()
    window.acquire_control.start()
    tail = []

    def finished() -> bool:  # then 0.5 s more, while the last products are drawn
        acq = window.model.acquisition
        if acq is not None and acq.finished and not tail:
            tail.append(after(0.5))
        return bool(tail) and tail[0]() and window.tasks.busy == 0

    gaps = stall_during(app, finished)
    acq = window.model.acquisition
    took = time.monotonic() - t0
    window.close()
    return gaps, f"{acq.state}, {took:.1f} s, {acq.total / took:.1f} steps/s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--trials", type=int, default=64)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    from PySide6.QtWidgets import QApplication

    print(machine())
    app = QApplication([])
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 4096, (1, 2048, 3072), dtype=np.uint16) for _ in range(4)]
    frames = [frames[i % 4] for i in range(args.frames)]
    live_rate(app, frames[:5], reduce=True)  # warm-up
    reduced = live_rate(app, frames, reduce=True)
    full = live_rate(app, frames, reduce=False)
    print(f"live view 3072x2048 uint16: {reduced:.1f} fps displayed (goal >= 30); "
          f"full-size baseline {full:.1f} fps; ratio {reduced / full:.2f}x")

    idle = stall_during(app, after(2.0))
    print(f"idle event loop: {describe(idle)}")
    with tempfile.TemporaryDirectory() as tmp:
        for loaded in (False, True):
            loader = None
            if loaded:  # a second process keeping one core busy
                loader = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            try:
                longest = []
                for k in range(args.runs + 1):
                    baseline = k == args.runs  # last: the same run rendering in-process
                    gaps, what = acquisition_run(app, args.trials, tmp, k + 10 * loaded,
                                                 in_process=baseline)
                    longest.append(gaps[:, 0].max())
                    name = "baseline, camera rendered in-process" if baseline else f"run {k + 1}"
                    print(f"{args.trials}-trial acquisition, {name}"
                          f"{' with one core loaded' if loaded else ''} ({what}; load "
                          f"{os.getloadavg()[0]:.1f}): {describe(gaps)}", flush=True)
                print(f"  longest stall, median of the runs / baseline: "
                      f"{np.median(longest[:-1]) * 1e3:.1f} / {longest[-1] * 1e3:.1f} ms = "
                      f"{np.median(longest[:-1]) / longest[-1]:.2f}x", flush=True)
            finally:
                if loader is not None:
                    loader.kill()
                    loader.wait()


if __name__ == "__main__":
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    main()
