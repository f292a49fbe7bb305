"""The Patterns dock: family and parameters, their quality figures as a table (out-of-range
figures highlighted, each explained in a tooltip), and the pattern itself: a trial slider
over the reference-grid pattern and the composed projector frame."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QGridLayout, QHBoxLayout,
                               QHeaderView, QLabel, QSizePolicy, QSlider, QSpinBox,
                               QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from engine.lab.patterns import ACQUISITION_FAMILIES, FAMILY_SUMMARIES, PatternSettings
from sacapp.imaging import make_view

OUT_OF_RANGE = QColor("#f5b7b1")

TIPS = {"family": "Pattern family (docs/patterns.md): how tiles are lit over the trials",
        "trials": "N, coded trials (the floodlit step comes on top)",
        "tile_px": "Tile side on the reference grid (px)",
        "margin_px": "Margin removed on each side of a tile before extraction (px): "
                     "guards against blur and calibration error",
        "fill": "Lit fraction per trial (random families); the paper uses 1/2",
        "seed": "Pattern seed: the same seed gives the same trials",
        "design_lo_mm": "Designed family: nearest depth behind the focal plane to design for (mm, "
                        "negative behind it)",
        "design_hi_mm": "Designed family: farthest depth in front of the focal plane to design "
                        "for (mm)"}


class PatternPanel(QWidget):
    """Pattern family and parameters, with their quality figures and a preview."""

    changed = Signal(object)  # PatternSettings
    trial_changed = Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.family = QComboBox()
        self.family.addItems(ACQUISITION_FAMILIES)
        for i, name in enumerate(ACQUISITION_FAMILIES):  # the families table's descriptions
            self.family.setItemData(i, FAMILY_SUMMARIES[name], Qt.ItemDataRole.ToolTipRole)
        self.trials = QSpinBox(minimum=1, maximum=100000)
        self.tile_px = QSpinBox(minimum=1, maximum=1024)
        self.margin_px = QSpinBox(minimum=0, maximum=256)
        self.fill = QDoubleSpinBox(decimals=3, minimum=0.001, maximum=0.999, singleStep=0.05)
        self.seed = QSpinBox(minimum=0, maximum=2 ** 31 - 1)
        self.design_lo_mm = QDoubleSpinBox(decimals=1, minimum=-1000.0, maximum=1000.0, singleStep=5.0)
        self.design_hi_mm = QDoubleSpinBox(decimals=1, minimum=-1000.0, maximum=1000.0, singleStep=5.0)
        self.status = QLabel()
        self.status.setWordWrap(True)
        self.status.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.table = QTableWidget(0, 2)
        self.table.setHorizontalHeaderLabels(["figure", "value"])
        self.table.verticalHeader().hide()
        self.table.horizontalHeader().setSectionResizeMode(0, QHeaderView.ResizeMode.Stretch)
        self.table.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)
        self.table.setMinimumHeight(60)
        self.table.setToolTip("The sequence's quality figures (paper section 4.1); red: out "
                              "of range. Hover a row for what it means")
        self.trial = QSlider(Qt.Orientation.Horizontal, minimum=0, maximum=0)
        self.trial.setToolTip("Trial shown in the previews below")
        self.trial_label = QLabel("trial 1")
        self.pattern_view = make_view("pattern", "Pattern", hint="the trial's pattern on the reference grid, once "
                                  "the bench is open")
        self.pattern_view.setToolTip("white: extracted, grey: lit margin, black: dark")
        self.frame_view = make_view("pattern-frame", "Frame", hint="the trial composed for the focal "
                                "plane, as the projector will show it")
        self.frame_view.setToolTip("The trial composed for the focal plane, as the projector "
                                   "shows it")
        form = QGridLayout()  # two fields a row: the dock stays short
        for i, (label, key, widget) in enumerate((("Family", "family", self.family),
                                                  ("Trials", "trials", self.trials),
                                                  ("Tile px", "tile_px", self.tile_px),
                                                  ("Margin px", "margin_px", self.margin_px),
                                                  ("Fill", "fill", self.fill),
                                                  ("Seed", "seed", self.seed),
                                                  ("Design from mm", "design_lo_mm", self.design_lo_mm),
                                                  ("Design to mm", "design_hi_mm", self.design_hi_mm))):
            widget.setToolTip(TIPS[key])
            form.addWidget(QLabel(label), i // 2, 2 * (i % 2))
            form.addWidget(widget, i // 2, 2 * (i % 2) + 1)
        form.setColumnStretch(1, 1)
        form.setColumnStretch(3, 1)
        trial_row = QHBoxLayout()
        trial_row.addWidget(self.trial, 1)
        trial_row.addWidget(self.trial_label)
        previews = QHBoxLayout()
        previews.addWidget(self.pattern_view)
        previews.addWidget(self.frame_view)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addWidget(self.status)
        layout.addWidget(self.table, 1)
        layout.addLayout(trial_row)
        layout.addLayout(previews, 2)
        self.set_settings(PatternSettings())
        self.family.currentTextChanged.connect(self._emit)
        for spin in (self.trials, self.tile_px, self.margin_px, self.fill, self.seed,
                     self.design_lo_mm, self.design_hi_mm):
            spin.valueChanged.connect(self._emit)
        self.family.currentTextChanged.connect(self._show_design_range)
        self._show_design_range(self.family.currentText())
        self.trial.valueChanged.connect(self._trial_moved)

    def settings(self) -> PatternSettings:
        return PatternSettings(family=self.family.currentText(), trials=self.trials.value(),
                               tile_px=self.tile_px.value(), margin_px=self.margin_px.value(),
                               fill=round(self.fill.value(), 3), seed=self.seed.value(),
                               design_lo_mm=self.design_lo_mm.value(),
                               design_hi_mm=self.design_hi_mm.value())

    def set_settings(self, s: PatternSettings) -> None:
        widgets = (self.family, self.trials, self.tile_px, self.margin_px, self.fill, self.seed,
                   self.design_lo_mm, self.design_hi_mm)
        for w in widgets:
            w.blockSignals(True)
        if s.family in ACQUISITION_FAMILIES:
            self.family.setCurrentText(s.family)
        self.trials.setValue(s.trials or 16)
        self.tile_px.setValue(s.tile_px)
        self.margin_px.setValue(s.margin_px)
        self.fill.setValue(s.fill)
        self.seed.setValue(s.seed)
        self.design_lo_mm.setValue(s.design_lo_mm)
        self.design_hi_mm.setValue(s.design_hi_mm)
        for w in widgets:
            w.blockSignals(False)
        self._show_design_range(self.family.currentText())

    def show_metrics(self, rows, *, trials: int) -> None:
        """Rows ``(label, value, out_of_range, tooltip)`` (``engine.lab.patterns.metric_rows``)."""
        self.status.setText("")
        self.status.setStyleSheet("")
        self.table.setRowCount(len(rows))
        for i, (label, value, bad, tip) in enumerate(rows):
            for j, text in enumerate((label, value)):
                item = QTableWidgetItem(text)
                item.setToolTip(tip)
                if bad:
                    item.setBackground(OUT_OF_RANGE)
                self.table.setItem(i, j, item)
        self.trial.setMaximum(max(0, trials - 1))

    def show_problem(self, text: str) -> None:
        self.table.setRowCount(0)
        self.status.setStyleSheet("color: #c0392b")
        self.status.setText(text)

    def metrics_text(self) -> str:
        """What the panel says, as text: ``label: value`` lines, or the problem."""
        lines = [f"{self.table.item(i, 0).text()}: {self.table.item(i, 1).text()}"
                 for i in range(self.table.rowCount())]
        return "\n".join([self.status.text()] + lines if self.status.text() else lines)

    def out_of_range(self) -> list[str]:
        return [self.table.item(i, 0).text() for i in range(self.table.rowCount())
                if self.table.item(i, 0).background().color() == OUT_OF_RANGE]

    def _show_design_range(self, family: str) -> None:
        """The depth range only means something to the designed family."""
        for w in (self.design_lo_mm, self.design_hi_mm):
            w.setEnabled(family == "designed")

    def _trial_moved(self, value: int) -> None:
        self.trial_label.setText(f"trial {value + 1}")
        self.trial_changed.emit(int(value))

    def _emit(self, *_):
        self.changed.emit(self.settings())
