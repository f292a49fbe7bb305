"""README screenshots of live mode and the devices dialog (Qt offscreen, the simulated bench
and pylon's camera emulation).

    PYTHONPATH=. python scripts/screenshots_bench.py [--out docs/images]

Writes ``sacapp-live-mode.png`` (the Live mode page streaming the focus target on the demo
rig's soldier scene, clipped pixels red, a focus bar per mirror) and ``sacapp-devices.png``
(the devices dialog after testing an emulated Basler camera with a null projector: the
figures printed beside the frame it captured).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
os.environ.setdefault("PYLON_CAMEMU", "1")
ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from screenshots import pump  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"))
    out = Path(ap.parse_args().out)
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    app = QApplication([])
    from engine.lab.model import open_bench
    from sacapp.main_window import MainWindow

    with tempfile.TemporaryDirectory() as tmp:
        window = MainWindow(settings=QSettings(f"{tmp}/s.ini", QSettings.Format.IniFormat),
                            bench=open_bench("demo", "soldier"), session_root=f"{tmp}/sessions",
                            fsync=False)
        window.resize(1600, 1000)
        window.show()
        from sacapp.layout import show_page

        show_page(window, "Live mode")
        dock = window.pages["Live mode"][0]  # a page of the Output dock, floated for the shot
        dock.setFloating(True)
        dock.resize(620, 900)
        panel = window.live_mode_panel
        panel.frame.setCurrentText("flood")
        panel.start_button.setChecked(True)
        pump(app, until=lambda: "frames/s" in panel.status.text())
        panel.exposure.setValue(0.12)  # over-exposed on purpose: the clipped pixels show red
        pump(app, until=lambda: "exposure 0.12" in panel.status.text())
        pump(app, 1.0)
        dock.grab().save(str(out / "sacapp-live-mode.png"))
        print(out / "sacapp-live-mode.png", panel.status.text())
        panel.start_button.setChecked(False)
        dialog = window.bench_control.open_devices_dialog()
        dialog.projector.setCurrentText("null")
        dialog.pixel_format.setCurrentText("Mono12")
        dialog.exposure.setValue(0.01)
        dialog.resize(900, 800)  # the printed figures beside the captured frame
        dialog.test()
        pump(app, until=lambda: dialog.test_button.isEnabled())
        pump(app, 0.3)
        dialog.grab().save(str(out / "sacapp-devices.png"))
        print(out / "sacapp-devices.png")
        dialog.close()
        window.close()
    time.sleep(0.1)


if __name__ == "__main__":
    main()
