"""The devices dialog lists the cameras pylon finds (its emulation), tests the chosen pair and
saves a bench file the lab then opens."""

import os

import pytest

os.environ.setdefault("PYLON_CAMEMU", "2")
pytest.importorskip("pypylon", reason="pypylon not installed ('sac[pylon]')")


def test_devices_dialog_tests_and_saves_a_bench(qtbot, make_window, tmp_path, monkeypatch):
    from engine.bench.schema import load_bench

    window = make_window()
    dialog = window.open_devices_dialog()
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
    path = tmp_path / "lab.json"
    monkeypatch.setattr("sacapp.devices_dialog.QFileDialog.getSaveFileName",
                        lambda *a, **k: (str(path), ""))
    dialog.save()
    spec = load_bench(path)
    assert spec.camera.adapter == "pylon" and spec.camera.settings["pixel_format"] == "Mono12"
    qtbot.waitUntil(lambda: window.model.bench_spec is not None, timeout=30000)
    assert window.model.bench_spec.camera.settings["exposure_s"] == 0.002
