"""README screenshots of the lab window, taken under Xvfb on the simulated bench.

    python scripts/screenshots.py [--out docs/images]

Starts an Xvfb server (the helper the device tests use) of 1600x1000 and one of 1280x800,
runs this script again inside each on Qt's xcb platform, opens ``sacapp`` at its first-start
size (what a new user sees) on the demo rig + soldier scene, runs a 16-trial acquisition,
refocuses, measures an ROI, makes a matte, lights the scene through it, and saves PNGs of the
main window: ``sacapp-live.png``, ``sacapp-results.png``, ``sacapp-matte.png`` (1600x1000)
and ``sacapp-1280x800.png``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "devices"))


def pump(app, seconds: float = 0.0, until=None, timeout_s: float = 120.0) -> None:
    end = time.monotonic() + (timeout_s if until else seconds)
    while time.monotonic() < end and not (until and until()):
        app.processEvents()
        time.sleep(0.005)


def take(out: Path, trials: int, small: bool) -> None:
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    app = QApplication([])
    from engine.lab.model import open_bench
    from sacapp.layout import show_page
    from sacapp.main_window import MainWindow

    with tempfile.TemporaryDirectory() as tmp:
        window = MainWindow(settings=QSettings(f"{tmp}/s.ini", QSettings.Format.IniFormat),
                            bench=open_bench("demo", "soldier"), session_root=f"{tmp}/sessions",
                            fsync=False)
        window.show()  # the first-start size: no saved geometry
        window.pattern_panel.trials.setValue(trials)
        pump(app, 0.5)
        window.acquire_control.start()
        pump(app, until=lambda: window.model.acquisition is not None
             and window.model.acquisition.finished)
        pump(app, until=window.is_idle)  # the last products drawn
        window.acquire_panel.depth_slider.setValue(24)  # 12 mm: the soldier's arms
        # refocused on a worker (0.1-0.2 s, seconds on a loaded machine): wait for it
        pump(app, until=window.is_idle)
        pump(app, 0.3)
        if small:
            window.grab().save(str(out / "sacapp-1280x800.png"))
            print(out / "sacapp-1280x800.png", window.width(), window.height())
            window.close()
            return
        window.grab().save(str(out / "sacapp-live.png"))
        window.tabs.setCurrentIndex(1)
        show_page(window, "Sessions")
        window.results_tab.roi_box.setChecked(True)
        window.results_tab.place_roi((100, 140), (60, 120))
        window.results_tab.line_box.setChecked(True)
        pump(app, 0.5)
        window.grab().save(str(out / "sacapp-results.png"))
        window.matte_panel.lo.setValue(0.3)
        window.matte_panel.hi.setValue(0.6)
        window.matte_control.light()
        pump(app, until=lambda: window.matte_control.lit is not None)
        show_page(window, "Projector")
        window.tabs.setCurrentIndex(0)
        pump(app, 0.5)
        window.grab().save(str(out / "sacapp-matte.png"))
        window.close()
    for name in ("sacapp-live.png", "sacapp-results.png", "sacapp-matte.png"):
        print(out / name)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    parser.add_argument("--trials", type=int, default=16)
    parser.add_argument("--inside", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--small", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.inside:
        take(args.out, args.trials, args.small)
        return
    import xvfb_screens

    if xvfb_screens.XVFB is None:
        sys.exit("screenshots need Xvfb")
    for (width, height), small in (((1600, 1000), False), ((1280, 800), True)):
        with xvfb_screens.xvfb_monitors([("DESK", width, height)], split=False) as (display, _):
            env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_SCALE_FACTOR="1")
            done = subprocess.run([sys.executable, __file__, "--inside", "--out", str(args.out),
                                   "--trials", str(args.trials)] + ["--small"] * small, env=env)
        if done.returncode:
            sys.exit(done.returncode)


if __name__ == "__main__":
    main()
