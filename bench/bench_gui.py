"""GUI figures (printed, no asserts): the live view's displayed rate for 3072x2048 uint16
frames, and the longest GUI-thread stall during a 64-trial acquisition on the simulated bench.

    QT_QPA_PLATFORM=offscreen python bench/bench_gui.py [--frames 60] [--trials 64]

Live view: frames go through ``engine.lab.live.display_frame`` (strided to <= 2048 px a side)
into the pyqtgraph view with fixed levels and are repainted synchronously; the baseline is
the same frames drawn at full size. Stall: a 2 ms timer on the GUI thread ticks a
``GapMeter`` while the acquisition runs (live view, rectified grid, products, progress all
updating); the baseline is the same timer over an idle event loop.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


def live_rate(app, frames, *, reduce: bool) -> float:
    from engine.lab.live import display_frame
    from sacapp import imaging

    view = imaging.make_view("bench")
    view.resize(1200, 800)
    view.show()
    imaging.set_levels(view, (0, 4095))
    app.processEvents()
    t0 = time.perf_counter()
    for frame in frames:
        imaging.show(view, display_frame(frame) if reduce else frame[0])
        view.repaint()
        app.processEvents()
    rate = len(frames) / (time.perf_counter() - t0)
    view.close()
    return rate


def stall_during(app, done) -> tuple[float, np.ndarray]:
    """Longest gap of a 2 ms GUI-thread timer while the event loop runs until ``done()``, and
    every gap (s)."""
    from PySide6.QtCore import QTimer

    from engine.lab.live import GapMeter

    meter, gaps, last = GapMeter(), [], [None]

    def tick():
        now = time.monotonic()
        if last[0] is not None:
            gaps.append(now - last[0])
        last[0] = now
        meter.tick()

    timer = QTimer(interval=2)
    timer.timeout.connect(tick)
    timer.start()
    while not done():
        app.processEvents()
        time.sleep(0.001)
    timer.stop()
    return meter.longest_s, np.array(gaps)


def after(seconds: float):
    end = time.monotonic() + seconds
    return lambda: time.monotonic() >= end


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--trials", type=int, default=64)
    args = parser.parse_args()
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    app = QApplication([])
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 4096, (1, 2048, 3072), dtype=np.uint16) for _ in range(4)]
    frames = [frames[i % 4] for i in range(args.frames)]
    live_rate(app, frames[:5], reduce=True)  # warm-up
    reduced = live_rate(app, frames, reduce=True)
    full = live_rate(app, frames, reduce=False)
    print(f"live view 3072x2048 uint16: {reduced:.1f} fps displayed (goal >= 30); "
          f"full-size baseline {full:.1f} fps; ratio {reduced / full:.2f}x")

    from engine.lab.model import open_bench
    from sacapp.main_window import MainWindow

    with tempfile.TemporaryDirectory() as tmp:
        window = MainWindow(settings=QSettings(f"{tmp}/b.ini", QSettings.Format.IniFormat),
                            rig=open_bench("demo", "soldier"), session_root=f"{tmp}/s",
                            fsync=False)
        window.resize(1600, 1000)
        window.show()
        window.pattern_panel.trials.setValue(args.trials)
        stall_during(app, after(1.0))  # first layout and paint
        idle, _ = stall_during(app, after(2.0))
        t0 = time.monotonic()
        window.start_acquisition()
        tail = []

        def finished() -> bool:  # then 0.3 s more, while the last products are drawn
            acq = window.model.acquisition
            if acq is not None and acq.finished and not tail:
                tail.append(after(0.3))
            return bool(tail) and tail[0]()

        busy, gaps = stall_during(app, finished)
        acq = window.model.acquisition
        took = time.monotonic() - t0
        print(f"{args.trials}-trial acquisition ({acq.state}, {took:.1f} s, "
              f"{acq.total / took:.1f} steps/s): longest GUI-thread stall {busy * 1e3:.1f} ms "
              f"(goal <= 50); idle baseline {idle * 1e3:.1f} ms; ratio {busy / idle:.1f}x")
        print(f"  gaps of a 2 ms timer: {gaps.size}, 99th percentile "
              f"{np.percentile(gaps, 99) * 1e3:.1f} ms, {int((gaps > 0.05).sum())} over 50 ms, "
              f"{int((gaps > 0.02).sum())} over 20 ms; CPUs {os.cpu_count()}, load "
              f"{os.getloadavg()[0]:.1f} (other processes share them)")
        window.close()


if __name__ == "__main__":
    main()
