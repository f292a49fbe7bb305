"""The Results tab: two result images side by side (linked zoom), an ROI with its mean,
standard deviation and contrast, a line profile, and exports (all results, the view as
shown, a contact sheet)."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QHBoxLayout, QLabel, QMenu, QSizePolicy,
                               QToolButton, QWidget)

from engine.errors import SacError
from engine.lab.measure import line_profile, profile_in_units, roi_stats
from sacapp.imaging import bar_over_views, make_view
from sacapp.plots import sparse_plot


class ResultsTab(QWidget):
    """``view`` (left, with the ROI and line tools) and ``compare`` (right)."""

    measured = Signal(str)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.choice = QComboBox(minimumContentsLength=8)
        self.choice.setToolTip("Result shown on the left (ROI and line profile measure it)")
        self.compare_choice = QComboBox(minimumContentsLength=8)
        self.compare_choice.setToolTip("Result shown on the right, to compare")
        self.link = QCheckBox("Link zoom", checked=True)
        self.link.setToolTip("Pan and zoom both images together")
        self.roi_box = QCheckBox("ROI")
        self.roi_box.setToolTip("A rectangle on the left image: mean, standard deviation and "
                                "contrast (std / mean) of its valid pixels")
        self.line_box = QCheckBox("Line")
        self.line_box.setToolTip("A segment on the left image and the profile along it")
        self.export_format = QComboBox()
        self.export_format.addItems([".tiff", ".png"])
        self.export_format.setToolTip("TIFF keeps the values (float32); PNG is for display")
        self.export_menu = QToolButton(text="Export")
        self.export_menu.setToolTip("Export all results, the left view as shown, or a "
                                    "contact sheet")
        self.export_menu.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        menu = QMenu(self.export_menu)
        self.export_button = menu.addAction("All results to a folder...")
        self.export_button.setToolTip("Write every result image to a folder (format beside)")
        self.view_button = menu.addAction("The left view as shown (PNG)...")
        self.sheet_button = menu.addAction("Contact sheet of every result (PNG)...")
        menu.setToolTipsVisible(True)
        self.export_menu.setMenu(menu)
        self.view = make_view("result", "Result", hint="the results of an acquisition (Start, F5) "
                              "or of a session reopened in Output > Sessions")
        self.compare = make_view("compare", "Compare", hint="a second result to compare, with "
                                 "linked zoom")
        self.stats = QLabel(" ")
        self.stats.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        self.stats.setTextInteractionFlags(self.stats.textInteractionFlags().TextSelectableByMouse)
        self.profile = sparse_plot()
        self.profile.setObjectName("profile")
        self.profile.setLabel("bottom", "distance (px)")
        self.profile.setFixedHeight(150)
        self.profile.setToolTip("Values along the line on the left image")
        self.profile_curve = self.profile.plot([], [], pen=pg.mkPen("c", width=2))
        self.profile.hide()
        bar = QHBoxLayout()
        bar.addWidget(self.choice, 2)
        bar.addWidget(self.compare_choice, 2)
        for w in (self.link, self.roi_box, self.line_box, self.export_format, self.export_menu):
            bar.addWidget(w)
        layout = bar_over_views(self, bar, self.view, self.compare)
        layout.addWidget(self.stats)
        layout.addWidget(self.profile)
        self.roi = pg.RectROI((20, 20), (40, 40), pen=pg.mkPen("y", width=2))
        self.line = pg.LineSegmentROI([(10, 10), (100, 60)], pen=pg.mkPen("c", width=2))
        self.roi.sigRegionChanged.connect(lambda *_: self.measure())
        self.line.sigRegionChanged.connect(lambda *_: self.measure())
        self.roi_box.toggled.connect(lambda on: self._tool(self.roi, on))
        self.line_box.toggled.connect(lambda on: self._tool(self.line, on))
        self.line_box.toggled.connect(self.profile.setVisible)
        self.view.image_shown.connect(self._image_changed)
        self.link.toggled.connect(self._link)
        self._link(True)

    def _link(self, on: bool) -> None:
        self.compare.view_box.setXLink(self.view.view_box if on else None)
        self.compare.view_box.setYLink(self.view.view_box if on else None)

    def _image_changed(self) -> None:
        if self.roi_box.isChecked() or self.line_box.isChecked():
            self.measure()

    def _tool(self, item, on: bool) -> None:
        if on:
            self.view.view_box.addItem(item)
        else:
            self.view.view_box.removeItem(item)
        self.measure()

    # Measurements (the image is a few hundred pixels a side: this is cheap) --------------
    def roi_bounds(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """The ROI as (row start, stop), (col start, stop) pixel ranges (x is col, y is row)."""
        (x, y), (w, h) = self.roi.pos(), self.roi.size()
        return (int(round(y)), int(round(y + h))), (int(round(x)), int(round(x + w)))

    def place_roi(self, rows, cols) -> None:
        self.roi.setPos((cols[0], rows[0]))
        self.roi.setSize((cols[1] - cols[0], rows[1] - rows[0]))

    def line_ends(self):
        """The line's ends as (row, col) pairs in image pixels."""
        handles = self.line.getSceneHandlePositions()
        points = [self.line.mapSceneToParent(pos) for _, pos in handles]
        return [(p.y(), p.x()) for p in points]

    def measure(self) -> str:
        image = self.view.data
        texts = []
        if image is not None and self.roi_box.isChecked():
            try:
                texts.append(roi_stats(image, *self.roi_bounds()).text(px_mm=self.view.px_mm))
            except SacError as exc:
                texts.append(str(exc))
        if image is not None and self.line_box.isChecked():
            start, end = self.line_ends()
            distance_px, values = line_profile(image, start, end)
            distance, unit, text = profile_in_units(distance_px, values, px_mm=self.view.px_mm)
            self.profile.setLabel("bottom", f"distance ({unit})")
            self.profile_curve.setData(distance, np.nan_to_num(values))
            texts.append(text)
        text = "; ".join(texts) or " "
        self.stats.setText(text)
        self.measured.emit(text)
        return text
