"""The designed family in the Patterns dock: designed for the open bench's calibration on a
worker, its prediction shown beside the pattern figures, bad budgets refused in the dock."""

import json

from gui.conftest import settle


def test_designed_family_shows_its_prediction_beside_the_figures(make_window, qtbot):
    window = make_window()
    panel = window.pattern_panel
    assert not panel.design_lo_mm.isEnabled()
    panel.family.setCurrentText("designed")
    assert panel.design_lo_mm.isEnabled()
    panel.trials.setValue(12)
    panel.design_lo_mm.setValue(-30.0)
    panel.design_hi_mm.setValue(30.0)
    settle(qtbot, window, timeout_ms=30000)
    text = panel.metrics_text()
    assert "predicted same-colour share" in text and "same, pseudo-random" in text, text
    settings = window.model.settings
    assert settings.family == "designed" and settings.design
    design = json.loads(settings.design)["design"]
    assert design["depth_range_mm"] == [-30.0, 30.0] and design["rig"] == "demo"
    # the predicted residual sd at the range's ends: 0.10-0.13 against pseudo-random's
    # 0.21 on this rig at 12 trials (ratio <= 0.62 seen; 1.5x margin)
    assert design["predicted_sd"] < 0.92 * design["pseudo_random_sd"]
    panel.trials.setValue(10)  # no Hadamard order divides 10
    settle(qtbot, window, timeout_ms=30000)
    assert "multiple of a Hadamard order" in panel.metrics_text()
