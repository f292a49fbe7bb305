"""README screenshots of the lab window, taken under Xvfb on the simulated bench.

    python scripts/screenshots.py [--out docs/images]

Starts an Xvfb server (the helper the device tests use), runs this script again inside it on
Qt's xcb platform, opens ``sacapp`` on the demo rig + soldier scene, runs a 16-trial
acquisition, refocuses, makes a matte, lights the scene through it, and saves PNGs of the
main window: ``sacapp-live.png``, ``sacapp-results.png``, ``sacapp-matte.png``.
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


def take(out: Path, trials: int) -> None:
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    app = QApplication([])
    from engine.lab.model import open_bench
    from sacapp.main_window import MainWindow

    with tempfile.TemporaryDirectory() as tmp:
        window = MainWindow(settings=QSettings(f"{tmp}/s.ini", QSettings.Format.IniFormat),
                            rig=open_bench("demo", "soldier"), session_root=f"{tmp}/sessions",
                            fsync=False)
        window.resize(1680, 1000)
        window.show()
        window.pattern_panel.trials.setValue(trials)
        pump(app, 0.5)
        window.start_acquisition()
        pump(app, until=lambda: window.model.acquisition is not None
             and window.model.acquisition.finished)
        pump(app, 0.5)
        window.acquire_panel.depth_slider.setValue(24)  # 12 mm: the soldier's arms
        pump(app, 0.3)
        window.grab().save(str(out / "sacapp-live.png"))
        window.tabs.setCurrentIndex(1)
        window.docks["Sessions"].raise_()
        pump(app, 0.3)
        window.grab().save(str(out / "sacapp-results.png"))
        window.matte_panel.lo.setValue(0.3)
        window.matte_panel.hi.setValue(0.6)
        window.light_with_matte()
        pump(app, until=lambda: window._lit is not None)
        window.docks["Projector"].raise_()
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
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.inside:
        take(args.out, args.trials)
        return
    import xvfb_screens

    if xvfb_screens.XVFB is None:
        sys.exit("screenshots need Xvfb")
    with xvfb_screens.xvfb_monitors([("DESK", 1920, 1080)], split=False) as (display, _):
        env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", QT_SCALE_FACTOR="1")
        done = subprocess.run([sys.executable, __file__, "--inside", "--out", str(args.out),
                               "--trials", str(args.trials)], env=env)
    sys.exit(done.returncode)


if __name__ == "__main__":
    main()
