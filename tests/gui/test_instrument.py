"""The lab window as an instrument (offscreen): honest levels, measurements equal to numpy on
the products, one convergence point per trial, the pattern dock, exports, sweeps, tooltips."""

import cv2
import numpy as np
import pytest
from PySide6.QtWidgets import (QAbstractButton, QAbstractSpinBox, QComboBox, QLineEdit,
                               QListWidget, QSlider, QWidget)

from engine import colour_bar
from engine.lab.levels import clipped_fraction
from engine.lab.results import result_images
from engine.pipeline.products import make_products
from engine.sweep.reconstruct import write_sweep_json
from engine.sweep.stack import write_stack
from engine.tiffio import write_tiff
from gui.conftest import settle, wait_done
from sacapp import imaging


@pytest.fixture
def acquired(make_window, qtbot, demo_sim_bench):
    """A window that snapped under a dark projector, then acquired 6 trials."""
    window = make_window()
    window.pattern_panel.trials.setValue(6)
    settle(qtbot, window)
    demo_sim_bench.projector.show(np.zeros(demo_sim_bench.projector.frame_shape, demo_sim_bench.projector.frame_dtype),
                            frame_id=0)
    window.acquire_control.snap()
    qtbot.waitUntil(lambda: window.tasks.busy == 0 and window.live_view.has_image, timeout=10000)
    dark_levels = window.live_view.levels()
    window.acquire_control.start()
    acq = wait_done(qtbot, window)
    assert acq.state == "done", acq.message
    return window, acq, dark_levels


def test_levels_follow_each_new_frame_unless_locked(acquired):
    window, acq, dark_levels = acquired
    frame = imaging.shown_image(window.live_view)
    step, last = acq.frames.peek()
    np.testing.assert_array_equal(frame, last[0][::2, ::2])  # every 2nd pixel of 1152
    lo, hi = window.live_view.levels()
    # The dark snap's levels would have drawn most of the lit frame saturated white...
    assert clipped_fraction(frame, *dark_levels)[1] > 0.2
    # ... the frame got its own percentile levels: at most ~0.5% drawn clipped at each end.
    below, above = clipped_fraction(frame, lo, hi)
    # by construction: the percentile levels (0.5 / 99.5) clip 0.5 % at each end; 1-2 % leave room for ties at the ends, not a measured figure
    assert above <= 0.01 and below <= 0.02 and hi <= frame.max()
    # Locked levels stay for new images; Auto unlocks and re-levels.
    window.live_view.set_levels(0.0, 10.0)
    window.live_view.show_image(last[0][::2, ::2])
    assert window.live_view.levels() == [0.0, 10.0] and window.live_view.locked
    window.live_view.auto_levels()
    assert window.live_view.levels() == [lo, hi] and not window.live_view.locked


def test_roi_and_profile_are_numpy_on_the_product(acquired, qtbot):
    window, acq, _ = acquired
    name = window.result_choice.currentText()
    product = result_images(make_products(acq.listener))[name]
    tab = window.results_tab
    tab.roi_box.setChecked(True)
    tab.place_roi((60, 140), (50, 170))
    text = tab.measure()
    patch = product[60:140, 50:170]
    mean, std = np.nanmean(patch), np.nanstd(patch)
    assert f"mean {mean:.4g}, std {std:.4g}, contrast {std / mean:.3f}" in text, text
    assert f"({np.isfinite(patch).sum()} px)" in text
    px = window.model.calibration.ref_px_mm
    assert f"80x120 px ({80 * px:.2f} x {120 * px:.2f} mm)" in text
    tab.line_box.setChecked(True)
    tab.line.setPos((0, 0))
    ends = tab.line_ends()
    x, y = tab.profile_curve.getData()
    assert len(x) == int(np.ceil(np.hypot(ends[1][0] - ends[0][0], ends[1][1] - ends[0][1]))) + 1
    r, c = (int(round(v)) for v in ends[0])
    # the profile's first sample is that pixel: float rounding only, by construction
    assert y[0] == pytest.approx(np.nan_to_num(product[r, c]), abs=1e-6)
    # Readout: row, col, mm on the reference plane, value.
    assert window.result_view.value_text(10.5, 20.2) == \
        f"row 10, col 20 ({10 * px:.2f}, {20 * px:.2f} mm): " + \
        (f"{product[10, 20]:.4g}" if np.isfinite(product[10, 20]) else "NaN")


def test_convergence_plot_has_one_point_per_trial(acquired):
    window, acq, _ = acquired
    panel = window.acquire_panel
    np.testing.assert_array_equal(panel.convergence_points, acq.convergence_points())
    np.testing.assert_array_equal(panel.convergence_points[:, 0], np.arange(1, 7))
    x, _ = panel.convergence_curve.getData()
    assert len(x) == 6  # every trial drawn
    assert window.acquire_panel.progress_label.text() == \
        "done: floodlit done, trial 6 of 6 (7 of 7 steps)"


def test_pattern_dock_shows_the_pattern_and_flags_figures(make_window, qtbot):
    window = make_window()
    panel = window.pattern_panel
    panel.trials.setValue(2)  # every pixel extracted at most twice: fewer than 4 times
    settle(qtbot, window)
    flagged = panel.out_of_range()
    assert "pixels in fewer than 4 trials" in flagged
    # A hole is flagged exactly when there is one: with the grid shifted per set of trials,
    # 2 trials leave some pixels never extracted (the fixed grid extracted each once).
    summary = window.model.check_settings(panel.settings())
    assert summary["pixel_count_max"] <= 2
    assert ("least extractions per pixel" in flagged) == (summary["pixel_count_min"] < 1)
    tips = [panel.table.item(i, 0).toolTip() for i in range(panel.table.rowCount())]
    assert all(tips)
    panel.trial.setValue(1)
    settle(qtbot, window)
    pattern, frame = window.model.pattern_preview(1, settings=panel.settings(),
                                                  focal_plane=window.acquire_panel.focal_plane())
    np.testing.assert_array_equal(imaging.shown_image(panel.pattern_view), pattern)
    np.testing.assert_array_equal(imaging.shown_image(panel.frame_view), frame)
    lit, extract = panel.settings().build(window.model.calibration.ref_shape_rc).trial(1)
    np.testing.assert_array_equal(pattern == 1.0, extract)


def test_exports_of_the_view_and_a_contact_sheet(acquired, tmp_path):
    window, acq, _ = acquired
    lo, hi = window.result_view.levels()
    view = window.results_control.export_view(tmp_path / "view.png")
    png = cv2.imread(str(view), cv2.IMREAD_UNCHANGED)
    data = window.result_view.data
    expected = np.clip((np.nan_to_num(data) - lo) / (hi - lo), 0, 1) * 255
    assert png.shape == data.shape and np.abs(png.astype(float) - expected).max() <= 1.0
    sheet = cv2.imread(str(window.results_control.export_contact_sheet(tmp_path / "sheet.png")),
                       cv2.IMREAD_UNCHANGED)
    n = len(window.results_control.current())
    cols = int(np.ceil(np.sqrt(n)))
    # each panel: its label rows (name and levels) above a 320 px tile
    assert sheet.shape == (-(-n // cols) * (320 + colour_bar.LABEL_PX), cols * 320)


def test_sweep_tab_browses_cross_sections_and_the_depth_map(make_window, qtbot, tmp_path):
    window = make_window()
    depths = np.array([0.0, 5.0, 10.0])
    stack = np.stack([np.full((32, 48), k, np.float32) for k in range(3)])
    depth_map = np.linspace(0, 10, 32 * 48, dtype=np.float32).reshape(32, 48)
    depth_map[0, 0] = np.nan
    write_stack(tmp_path / "stack.tif", stack)
    write_tiff(tmp_path / "depth-map.tif", depth_map)
    write_tiff(tmp_path / "confidence.tif", np.ones_like(depth_map))
    write_sweep_json(tmp_path, {"schema": "sac-sweep", "schema_version": 1, "state": "done",
                                "depths_mm": depths.tolist(),
                                "outputs": {"stack": "stack.tif", "depth_map": "depth-map.tif",
                                            "confidence": "confidence.tif"}})
    window.sweep_control.open(tmp_path)
    qtbot.waitUntil(lambda: window.sweep_tab.sweep is not None, timeout=10000)
    tab = window.sweep_tab
    tab.depth.setValue(2)
    np.testing.assert_array_equal(imaging.shown_image(tab.section), stack[2])
    assert tab.depth_label.text().startswith("10 mm (3 of 3)")
    lo, hi = tab.depth_map.levels()
    # by construction: the test's depths span 0..10 mm, so the levels lie inside (NaN left out)
    assert 0 <= lo < 0.2 and 9.8 < hi <= 10  # mm, NaN left out
    assert tab.depth_map.color_bar.levels() == (lo, hi)
    # "No depth" is not drawn as a depth: NaN stays transparent over the view's black (0 mm
    # would be drawn in the map's colour of 0 mm) and the bar says what black means.
    qtbot.waitUntil(lambda: tab.depth_map.imageItem.qimage is not None, timeout=5000)
    drawn = tab.depth_map.imageItem.qimage
    assert drawn.pixelColor(0, 0).alpha() == 0 and drawn.pixelColor(1, 0).alpha() == 255
    assert "black: no depth" in tab.depth_map.color_bar.getAxis("left").labelText
    # The linked zoom shows the whole map in both panes (a colour bar on one side only gave
    # the depth map a narrower view, whose linked range hid ~17 % of the map's columns).
    qtbot.waitUntil(lambda: tab.depth_map.view_box.width() > 50, timeout=5000)
    for pane in (tab.section, tab.depth_map):
        pane.view_box.autoRange(padding=0)
        (x0, x1), (y0, y1) = pane.view_box.viewRange()
        # by construction: autoRange with no padding spans the 48 x 32 image to float rounding
        assert x0 <= 0.01 and x1 >= 48 - 0.01 and y0 <= 0.01 and y1 >= 32 - 0.01, \
            (pane.objectName(), pane.view_box.viewRange())
    window.sweep_control.open(tmp_path / "missing")
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=10000)
    assert window.messages[-1][0] == "error" and "not a sweep folder" in window.messages[-1][1]


def test_every_control_has_a_tooltip(make_window):
    window = make_window()
    kinds = (QAbstractButton, QAbstractSpinBox, QComboBox, QSlider, QLineEdit, QListWidget)
    missing = [f"{type(w).__name__} {w.objectName() or getattr(w, 'text', lambda: '')()}"
               for w in window.findChildren(QWidget)
               if isinstance(w, kinds) and not w.toolTip()
               and not w.objectName().startswith(("qt_", "Scroll"))  # Qt's own buttons
               and w.isVisibleTo(window)
               and not (isinstance(w, QLineEdit) and isinstance(w.parent(), QAbstractSpinBox))
               and not (isinstance(w, QLineEdit) and isinstance(w.parent(), QComboBox))]
    assert not missing, missing
    assert {"&Acquisition", "&View", "&Help"} <= {a.text() for a in window.menuBar().actions()}


def test_the_convergence_axis_has_one_label_per_1_2_5_step():
    """Log ticks as plain 1-2-5 numbers around the data (pyqtgraph's own labelled every minor
    tick of a short range, one over the other)."""
    from sacapp.panes.acquire import log_ticks

    def labels(levels):  # both levels in value order
        return [label for _, label in sorted(levels[0] + levels[1])]

    major, minor = log_ticks(3.1, 95.0)
    # decades first (kept where labels would overlap: sacapp.plots.SparseAxis), then 2 and 5
    assert [label for _, label in major] == ["10", "100"]
    assert labels((major, minor)) == ["2", "5", "10", "20", "50", "100"]
    values = sorted(v for v, _ in major + minor)
    assert values[0] <= np.log10(3.1) and values[-1] >= np.log10(95.0)
    assert labels(log_ticks(0.004, 0.03)) == ["0.002", "0.005", "0.01", "0.02", "0.05"]


def test_the_empty_convergence_plot_shows_1_to_100_percent_and_then_the_data(qtbot):
    from sacapp.panes.acquire import AcquirePanel

    panel = AcquirePanel()
    qtbot.addWidget(panel)
    panel.show()
    view = panel.convergence.getViewBox()
    lo, hi = view.viewRange()[1]
    # by construction: log10 of 1 % and 100 % (0 and 2) inside the range
    assert lo < 0 < 2 < hi < 2.1   # log10 of 1 % and 100 %
    levels = panel.convergence.getAxis("left")._tickLevels
    labels = [label for _, label in sorted(levels[0] + levels[1])]
    assert labels[:7] == ["1", "2", "5", "10", "20", "50", "100"]
    panel.show_convergence(np.array([[1, 0.9], [2, 0.05], [3, 0.004]]))
    # the data's range, not the first one (pyqtgraph re-ranges on the next event-loop turn)
    qtbot.waitUntil(lambda: view.viewRange()[1][0] < np.log10(0.4) < np.log10(90.0)
                    < view.viewRange()[1][1], timeout=5000)
