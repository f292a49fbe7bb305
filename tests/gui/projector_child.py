"""Run under Xvfb by test_projector_window.py: the GUI opens the projector window on a named
screen and runs an acquisition; every frame the sequencer sends is compared with a screenshot
of that screen. One JSON line per record on stdout.

argv[1] is a JSON job: display, rects {name: [x, y, w, h]}, screens to try in order, trials,
workdir.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent / "devices"), str(HERE.parent)]
from xvfb_screens import grab  # noqa: E402


def out(record):
    print(json.dumps(record), flush=True)


class Grabbing:
    """Wraps the GUI's fullscreen projector: after each presented frame, screenshot its screen."""

    def __init__(self, projector, display, rect):
        self.projector, self.display, self.rect = projector, display, rect
        self.frame_shape, self.frame_dtype = projector.frame_shape, projector.frame_dtype

    def show(self, frame, *, frame_id):
        presented = self.projector.show(frame, frame_id=frame_id)
        want = np.repeat(frame[0][..., None], 3, axis=2)
        for attempt in range(1, 4):  # the server may lag behind the presentation a moment
            shot = grab(self.display, self.rect)
            bad = int(np.any(shot != want, axis=-1).sum())
            if bad == 0:
                break
            time.sleep(0.1)
        out({"frame_id": frame_id, "mismatched_px": bad, "attempts": attempt,
             "lit_px": int((frame[0] > 0).sum()), "presented_s": presented.timestamp_s})
        return presented


def main():
    job = json.loads(sys.argv[1])
    from PySide6.QtCore import QSettings, QTimer
    from PySide6.QtWidgets import QApplication

    app = QApplication([])
    from engine.lab.model import open_bench
    from sacapp.main_window import MainWindow

    work = Path(job["workdir"])
    window = MainWindow(settings=QSettings(str(work / "sacapp.ini"), QSettings.Format.IniFormat),
                        bench=open_bench("demo", "soldier"), session_root=work / "sessions",
                        fsync=False)
    window.show()
    window.projector_control.refresh_screens()
    out({"screens": window.projector_control.screens})
    for name in job["screens"]:
        ok = window.projector_control.open_window(name)
        out({"screen": name, "opened": ok, "message": window.messages[-1][1]})
    projector = window.projector_control.projector
    out({"backend": projector.backend_used, "window_screen": projector._window.screen().name(),
         "fullscreen": bool(projector._window.windowStates().value & 4)})
    window.model.mirror = Grabbing(projector, job["display"], job["rects"][job["screens"][-1]])
    window.pattern_panel.trials.setValue(job["trials"])
    assert window.acquire_control.start()

    def poll():
        acq = window.model.acquisition
        if acq is not None and acq.finished:
            window.model.mirror = projector
            out({"state": acq.state, "message": acq.message, "steps": acq.total})
            window.close()
            app.quit()

    timer = QTimer(interval=50)
    timer.timeout.connect(poll)
    timer.start()
    QTimer.singleShot(90000, app.quit)
    app.exec()


if __name__ == "__main__":
    main()
