"""What a new user sees first (offscreen): every empty pane says what will appear there and
how, the camera's exposure before streaming, the live buttons say what they do next, and the
confocal image builds up on the Live tab too."""

import numpy as np

from gui.conftest import acquire_small
from sacapp.imaging import ImagePane


def test_empty_panes_say_what_comes_and_the_confocal_shows_on_the_live_tab(make_window, qtbot,
                                                                           demo_sim_bench):
    window = make_window()
    empty = [p for p in window.findChildren(ImagePane) if not p.has_image]
    assert len(empty) >= 10  # a first start: the window is mostly empty panes
    silent = [p.objectName() for p in empty if p.hint.isHidden() or len(p.hint.text()) < 20]
    assert not silent, silent
    # the exposure the camera has, before streaming (it read the field's minimum, 0.0001 s)
    panel = window.live_mode_panel
    assert panel.exposure.value() == demo_sim_bench.camera.exposure_s > 0.0001
    panel.start_button.setChecked(True)
    assert panel.start_button.text() == "Stop live"
    qtbot.waitUntil(lambda: panel.image.has_image, timeout=20000)
    assert panel.image.hint.isHidden()
    panel.start_button.setChecked(False)
    assert panel.start_button.text() == "Start live"
    acquire_small(qtbot, window, trials=2)
    qtbot.waitUntil(lambda: window.live_tab.confocal.has_image, timeout=20000)
    pane = window.live_tab.confocal
    name = pane.title.text()
    assert "+ SAP" in name and pane.hint.isHidden()
    np.testing.assert_array_equal(pane.data, window.results_control.current()[name])


def test_the_window_says_when_it_is_idle(make_window, qtbot):
    """The public idle state tests wait for (not the window's private queues): a snap makes
    it busy, then ``idle_changed(True)`` once the frame is drawn."""
    window = make_window()
    qtbot.waitUntil(window.is_idle, timeout=20000)
    with qtbot.waitSignal(window.idle_changed, check_params_cb=lambda idle: idle, timeout=20000):
        window.acquire_control.snap()
        assert not window.is_idle()
    assert window.is_idle() and window.live_view.has_image
