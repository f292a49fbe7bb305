"""The small control panels of the main window (widgets only: the window wires them to the
lab model)."""

from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QGridLayout,
                               QHBoxLayout, QLabel, QLineEdit, QListWidget, QProgressBar,
                               QPushButton, QSizePolicy, QSlider, QSpinBox, QVBoxLayout,
                               QWidget)

from engine.lab.patterns import ACQUISITION_FAMILIES, PatternSettings
from engine.pipeline.products import ESTIMATORS
from engine.resources import resource_names
from sacapp.imaging import make_view

DEPTH_RANGE_MM = (-100.0, 200.0)
DEPTH_STEP_MM = 0.5


class AcquirePanel(QWidget):
    """Focal-plane depth (slider + spin box), run controls, progress."""

    depth_changed = Signal(float)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.depth_spin = QDoubleSpinBox(decimals=1, singleStep=DEPTH_STEP_MM, suffix=" mm")
        self.depth_spin.setRange(*DEPTH_RANGE_MM)
        self.depth_slider = QSlider(Qt.Orientation.Horizontal)
        self.depth_slider.setRange(round(DEPTH_RANGE_MM[0] / DEPTH_STEP_MM),
                                   round(DEPTH_RANGE_MM[1] / DEPTH_STEP_MM))
        self.depth_slider.valueChanged.connect(
            lambda v: self.depth_spin.setValue(v * DEPTH_STEP_MM))
        self.depth_spin.valueChanged.connect(self._spin_moved)
        self.estimator = QComboBox()
        self.estimator.addItems(ESTIMATORS[:3])
        self.start_button = QPushButton("Start")
        self.pause_button = QPushButton("Pause")
        self.pause_button.setCheckable(True)
        self.stop_button = QPushButton("Stop")
        self.reacquire_button = QPushButton("Confocal at this depth")
        self.reacquire_button.setToolTip("Acquire again with the trials composed for the depth "
                                         "shown; the current images stay until it is done")
        self.snap_button = QPushButton("Snap")
        self.progress = QProgressBar()
        self.progress_label = QLabel("idle")
        self.progress_label.setSizePolicy(QSizePolicy.Policy.Ignored,
                                          QSizePolicy.Policy.Fixed)  # text changes, layout not
        form = QFormLayout()
        depth = QHBoxLayout()
        depth.addWidget(self.depth_slider, 1)
        depth.addWidget(self.depth_spin)
        form.addRow("Focal plane", depth)
        form.addRow("Estimator", self.estimator)
        buttons = QGridLayout()
        for i, button in enumerate((self.start_button, self.pause_button, self.stop_button,
                                    self.snap_button)):
            buttons.addWidget(button, 0, i)
        buttons.addWidget(self.reacquire_button, 1, 0, 1, 4)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addLayout(buttons)
        layout.addWidget(self.progress)
        layout.addWidget(self.progress_label)
        layout.addStretch(1)

    def _spin_moved(self, value: float) -> None:
        self.depth_slider.blockSignals(True)
        self.depth_slider.setValue(round(value / DEPTH_STEP_MM))
        self.depth_slider.blockSignals(False)
        self.depth_changed.emit(float(value))

    def depth_mm(self) -> float:
        return float(self.depth_spin.value())

    def show_progress(self, progress) -> None:
        """Show a ``engine.lab.acquisition.LabProgress``."""
        self.progress.setRange(0, max(progress.total, 1))
        self.progress.setValue(progress.done)
        self.progress_label.setText(progress.text())


class PatternPanel(QWidget):
    """Pattern family and parameters, with their quality figures."""

    changed = Signal(object)  # PatternSettings

    def __init__(self, parent=None):
        super().__init__(parent)
        self.family = QComboBox()
        self.family.addItems(ACQUISITION_FAMILIES)
        self.trials = QSpinBox(minimum=1, maximum=100000)
        self.tile_px = QSpinBox(minimum=1, maximum=1024)
        self.margin_px = QSpinBox(minimum=0, maximum=256)
        self.fill = QDoubleSpinBox(decimals=3, minimum=0.001, maximum=0.999, singleStep=0.05)
        self.seed = QSpinBox(minimum=0, maximum=2 ** 31 - 1)
        self.metrics = QLabel()
        self.metrics.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.metrics.setWordWrap(True)
        form = QFormLayout(self)
        for label, widget in (("Family", self.family), ("Trials", self.trials),
                              ("Tile (px)", self.tile_px), ("Margin (px)", self.margin_px),
                              ("Fill", self.fill), ("Seed", self.seed)):
            form.addRow(label, widget)
        form.addRow(self.metrics)
        self.set_settings(PatternSettings())
        self.family.currentTextChanged.connect(self._emit)
        for spin in (self.trials, self.tile_px, self.margin_px, self.fill, self.seed):
            spin.valueChanged.connect(self._emit)

    def settings(self) -> PatternSettings:
        return PatternSettings(family=self.family.currentText(), trials=self.trials.value(),
                               tile_px=self.tile_px.value(), margin_px=self.margin_px.value(),
                               fill=round(self.fill.value(), 3), seed=self.seed.value())

    def set_settings(self, s: PatternSettings) -> None:
        widgets = (self.family, self.trials, self.tile_px, self.margin_px, self.fill, self.seed)
        for w in widgets:
            w.blockSignals(True)
        if s.family in ACQUISITION_FAMILIES:
            self.family.setCurrentText(s.family)
        self.trials.setValue(s.trials or 16)
        self.tile_px.setValue(s.tile_px)
        self.margin_px.setValue(s.margin_px)
        self.fill.setValue(s.fill)
        self.seed.setValue(s.seed)
        for w in widgets:
            w.blockSignals(False)

    def _emit(self, *_):
        self.changed.emit(self.settings())


class BenchPanel(QWidget):
    """Rig, scene and calibration choosers."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.rig = QComboBox()
        self.rig.addItems(resource_names("rigs"))
        self.scene = QComboBox()
        self.scene.addItems(resource_names("scenes"))
        self.open_button = QPushButton("Open bench")
        self.calibration_label = QLabel("calibration: none")
        self.calibration_label.setWordWrap(True)
        self.load_button = QPushButton("Load calibration...")
        self.truth_button = QPushButton("Simulator truth")
        self.wizard_button = QPushButton("Calibration wizard...")
        form = QFormLayout(self)
        form.addRow("Rig", self.rig)
        form.addRow("Scene", self.scene)
        form.addRow(self.open_button)
        form.addRow(self.calibration_label)
        row = QHBoxLayout()
        for b in (self.load_button, self.truth_button):
            row.addWidget(b)
        form.addRow(row)
        form.addRow(self.wizard_button)


class MattePanel(QWidget):
    """Matte thresholds, holdout/inverse, preview, and lighting the scene through it."""

    changed = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.lo = QDoubleSpinBox(decimals=2, minimum=0.0, maximum=5.0, singleStep=0.05, value=0.3)
        self.hi = QDoubleSpinBox(decimals=2, minimum=0.0, maximum=5.0, singleStep=0.05, value=0.6)
        self.inverse = QCheckBox("Inverse (light everything but the focal plane)")
        self.light_button = QPushButton("Light the scene through the matte")
        self.preview = make_view("matte")
        self.lit = make_view("lit")
        form = QFormLayout()
        form.addRow("lo (confocal / floodlit)", self.lo)
        form.addRow("hi", self.hi)
        form.addRow(self.inverse)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        views = QHBoxLayout()
        views.addWidget(self.preview)
        views.addWidget(self.lit)
        layout.addLayout(views, 1)
        layout.addWidget(self.light_button)
        for spin in (self.lo, self.hi):
            spin.valueChanged.connect(lambda *_: self.changed.emit())
        self.inverse.toggled.connect(lambda *_: self.changed.emit())


class ProjectorPanel(QWidget):
    """Screen chooser for the projector window and the preview of the frames shown."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.screen = QComboBox()
        self.refresh_button = QPushButton("Refresh")
        self.size_label = QLabel()
        self.size_label.setWordWrap(True)
        self.open_button = QPushButton("Open projector window")
        self.close_button = QPushButton("Close projector window")
        self.preview = make_view("projector")
        row = QHBoxLayout()
        row.addWidget(self.screen, 1)
        row.addWidget(self.refresh_button)
        layout = QVBoxLayout(self)
        layout.addLayout(row)
        layout.addWidget(self.size_label)
        buttons = QHBoxLayout()
        buttons.addWidget(self.open_button)
        buttons.addWidget(self.close_button)
        layout.addLayout(buttons)
        layout.addWidget(self.preview, 1)


class SessionPanel(QWidget):
    """Saved sessions under a folder; open one to reconstruct it again."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.root = QLineEdit()
        self.browse_button = QPushButton("Browse...")
        self.list = QListWidget()
        self.open_button = QPushButton("Open and reprocess")
        row = QHBoxLayout()
        row.addWidget(self.root, 1)
        row.addWidget(self.browse_button)
        layout = QVBoxLayout(self)
        layout.addLayout(row)
        layout.addWidget(self.list, 1)
        layout.addWidget(self.open_button)
