"""Live mode in the window: the camera streams, the frame is drawn with clipped pixels red, one
focus bar per mirror region, frames per second and clipping in the status line."""

import numpy as np


def test_live_mode_streams_measures_and_stops(qtbot, make_window):
    window = make_window()
    panel = window.live_mode_panel
    panel.frame.setCurrentText("flood")
    panel.start_button.setChecked(True)
    qtbot.waitUntil(lambda: "frames/s" in panel.status.text(), timeout=60000)
    qtbot.waitUntil(lambda: panel.image.has_image and panel.image.shown_image() is not None,
                    timeout=30000)
    heights = panel.bars.opts["height"]
    assert len(heights) == 16 and min(heights) > 0
    shown = panel.image.shown_image()
    assert shown.ndim == 3 and shown.shape[2] == 3  # grey with red clipped pixels
    window.acquire_control.start()  # refused while live: the devices are busy
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=30000)
    assert window.model.acquisition is None
    panel.start_button.setChecked(False)
    assert window.model.live is None and panel.status.text() == "not streaming"
    assert np.isfinite(heights).all()
