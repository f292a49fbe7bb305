"""sacapp on a bench file of real device ports (a null projector, an OpenCV camera replaying
files) with a measured calibration; the last bench reopens on start."""

import json

import cv2
import numpy as np
import pytest
from PySide6.QtCore import QSettings


def write_bench(folder, *, frames: int = 3, **fields):
    """A bench of a null projector and an OpenCV camera replaying ``frames`` noise frames: a
    camera that does not see the projector (nor its frame-id card), like pylon's emulator."""
    frame = np.random.default_rng(2).integers(0, 4096, (1152, 1152), dtype=np.uint16)
    for i in range(frames):
        cv2.imwrite(str(folder / f"cam{i:04d}.png"), frame)
    doc = {"schema": "sac-bench", "schema_version": 1, "name": "replay bench", "rig": "demo",
           "calibration": "calib.json", "projector": {"adapter": "null"},
           "camera": {"adapter": "opencv", "source": "cam%04d.png"}, **fields}
    (folder / "bench.json").write_text(json.dumps(doc))
    return folder / "bench.json"


@pytest.fixture
def bench_file(tmp_path):
    from engine.calib.io import save_calibration
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    save_calibration(tmp_path / "calib.json", calibration_from_truth(build_rig(load_rig("demo"))))
    return write_bench(tmp_path)


def open_window(qtbot, tmp_path, **kwargs):
    from sacapp.main_window import MainWindow

    settings = QSettings(str(tmp_path / "sacapp.ini"), QSettings.Format.IniFormat)
    window = MainWindow(settings=settings, session_root=tmp_path / "sessions", fsync=False,
                        **kwargs)
    qtbot.addWidget(window)
    qtbot.waitUntil(lambda: window.model.bench_spec is not None, timeout=30000)
    return window


def test_a_bench_file_opens_in_the_lab_and_reopens_on_the_next_start(qtbot, tmp_path, bench_file):
    def start(**kwargs):
        return open_window(qtbot, tmp_path, **kwargs)

    window = start(bench_file=bench_file)
    assert window.model.truth() is None and window.model.calibration.rig_name == "demo"
    assert "replay bench" in window.bench_label.text()
    assert "calib.json" in window.bench_panel.calibration_label.text()
    window.close()
    again = start()  # no --bench: the last bench file
    assert again.model.bench_spec.name == "replay bench"
    assert again.model.calibration_path.endswith("calib.json")


def test_the_capture_check_comes_from_the_bench_file_and_the_acquisition_dock(qtbot, tmp_path,
                                                                              bench_file):
    """A camera that does not see the frame-id card: checked by the card (auto) the run pauses
    at step 0 (every attempt reads no code); the bench file's "verify": "brightness", shown in
    the dock, lets it finish; the dock's choice goes to the next run."""
    from gui.conftest import wait_done

    write_bench(tmp_path, frames=12, verify="brightness")
    window = open_window(qtbot, tmp_path, bench_file=bench_file)
    assert window.acquire_panel.verify.currentText() == "brightness"
    window.pattern_panel.trials.setValue(2)
    qtbot.waitUntil(lambda: window.model.settings.trials == 2 and window.tasks.busy == 0,
                    timeout=10000)
    window.acquire_control.start()
    acq = wait_done(qtbot, window)
    assert acq.state == "done" and acq.sequencer.options.verify == "brightness", acq.message
    window.acquire_panel.verify.setCurrentText("frame-id")
    assert window.model.verify == "frame-id"
    window.acquire_control.start()
    qtbot.waitUntil(lambda: window.model.acquisition is not acq
                    and window.model.acquisition.state == "paused", timeout=30000)
    paused = window.model.acquisition
    assert paused.lab_progress().done == 0 and "frame-id" in paused.message, paused.message
    window.acquire_control.stop()
    qtbot.waitUntil(lambda: paused.finished, timeout=10000)


def test_start_before_a_calibration_says_what_is_missing(qtbot, tmp_path):
    """Real devices, no calibration yet: Start says to calibrate or load one (it said "open the
    bench first" with the bench open)."""
    bench = write_bench(tmp_path)
    doc = json.loads(bench.read_text())
    doc["calibration"] = None
    bench.write_text(json.dumps(doc))
    window = open_window(qtbot, tmp_path, bench_file=bench)
    assert window.model.calibration is None
    window.acquire_control.start()
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)
    level, text = window.messages[-1]
    assert level == "error" and "open the bench" not in text
    assert "calibration wizard" in text and "load a calibration file" in text
