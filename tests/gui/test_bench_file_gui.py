"""sacapp on a bench file of real device ports (a null projector, an OpenCV camera replaying
files) with a measured calibration; the last bench reopens on start."""

import json

import cv2
import numpy as np
import pytest
from PySide6.QtCore import QSettings


@pytest.fixture
def bench_file(tmp_path):
    from engine.calib.io import save_calibration
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    save_calibration(tmp_path / "calib.json", calibration_from_truth(build_rig(load_rig("demo"))))
    frame = np.random.default_rng(2).integers(0, 4096, (1152, 1152), dtype=np.uint16)
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"cam{i:04d}.png"), frame)
    doc = {"schema": "sac-bench", "schema_version": 1, "name": "replay bench", "rig": "demo",
           "calibration": "calib.json", "projector": {"adapter": "null"},
           "camera": {"adapter": "opencv", "source": "cam%04d.png"}}
    (tmp_path / "bench.json").write_text(json.dumps(doc))
    return tmp_path / "bench.json"


def test_a_bench_file_opens_in_the_lab_and_reopens_on_the_next_start(qtbot, tmp_path, bench_file):
    from sacapp.main_window import MainWindow

    def start(**kwargs):
        settings = QSettings(str(tmp_path / "sacapp.ini"), QSettings.Format.IniFormat)
        window = MainWindow(settings=settings, session_root=tmp_path / "sessions", fsync=False,
                            **kwargs)
        qtbot.addWidget(window)
        qtbot.waitUntil(lambda: window.model.bench_spec is not None, timeout=30000)
        return window

    window = start(bench_file=bench_file)
    assert window.model.truth() is None and window.model.calibration.rig_name == "demo"
    assert "replay bench" in window.bench_label.text()
    assert "calib.json" in window.bench_panel.calibration_label.text()
    window.close()
    again = start()  # no --bench: the last bench file
    assert again.model.bench_spec.name == "replay bench"
    assert again.model.calibration_path.endswith("calib.json")
