"""The calibration wizard drives the procedure step by step and shows per-device errors.

The real procedure takes ~30 s on the demo rig (its own tests measure it against the truth);
here a stand-in with the procedure's signature announces steps and returns the truth with
known per-device errors, so what the wizard shows can be checked number by number."""

import dataclasses
import numpy as np
import pytest

from engine.calib.io import load_calibration, save_calibration
from engine.lab.calibration import device_errors
from engine.sim.truth import calibration_from_truth
from gui.conftest import settle


def stand_in(steps):
    def calibrate(devices_at, layout, *, depths_mm, radiometry, progress):
        for message in steps:
            progress(message)
        cal = calibration_from_truth(devices_at.geometry)  # the stations' own rig
        errors = {d.name: {"mean_ref_px": 0.01 * (i + 1), "max_ref_px": 0.1 * (i + 1)}
                  for i, d in enumerate(cal.projectors + cal.cameras)}
        errors["parallax"] = {"focal_distance_mm": 1200.0, "residual_px": 0.02}
        return dataclasses.replace(cal, source="measured", errors=errors)
    return calibrate


def test_wizard_measures_shows_errors_uses_and_saves(make_window, qtbot, tmp_path):
    window = make_window()
    steps = ["screen at the vergence point: dark and flood captures, camera regions",
             "Gray code on projector P0, decoded in every camera",
             "checker board at the vergence point: the reference grid"]
    wizard = window.bench_control.open_wizard(procedure=stand_in(steps), depths_mm=(40.0,), radiometry=False)
    assert wizard.source.measure.isChecked()
    wizard.next()
    qtbot.waitUntil(lambda: wizard.procedure.isComplete(), timeout=20000)
    shown_steps = [wizard.procedure.steps.item(i).text()
                   for i in range(wizard.procedure.steps.count())]
    assert shown_steps == steps
    wizard.next()
    rows = device_errors(wizard.result, versus_truth=wizard.versus_truth)
    table = wizard.errors.table
    assert table.rowCount() == len(rows) == 32
    for i, (name, mean, worst, vs_truth) in enumerate(rows):
        assert table.item(i, 0).text() == name
        # the table prints three decimals: half of the last digit, by construction
        assert float(table.item(i, 1).text()) == pytest.approx(mean, abs=5e-4)
        assert float(table.item(i, 2).text()) == pytest.approx(worst, abs=5e-4)
        assert float(table.item(i, 3).text()) == pytest.approx(0.0, abs=1e-3)  # it is the truth
    assert "parallax: focal_distance_mm=1200" in wizard.errors.figures.text()
    wizard.next()  # finishing the errors page puts the calibration in use
    assert window.model.calibration is wizard.result
    assert window.model.calibration.source == "measured"
    wizard.save.path.setText(str(tmp_path / "measured.json"))
    assert wizard.save.validatePage()
    back = load_calibration(tmp_path / "measured.json", rig_name="demo")
    np.testing.assert_allclose(back.cameras[3].frame_from_ref, wizard.result.cameras[3].frame_from_ref)
    window.bench_control.use_truth()


def test_wizard_refuses_a_file_of_another_rig(make_window, qtbot, tmp_path):
    window = make_window()
    settle(qtbot, window)
    kept = window.model.calibration
    other = dataclasses.replace(kept, rig_name="paper")
    wizard = window.bench_control.open_wizard()
    wizard.source.path.setText(str(save_calibration(tmp_path / "paper.json", other)))
    assert wizard.source.file.isChecked() and not wizard.source.validatePage()
    assert "rig 'paper', not 'demo'" in wizard.error_label.text()
    assert window.messages[-1][0] == "error" and window.model.calibration is kept
    wizard.source.truth.setChecked(True)
    assert wizard.source.validatePage() and wizard.source.nextId() == 2
