"""On real devices the calibration wizard asks the operator to place the screen and the board
at each station, and the procedure waits until they are in place."""

import dataclasses
import json

import cv2
import numpy as np


def test_wizard_prompts_the_operator_at_each_station(qtbot, tmp_path, monkeypatch):
    from PySide6.QtCore import QSettings

    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth
    from sacapp.main_window import MainWindow

    frame = np.zeros((1152, 1152), np.uint16)
    for i in range(30):  # a dark camera: each frame's card unreadable, so taken 6 times
        cv2.imwrite(str(tmp_path / f"cam{i:04d}.png"), frame)
    (tmp_path / "bench.json").write_text(json.dumps({
        "schema": "sac-bench", "schema_version": 1, "name": "replay", "rig": "demo",
        "calibration": None, "projector": {"adapter": "null"},
        "camera": {"adapter": "opencv", "source": "cam%04d.png"}}))
    prompts = []
    monkeypatch.setattr("sacapp.calibration_wizard.QMessageBox.information",
                        lambda parent, title, text: prompts.append(text))
    truth = calibration_from_truth(build_rig(load_rig("demo")))
    seen = []

    def stand_in(devices_at, layout, *, depths_mm, radiometry, progress):
        for surface, depth in (("screen", 0.0), ("screen", 0.0), ("board", 0.0), ("screen", 40.0)):
            projector, camera = devices_at(surface, depth)
            projector.show(np.zeros(projector.frame_shape, np.uint8), frame_id=1)
            seen.append(camera.capture().image.shape)
        return dataclasses.replace(truth, source="measured")

    settings = QSettings(str(tmp_path / "s.ini"), QSettings.Format.IniFormat)
    window = MainWindow(settings=settings, session_root=tmp_path / "sessions", fsync=False,
                        bench_file=tmp_path / "bench.json")
    qtbot.addWidget(window)
    qtbot.waitUntil(lambda: window.model.bench_spec is not None, timeout=30000)
    assert window.model.calibration is None  # real devices, nothing measured yet
    wizard = window.open_wizard(procedure=stand_in, depths_mm=(40.0,), radiometry=False)
    wizard.next()
    qtbot.waitUntil(lambda: wizard.procedure.isComplete(), timeout=30000)
    assert prompts == [
        "Place the diffuse screen 0 mm in front of the vergence point, then press OK.",
        "Place the checker board 0 mm in front of the vergence point, then press OK.",
        "Place the diffuse screen 40 mm in front of the vergence point, then press OK."]
    assert seen == [(1, 1152, 1152)] * 4 and wizard.versus_truth is None
    wizard.next()
    assert wizard.errors.validatePage(), window.messages[-3:]
    assert window.model.calibration.source == "measured"
