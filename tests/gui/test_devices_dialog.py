"""The devices dialog lists the cameras pylon finds (its emulation) and the OpenCV indices
that give a frame, tests the chosen pair (showing the frame the camera captured) and saves a
bench file the lab then opens."""

import os

import numpy as np
import pytest

os.environ.setdefault("PYLON_CAMEMU", "2")
pytest.importorskip("pypylon", reason="pypylon not installed ('sac-confocal[pylon]')")


def test_devices_dialog_tests_and_saves_a_bench(qtbot, make_window, tmp_path, monkeypatch):
    from engine.bench.schema import load_bench

    from engine.devices.pylon_camera import PylonCamera

    captured = []
    capture = PylonCamera.capture

    def spy(self, **kw):  # what the camera delivered, to compare with what the dialog shows
        frame = capture(self, **kw)
        captured.append(np.array(frame.image))
        return frame

    monkeypatch.setattr(PylonCamera, "capture", spy)
    probed = [{"index": 0, "ok": True, "shape": (480, 640, 3), "dtype": "uint8"},
              {"index": 1, "ok": False, "problem": "opens but gives no frame"}]
    monkeypatch.setattr("sacapp.devices_dialog.probe_opencv_cameras", lambda: probed)
    window = make_window()
    dialog = window.bench_control.open_devices_dialog()
    dialog.camera.setCurrentText("opencv")  # only the index that gave a frame is offered
    qtbot.waitUntil(lambda: "OpenCV cameras:" in dialog.output.toPlainText(), timeout=10000)
    assert [dialog.device.itemText(i) for i in range(dialog.device.count())] == ["0"]
    assert "1: opens but gives no frame" in dialog.output.toPlainText()
    dialog.camera.setCurrentText("pylon")
    serials = [dialog.device.itemText(i) for i in range(dialog.device.count())]
    assert "0815-0000" in serials
    dialog.projector.setCurrentText("null")
    dialog.pixel_format.setCurrentText("Mono12")
    dialog.exposure.setValue(0.002)
    dialog.test()
    qtbot.waitUntil(lambda: dialog.test_button.isEnabled(), timeout=60000)
    text = dialog.output.toPlainText()
    assert "camera frames: 1152x1152 px (cols x rows), uint16, 12 bits" in text
    assert "exposure_s 0.002" in text
    # the emulator looks at its test image, not at a projector: the card is never seen
    assert "PROBLEM: card" in text
    # the frame shown is the camera's last capture, as delivered (the levels only map it)
    assert len(captured) > 1 and captured[-1].shape == (1, 1152, 1152)
    np.testing.assert_array_equal(dialog.frame_pane.data, captured[-1][0])
    np.testing.assert_array_equal(dialog.frame_pane.imageItem.image, captured[-1][0])
    assert dialog.frame_pane.imageItem.isVisible() and captured[-1].std() > 0
    path = tmp_path / "lab.json"
    monkeypatch.setattr("sacapp.devices_dialog.QFileDialog.getSaveFileName",
                        lambda *a, **k: (str(path), ""))
    dialog.response.setText("2.2")
    # the emulator never shows the card: checked by it, every run would pause at step 0
    assert dialog.verify.currentText() == "brightness" and "Check captures set to" in text
    dialog.save()
    spec = load_bench(path)
    assert spec.camera.adapter == "pylon" and spec.camera.settings["pixel_format"] == "Mono12"
    assert spec.projector.settings["response"] == {"gamma": 2.2}
    # named by its file, as `sac bench new lab.json` names it (it was "bench" whatever the file)
    assert spec.name == "lab" and spec.verify == "brightness"
    qtbot.waitUntil(lambda: window.model.bench_spec is not None, timeout=30000)
    assert window.model.bench_spec.camera.settings["exposure_s"] == 0.002
    assert window.acquire_panel.verify.currentText() == "brightness" == window.model.verify
