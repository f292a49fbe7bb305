"""The lab window on the simulated bench (offscreen): what the widgets show is checked against
the engine results behind them and against the bench's ground truth."""

import dataclasses
import json

import cv2
import numpy as np
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QApplication

from engine.calib.io import save_calibration
from engine.geometry.plane_induced import FocalPlane
from engine.lab.results import result_images
from engine.pipeline.products import make_products, view_matte
from engine.sim.truth import ground_truth
from gui.conftest import acquire_small, settle, wait_done
from lab.bench import StoppingCamera
from sacapp import imaging


def shown(view):
    return imaging.shown_image(view)


def drawn(image):
    return np.nan_to_num(image, nan=0.0)


def folder_state(folder):
    return sorted((str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns)
                  for p in folder.rglob("*"))


def test_acquire_refocus_matte_and_light(make_window, qtbot, demo_sim_bench, tmp_path):
    window = make_window()
    window.pattern_panel.trials.setValue(8)
    window.pattern_panel.seed.setValue(3)
    settle(qtbot, window)
    assert window.model.settings.seed == 3
    assert "trials: 8" in window.pattern_panel.metrics_text()
    updates = []  # the products adopted, as the acquisition controller announces them
    window.acquire_control.products_changed.connect(
        lambda *_: updates.append(id(window.model.products)))
    qtbot.mouseClick(window.acquire_panel.start_button, Qt.MouseButton.LeftButton)
    acq = wait_done(qtbot, window)
    assert acq.state == "done", acq.message
    # The confocal image was updated more than once as trials arrived.
    assert len(set(updates)) >= 2
    assert window.acquire_panel.progress.value() == window.acquire_panel.progress.maximum() == 9
    assert window.acquire_panel.progress_label.text() == "done: floodlit done, trial 8 of 8 (9 of 9 steps)"

    # The confocal + SAP image shown is make_products on the same listener.
    expected = result_images(make_products(acq.listener))
    name = window.result_choice.currentText()
    assert name == "confocal + SAP (normalized)"
    np.testing.assert_array_equal(shown(window.result_view), drawn(expected[name]))
    window.result_choice.setCurrentText("direct")
    np.testing.assert_array_equal(shown(window.result_view), drawn(expected["direct"]))
    # The live view holds the last camera frame, the grid the last rectified views.
    step, frame = acq.frames.peek()
    # Drawn at every 2nd pixel (1152 px > 1024), at the frame's size.
    np.testing.assert_array_equal(shown(window.live_view), frame[0][::2, ::2])
    assert window.live_view.imageItem.mapRectToParent(window.live_view.imageItem.boundingRect()).width() == 1152
    assert shown(window.views_view).shape == (4 * 256 + 6, 4 * 256 + 6)

    # Moving the slider refocuses the SAP at once; the confocal image stays.
    before = shown(window.result_view).copy()
    window.acquire_panel.depth_slider.setValue(24)  # 12 mm in 0.5 mm steps
    assert window.acquire_panel.depth_mm() == 12.0
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)  # refocused on a worker
    np.testing.assert_array_equal(shown(window.focus_view),
                                  drawn(window.model.refocused_sap(FocalPlane(12.0)).image))
    assert not np.array_equal(shown(window.focus_view),
                              drawn(window.model.refocused_sap(FocalPlane(0.0)).image))
    np.testing.assert_array_equal(shown(window.result_view), before)
    # The tilt controls refocus onto a tilted plane through the same mechanism.
    window.acquire_panel.tilt_spins[0].setValue(10.0)
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)
    assert window.model.focal_plane == FocalPlane(12.0, 10.0, 0.0)
    np.testing.assert_array_equal(shown(window.focus_view), drawn(
        window.model.refocused_sap(FocalPlane(12.0, 10.0)).image))
    assert not np.array_equal(shown(window.focus_view),
                              drawn(window.model.refocused_sap(FocalPlane(12.0)).image))
    window.acquire_panel.tilt_spins[0].setValue(0.0)
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)
    np.testing.assert_array_equal(shown(window.result_view), before)

    # The matte preview is the engine's matte; lighting through it brightens the target.
    window.matte_panel.lo.setValue(0.3)
    window.matte_panel.hi.setValue(0.6)
    alpha = view_matte(window.model.products, lo=0.3, hi=0.6)
    np.testing.assert_array_equal(shown(window.matte_panel.preview), alpha)
    qtbot.mouseClick(window.matte_panel.light_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: window.matte_control.lit is not None, timeout=30000)
    on = ground_truth(demo_sim_bench.renderer).target_visible
    lit = window.matte_control.lit.sap.image
    assert np.nanmean(lit[on]) > 3 * np.nanmean(lit[~on])
    np.testing.assert_array_equal(shown(window.matte_panel.lit), drawn(lit))
    # The projector dock shows the matte frame that was sent.
    qtbot.waitUntil(lambda: shown(window.projector_panel.preview) is not None
                    and np.array_equal(shown(window.projector_panel.preview),
                                       window.matte_control.lit.frame[0]), timeout=5000)

    # Every result exports, TIFF keeping the values.
    out = tmp_path / "export"
    out.mkdir()
    written = window.results_control.export_all(out, ".tiff")
    assert len(written) == len(window.results_control.current())
    confocal = cv2.imread(str(out / "confocal_SAP_normalized.tiff"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(confocal, expected[name].astype(np.float32))
    assert len(window.results_control.export_all(out, ".png")) == len(written)

    # The saved session reprocesses to the same image from the browser.
    window.session_control.refresh()
    assert window.session_panel.list.count() == 1
    window.session_panel.list.setCurrentRow(0)
    window.model.products = None
    qtbot.mouseClick(window.session_panel.open_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: window.model.products is not None, timeout=30000)
    window.result_choice.setCurrentText(name)
    # the view shows the product's own pixels: float rounding only, by construction
    np.testing.assert_allclose(shown(window.result_view), drawn(expected[name]), atol=1e-6)


def test_shortcuts_start_stop_and_snap(make_window, qtbot, demo_sim_bench):
    window = make_window()
    window.pattern_panel.trials.setValue(32)
    window.activateWindow()
    qtbot.waitUntil(lambda: QApplication.activeWindow() is window, timeout=5000)
    qtbot.wait(50)  # the shortcut map settles after activation
    # Shortcuts work wherever the focus is in the window, a spin box included.
    spin = window.pattern_panel.trials
    spin.setFocus()
    qtbot.waitUntil(spin.hasFocus, timeout=5000)
    qtbot.keyClick(spin, Qt.Key.Key_F5)
    qtbot.waitUntil(lambda: window.model.running, timeout=5000)
    qtbot.waitUntil(lambda: window.model.acquisition.steps_done >= 2, timeout=30000)
    depth = window.acquire_panel.depth_spin
    depth.setFocus()
    qtbot.keyClick(depth, Qt.Key.Key_Escape)
    acq = wait_done(qtbot, window)
    assert acq.state == "cancelled" and acq.steps_done < acq.total
    assert window.messages[-1][0] == "info" and "cancelled" in window.messages[-1][1]
    # Snap: one camera frame under the frame the projector shows now (the simulated camera's
    # noise depends on the frame shown only, so an independent capture must match it).
    window.live_view.clear()
    qtbot.keyClick(depth, Qt.Key.Key_F6)
    qtbot.waitUntil(lambda: window.tasks.busy == 0 and shown(window.live_view) is not None,
                    timeout=10000)
    demo_sim_bench.camera.open()
    np.testing.assert_array_equal(shown(window.live_view),
                                  demo_sim_bench.camera.capture().image[0][::2, ::2])
    demo_sim_bench.camera.close()


def test_bad_input_gives_messages_and_leaves_the_app_usable(make_window, qtbot, demo_sim_bench,
                                                           tmp_path, monkeypatch):
    window = make_window()
    # A calibration from another rig: refused, the current one kept.
    kept = window.model.calibration
    other = dataclasses.replace(kept, rig_name="paper")
    assert not window.bench_control.load_calibration(save_calibration(tmp_path / "paper.json", other))
    assert window.messages[-1][0] == "error" and "rig 'paper', not 'demo'" in window.messages[-1][1]
    assert window.model.calibration is kept
    assert "simulator truth" in window.bench_panel.calibration_label.text()

    # A session that fails to load: message, folder untouched.
    broken = tmp_path / "sessions" / "session-broken"
    (broken / "frames").mkdir(parents=True)
    (broken / "manifest.json").write_text(json.dumps({"schema": "sac-session"}))
    before = folder_state(broken)
    window.session_control.open(broken)
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)
    assert window.messages[-1][0] == "error" and window.messages[-1][1].startswith("session-broken:")
    assert folder_state(broken) == before

    # No second screen (offscreen has one): the projector window is refused.
    window.projector_control.refresh_screens()
    assert not window.projector_control.open_window()
    assert "needs a second screen" in window.messages[-1][1]
    assert "needs a second screen" in window.projector_panel.size_label.text()

    # A camera that stops delivering: the run pauses with a message, frames stay on disk.
    window.pattern_panel.trials.setValue(4)
    monkeypatch.setattr(demo_sim_bench, "camera", StoppingCamera(demo_sim_bench.camera, good=3))
    assert window.acquire_control.start()
    qtbot.waitUntil(lambda: window.model.acquisition is not None, timeout=10000)
    acq = window.model.acquisition
    qtbot.waitUntil(lambda: acq.state == "paused", timeout=30000)
    qtbot.wait(100)
    assert window.messages[-1][0] == "error" and "step 3" in window.messages[-1][1]
    window.acquire_control.stop()
    acq = wait_done(qtbot, window)
    assert acq.state == "cancelled"
    assert len((acq.folder / "journal.jsonl").read_text().splitlines()) == 3
    # Still usable once the camera is back.
    monkeypatch.undo()
    window.pattern_panel.trials.setValue(2)
    window.acquire_control.start()
    assert wait_done(qtbot, window).state == "done"


def test_settings_persist(make_window, qtbot):
    window = make_window()
    window.pattern_panel.trials.setValue(5)  # odd: the permuted design refuses it
    settle(qtbot, window)
    assert "multiple of 2" in window.pattern_panel.metrics_text()
    assert window.acquire_control.start()
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)
    assert window.model.acquisition is None and "multiple of 2" in window.messages[-1][1]
    assert not (window.session_control.root()).exists() or not any(window.session_control.root().iterdir())
    window.pattern_panel.trials.setValue(6)
    window.pattern_panel.seed.setValue(7)
    window.acquire_panel.depth_spin.setValue(6.5)
    window.acquire_control.start()
    wait_done(qtbot, window)
    window.live_view.setLevels(100.0, 900.0)
    window.docks["Output"].hide()
    window.close()
    again = make_window()
    settle(qtbot, again)
    assert again.pattern_panel.settings().trials == 6 and again.pattern_panel.settings().seed == 7
    assert again.model.settings.seed == 7, again.messages
    assert again.acquire_panel.depth_mm() == 6.5
    assert again.docks["Output"].isHidden() and not again.docks["Matte"].isHidden()
    again.acquire_control.snap()
    qtbot.waitUntil(lambda: shown(again.live_view) is not None, timeout=10000)
    assert imaging.levels(again.live_view) == [100.0, 900.0]


def test_confocal_at_a_new_depth_keeps_the_old_image_until_ready(make_window, qtbot):
    window = make_window()
    first = acquire_small(qtbot, window)
    old_products = window.model.products
    old_image = shown(window.result_view).copy()
    window.acquire_panel.depth_spin.setValue(12.0)
    qtbot.mouseClick(window.acquire_panel.reacquire_button, Qt.MouseButton.LeftButton)
    qtbot.waitUntil(lambda: window.model.acquisition is not first, timeout=10000)
    second = window.model.acquisition
    assert second.focal_plane == FocalPlane(12.0)
    # Until the new run's first products, the old image and products stay.
    if second.trial_count == 0:
        assert window.model.products is old_products
        np.testing.assert_array_equal(shown(window.result_view), old_image)
    wait_done(qtbot, window)
    assert window.model.products is not old_products and window.model.products.focal_plane == FocalPlane(12.0)
    fresh = result_images(make_products(second.listener))["confocal + SAP (normalized)"]
    np.testing.assert_array_equal(shown(window.result_view), drawn(fresh))
    assert not np.array_equal(shown(window.result_view), old_image)


def test_changing_the_estimator_recomputes_the_products(make_window, qtbot):
    window = make_window()
    acq = acquire_small(qtbot, window)
    window.acquire_panel.estimator.setCurrentText("differential")
    qtbot.waitUntil(lambda: window.model.products.estimator == "differential", timeout=10000)
    wait_done(qtbot, window)
    name = "confocal + SAP (differential)"
    assert window.result_choice.currentText() == name
    expected = result_images(make_products(acq.listener, estimator="differential"))[name]
    np.testing.assert_array_equal(shown(window.result_view), drawn(expected))


def test_help_shows_each_page_in_the_window(make_window, qtbot):
    """Help > each topic renders its docs page in the help window (no desktop viewer)."""
    from sacapp.help import TOPICS, docs_dir

    window = make_window()
    for action, (_, name) in zip(window.help_menu.actions(), TOPICS):
        action.trigger()
        browser = window.help_browser
        assert browser.isVisible() and browser.page == docs_dir() / name
        heading = (docs_dir() / name).read_text().splitlines()[0].lstrip("# ").replace("`", "")
        assert browser.browser.toPlainText().splitlines()[0] == heading
    assert not [m for m in window.messages if m[0] == "error"]
