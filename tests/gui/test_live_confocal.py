"""The Live confocal tab: video of the window's confocal + SAP, re-aimed by the depth slider."""

import json

import numpy as np
from PySide6.QtCore import Qt

from engine.demo.figures import ncc
from engine.geometry.plane_induced import FocalPlane
from engine.pipeline.products import filled
from engine.sim.truth import ground_truth
from gui.conftest import settle
from sacapp import imaging


def test_live_confocal_video_follows_the_window_and_the_slider(make_window, qtbot, demo_sim_bench):
    window = make_window()
    window.pattern_panel.family.setCurrentText("permuted")
    window.pattern_panel.trials.setValue(8)
    settle(qtbot, window)
    tab = window.live_confocal_tab
    qtbot.mouseClick(tab.start_button, Qt.MouseButton.LeftButton)
    assert tab.start_button.text() == "Stop live confocal"
    live = window.model.live_confocal
    assert live is not None and live.session.window == 16
    qtbot.waitUntil(lambda: live.images_made >= 3 and tab.video.has_image, timeout=90000)
    # what is drawn is the window's confocal + SAP (margins filled), and it shows the soldier
    image = imaging.shown_image(tab.video)
    truth = ground_truth(demo_sim_bench.renderer)
    assert ncc(image, truth.target_image, image > 0) > 0.3
    assert "live" in tab.status.text() and "images/s" in tab.status.text()
    # the window's frames are saved on request
    qtbot.mouseClick(tab.save_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=30000)
    saved = sorted((window.session_control.root()).glob("live-frames-*/live.json"))
    assert saved and len(json.loads(saved[0].read_text())["frames"]) == 16
    # an acquisition cannot start on the same bench meanwhile
    assert window.acquire_control.start() is False
    window.acquire_control.set_focal_plane(FocalPlane(6.0))   # what the depth slider calls
    qtbot.waitUntil(lambda: live.session.focal_plane == FocalPlane(6.0) and live.state == "live",
                    timeout=90000)
    made = live.images_made
    qtbot.waitUntil(lambda: live.images_made > made, timeout=30000)
    # the reference camera's confocal image instead, when chosen
    tab.image.setCurrentIndex(1)
    assert live.show == "confocal"
    made = live.images_made
    qtbot.waitUntil(lambda: live.images_made > made + 1, timeout=30000)
    qtbot.mouseClick(tab.start_button, Qt.MouseButton.LeftButton)
    assert window.model.live_confocal is None and not live.running
    images, picture = live.images.peek()
    np.testing.assert_array_equal(picture, filled(images.confocal))
