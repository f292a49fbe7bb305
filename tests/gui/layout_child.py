"""Run under Xvfb by test_layout.py: the lab window at its first-start size, after a short
acquisition, every tab shown in turn; then started again (restored layout). One JSON line per
record on stdout: each image pane's occupancy and every dock tab overlap.

argv[1] is a JSON job: workdir, trials.
"""

import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent)]


def pump(app, seconds=0.0, until=None, timeout_s=120.0):
    end = time.monotonic() + (timeout_s if until else seconds)
    while time.monotonic() < end and not (until and until()):
        app.processEvents()
        time.sleep(0.005)


def measure(app, window, label):
    from sacapp.layout import image_occupancy, tab_overlaps

    for index in range(window.tabs.count()):
        window.tabs.setCurrentIndex(index)
        pump(app, 0.3)
        for pane in window.image_panes():
            if pane.isVisible() and pane.has_image:
                print(json.dumps({"when": label, "tab": window.tabs.tabText(index),
                                  "pane": pane.objectName(), "size": pane.size().toTuple(),
                                  "occupancy": round(image_occupancy(pane), 3)}), flush=True)
    from sacapp.layout import cut_titles, show_page, text_cut, tick_label_overlaps

    # Every page of every dock and every tab: what is cut or overlaps where it is seen.
    readable = {"titles": [], "ticks": []}
    for index in range(window.tabs.count()):
        window.tabs.setCurrentIndex(index)
        for page in window.pages:
            show_page(window, page)
            pump(app, 0.2)
            for key, problems in (("titles", cut_titles(window)),
                                  ("ticks", tick_label_overlaps(window))):
                readable[key] += [p for p in problems if p not in readable[key]]
    window.tabs.setCurrentIndex(0)
    show_page(window, "Projector")
    pump(app, 0.2)
    message = window.message_label
    print(json.dumps({"when": label, **readable, "message": message.text(),
                      "message_cut": text_cut(message),
                      "convergence": window.acquire_panel.convergence.size().toTuple()}),
          flush=True)
    print(json.dumps({"when": label, "window": window.size().toTuple(),
                      "screen": window.screen().availableGeometry().size().toTuple(),
                      "overlaps": tab_overlaps(window)}), flush=True)


def shortcut_from_a_spin_box(app, window):
    """F6 (Snap) typed into a spin box on the X server: the shortcut fires there too."""
    from PySide6.QtCore import Qt
    from PySide6.QtTest import QTest

    window.tabs.setCurrentIndex(0)
    window.activateWindow()
    window.raise_()
    spin = window.pattern_panel.trials
    spin.setFocus()
    pump(app, 0.5)
    before = window.live_view.data
    QTest.keyClick(spin, Qt.Key.Key_F6)
    pump(app, until=lambda: window.tasks.busy == 0 and window.live_view.data is not before,
         timeout_s=20)
    print(json.dumps({"when": "shortcut", "active": app.activeWindow() is window,
                      "focus": type(app.focusWidget()).__name__,
                      "snapped": window.live_view.data is not before}), flush=True)


def main():
    job = json.loads(sys.argv[1])
    from PySide6.QtCore import QSettings
    from PySide6.QtWidgets import QApplication

    app = QApplication([])
    from lab.bench import demo_sim_bench
    from sacapp.main_window import MainWindow

    work = Path(job["workdir"])
    settings = QSettings(str(work / "sacapp.ini"), QSettings.Format.IniFormat)
    window = MainWindow(settings=settings, bench=demo_sim_bench(), session_root=work / "sessions",
                        fsync=False)
    window.show()
    window.pattern_panel.trials.setValue(job["trials"])
    pump(app, 0.5, until=window.is_idle)
    window.acquire_control.start()
    pump(app, until=lambda: window.model.acquisition is not None
         and window.model.acquisition.finished)
    pump(app, until=window.is_idle)
    window.acquire_panel.depth_spin.setValue(12.0)
    window.matte_control.light()
    pump(app, until=lambda: window.matte_control.lit is not None)
    # Live mode streams, so the focus bars have their 16 regions.
    window.live_mode_panel.start_button.setChecked(True)
    pump(app, until=lambda: len(window.live_mode_panel.bars.opts["height"]) > 0, timeout_s=30)
    # Stopped before measuring: the bars and the last frame stay drawn, and the pumps below
    # wait for the layout instead of rendering frames nobody measures.
    window.live_mode_panel.start_button.setChecked(False)
    # The longest line the run wrote (the session's timing), shown again where it is read.
    window.info(max((text for _, text in window.messages), key=len))
    measure(app, window, "first start")
    shortcut_from_a_spin_box(app, window)
    window.close()
    again = MainWindow(settings=QSettings(str(work / "sacapp.ini"), QSettings.Format.IniFormat),
                       bench=demo_sim_bench(), session_root=work / "sessions", fsync=False)
    again.show()
    pump(app, 1.0)
    print(json.dumps({"when": "restored", "window": again.size().toTuple(),
                      "overlaps": __import__("sacapp.layout").layout.tab_overlaps(again)}),
          flush=True)
    again.close()


if __name__ == "__main__":
    main()
