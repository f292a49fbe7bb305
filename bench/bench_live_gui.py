"""Live confocal video in the GUI (printed, no asserts): images drawn per second on the demo
rig from replayed frames, and what limits it.

    QT_QPA_PLATFORM=offscreen python bench/bench_live_gui.py [--seconds 8] [--rate-hz 100]

(``--rate-hz inf`` replays the trials without pause, as before the replay was paced.)

The Live confocal tab records one frame per pattern on the simulated bench (its renderer takes
~0.3 s a frame, far slower than a camera), then replays them continuously through the live
window; the worker makes an image whenever the GUI took the last one, and the 30 Hz redraw
draws at most one large image per tick (trials and images run on two worker threads). Printed: images drawn per second (the window's
confocal + SAP, margins filled), images made per second by the worker, and the time to make
one image (rectify the window's sums, estimator, combine) and one trial update; and the CPU
each thread used over the run (``/proc/self/task``): per trial on the trials thread, per
image made on the images thread, per image drawn on the GUI thread, the rest (OpenCV's pool,
Qt) per second. CPU time is the code's, wall time the load's: the quiet 2-core rate is
predicted from the CPU (printed), for a quiet machine to check.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from timing import cpu_model, load_average, thread_cpu_s  # noqa: E402  (bench/timing.py)

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


def main(seconds: float, rate_hz: float = 100.0) -> None:
    import numpy as np
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    from engine.devices.simulated import SimulatedBench
    from sacapp.main_window import REFRESH_HZ, MainWindow

    app = QApplication.instance() or QApplication([])
    rig = SimulatedBench("demo", "soldier")
    tmp = tempfile.mkdtemp()
    window = MainWindow(settings=QSettings(os.path.join(tmp, "s.ini"), QSettings.Format.IniFormat),
                        bench=rig, session_root=os.path.join(tmp, "sessions"), fsync=False)
    window.resize(1400, 900)
    window.show()
    window.pattern_panel.family.setCurrentText("permuted")
    window.pattern_panel.trials.setValue(16)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        app.processEvents()
    window.tabs.setCurrentWidget(window.live_confocal_tab)
    drawn = []
    video = window.live_confocal_tab.video
    original = video.show_image
    video.show_image = lambda image: (drawn.append(time.perf_counter()), original(image))
    window.live_confocal_tab.start_button.setChecked(True)
    live = window.model.live_confocal
    live.session.rate_hz = rate_hz   # the replay's pace (the trials thread reads it per trial)
    start = time.monotonic()
    while live.state != "live" and time.monotonic() - start < 120:
        app.processEvents()
        time.sleep(0.005)
    recorded_s = time.monotonic() - start
    while live.images_made < 2:
        app.processEvents()
    drawn.clear()
    made0, t0, trials0 = live.images_made, time.perf_counter(), live.session.trial
    cpu0, process0 = thread_cpu_s(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        app.processEvents()
        time.sleep(0.002)
    elapsed = time.perf_counter() - t0
    cpu1, process1 = thread_cpu_s(), time.process_time()
    made, ran = live.images_made - made0, live.session.trial - trials0
    used = {tid: cpu1[tid] - cpu0.get(tid, 0.0) for tid in cpu1}
    named = {"trials": live._thread.native_id, "images": live._drawer.native_id,
             "gui": threading.main_thread().native_id}
    per = {name: used.pop(tid, 0.0) for name, tid in named.items()}
    per["other"] = sum(used.values())
    trials = live.session.trial
    update_ms = 1e3 * live.session.update_s / max(1, trials)
    window.live_confocal_tab.start_button.setChecked(False)
    image_ms = _image_ms(live)   # alone, once the worker threads have stopped
    print(f"CPU: {cpu_model()}; {load_average()}")
    print(f"demo rig, 16 patterns, {live.session.estimator} estimator, window "
          f"{live.session.window} trials: recorded the patterns in "
          f"{recorded_s:.1f} s (simulator), then replayed")
    gaps = np.diff(drawn) * 1e3 if len(drawn) > 1 else np.array([np.nan])
    print(f"  replayed {ran / elapsed:.0f} trials/s (paced at {rate_hz:g} Hz); between drawn "
          f"images median {np.median(gaps):.1f} ms, 90th percentile {np.percentile(gaps, 90):.1f} ms "
          f"(the tick: {round(1000 / REFRESH_HZ)} ms)")
    print(f"  drawn {len(drawn) / elapsed:.1f} images/s (goal >= 30, issue 25), made {made / elapsed:.1f} "
          f"images/s; one image {image_ms:.0f} ms, one trial update {update_ms:.2f} ms")
    gui_ms = 1e3 * per["gui"] / max(1, len(drawn))
    image_cpu_ms = 1e3 * per["images"] / max(1, made)
    print(f"  CPU over {elapsed:.1f} s: trials thread {1e3 * per['trials'] / max(1, ran):.2f} ms "
          f"a trial ({ran} trials, {per['trials'] / elapsed:.2f} cores), images thread "
          f"{image_cpu_ms:.1f} ms an image made, GUI thread {gui_ms:.1f} ms an image drawn, "
          f"other threads (OpenCV's pool, Qt) {per['other'] / elapsed:.2f} cores; process "
          f"{(process1 - process0) / elapsed:.2f} cores")
    other_ms = 1e3 * per["other"] / max(1, made)   # OpenCV's pool works for the images' warps
    # two quiet cores: the images thread and its warps (pool) take one core's worth per image,
    # the GUI thread draws on the other (the trials thread, replaying without pause, takes
    # what is left and yields while an image wants the lock)
    predicted = 1e3 / max(image_cpu_ms + other_ms, gui_ms)
    trial_ms = 1e3 * per["trials"] / max(1, ran)
    cores = 30 * (image_cpu_ms + other_ms + gui_ms) / 1e3
    trials_cores = rate_hz * trial_ms / 1e3 if np.isfinite(rate_hz) else None
    print(f"  predicted on 2 quiet cores: {min(predicted, 1000 / round(1000 / REFRESH_HZ)):.0f} images/s drawn (the images "
          f"thread + pool {image_cpu_ms + other_ms:.1f} ms an image; the GUI thread "
          f"{gui_ms:.1f} ms; the {REFRESH_HZ:g} Hz tick draws at most {1000 / round(1000 / REFRESH_HZ):.1f} "
          "a second; goal >= 30): 30 images/s "
          f"need {cores:.2f} of the 2 cores' CPU, the trials "
          + (f"at {rate_hz:g}/s {trials_cores:.2f}" if trials_cores is not None else
             "unpaced whatever is left")
          + " (if the GIL lets the threads run side by side: the quiet run checks it)")
    print("  limits: each image rectifies the window's sums (2 warps x 16 views for the differential "
          "estimator, +1 per coaxial view; under the lock the trials share) and combines the views "
          "on its own thread; trials, images and the GUI "
          "thread drawing share the GIL and 2 cores (with the other processes on them)")
    window.close()


def _image_ms(live) -> float:
    from engine.live.images import live_images
    start = time.perf_counter()
    for _ in range(5):
        live_images(live.session.live, estimator=live.session.estimator)
    return (time.perf_counter() - start) / 5 * 1e3


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--rate-hz", type=float, default=100.0)
    args = parser.parse_args()
    main(args.seconds, args.rate_hz)
