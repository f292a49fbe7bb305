"""The Acquisition dock: focal plane, estimator, run controls, progress by step kind, and the
convergence plot (how much each trial still changes the confocal estimate)."""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFormLayout, QGridLayout, QHBoxLayout,
                               QLabel, QProgressBar, QPushButton, QSizePolicy, QSlider,
                               QVBoxLayout, QWidget)

from engine.lab.model import VERIFY_MODES
from engine.lab.plane import FocalPlane
from engine.lab.results import ESTIMATORS
from sacapp.plots import sparse_plot

DEPTH_RANGE_MM = (-100.0, 200.0)
DEPTH_STEP_MM = 0.5
VERIFY_TIPS = {"auto": "auto: the frame-id card where the rig has one, else brightness",
               "frame-id": "frame-id: decode the card in every frame; a stale or mixed frame is "
                           "captured again",
               "brightness": "brightness: the floodlit frame must be brighter than the dark one; "
                             "for a camera that does not see the frame-id card (pylon's emulator)",
               "none": "none: accept every frame of the right size"}


class AcquirePanel(QWidget):
    """Focal-plane depth (slider + spin box), run controls, progress, convergence.

    ``depth_row`` is the form row layout beside the depth slider, where more focal-plane
    controls (e.g. tilt) go. ``focal_plane_changed`` carries the ``FocalPlane`` (depth and
    tilt) the controls show whenever one of them moves.
    """

    focal_plane_changed = Signal(object)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.depth_spin = QDoubleSpinBox(decimals=1, singleStep=DEPTH_STEP_MM, suffix=" mm")
        self.depth_spin.setRange(*DEPTH_RANGE_MM)
        self.depth_spin.setToolTip("Focal plane depth from the reference plane (mm): the SAP "
                                   "refocuses at once; the confocal image needs a new run")
        self.depth_slider = QSlider(Qt.Orientation.Horizontal)
        self.depth_slider.setRange(round(DEPTH_RANGE_MM[0] / DEPTH_STEP_MM),
                                   round(DEPTH_RANGE_MM[1] / DEPTH_STEP_MM))
        self.depth_slider.setToolTip(self.depth_spin.toolTip())
        self.depth_slider.valueChanged.connect(
            lambda v: self.depth_spin.setValue(v * DEPTH_STEP_MM))
        self.depth_spin.valueChanged.connect(self._spin_moved)
        # The focal plane's tilt (engine.geometry.plane_induced.FocalPlane): refocuses the SAP
        # at once, like the depth; the next confocal run is composed for it.
        self.tilt_spins = []
        for axis, what in (("rows", "down the rows (about the horizontal axis)"),
                           ("cols", "along the columns (about the vertical axis)")):
            spin = QDoubleSpinBox(decimals=1, singleStep=1.0, suffix="°", prefix=f"{axis} ")
            spin.setRange(-45.0, 45.0)  # well inside the engine's +-MAX_TILT_DEG
            spin.setToolTip(f"Tilt of the focal plane: its depth grows {what} by the tangent of "
                            "this angle")
            spin.valueChanged.connect(lambda *_: self.focal_plane_changed.emit(self.focal_plane()))
            self.tilt_spins.append(spin)
        self.estimator = QComboBox()
        self.estimator.addItems(ESTIMATORS[:3])
        self.estimator.setToolTip("Estimator of the confocal + SAP product (docs/confocal-math.md)")
        self.verify = QComboBox()
        self.verify.addItems(VERIFY_MODES)
        for i, mode in enumerate(VERIFY_MODES):
            self.verify.setItemData(i, VERIFY_TIPS[mode], Qt.ItemDataRole.ToolTipRole)
        self.verify.setToolTip("How each capture is checked before it is kept (the bench "
                               "file's choice until changed here):\n"
                               + "\n".join(VERIFY_TIPS[m] for m in VERIFY_MODES))
        self.start_button = QPushButton("Start")
        self.start_button.setToolTip("Acquire the floodlit step and the pattern's trials into a "
                                     "new session (F5)")
        self.pause_button = QPushButton("Pause")
        self.pause_button.setCheckable(True)
        self.pause_button.setToolTip("Pause or resume the running acquisition")
        self.stop_button = QPushButton("Stop")
        self.stop_button.setToolTip("Stop the acquisition; the frames written stay (Esc)")
        self.reacquire_button = QPushButton("Confocal at this depth")
        self.reacquire_button.setToolTip("Acquire again with the trials composed for the depth "
                                         "shown; the current images stay until it is done")
        self.snap_button = QPushButton("Snap")
        self.snap_button.setToolTip("One camera frame under what the projector shows now (F6)")
        self.progress = QProgressBar()
        self.progress.setToolTip("Steps written of the plan (floodlit step + trials)")
        self.progress_label = QLabel("idle")
        self.progress_label.setSizePolicy(QSizePolicy.Policy.Ignored,
                                          QSizePolicy.Policy.Fixed)  # text changes, layout not
        # The title says what is drawn; axis titles would not fit (the dock leaves the plot
        # ~85 px at 1280x800: a vertical "change %" needs 71 px of axis).
        self.convergence = sparse_plot(title="change per trial, % (log) over trials")
        self.convergence.setObjectName("convergence")
        self.convergence.setToolTip(
            "Change of the confocal estimate made by each trial, relative RMS in % (log "
            "axis): about 1/n once every pixel is extracted; when it flattens, more trials "
            "stop paying")
        # Log scale: the change falls as ~1/n. Decades first, then 2 and 5 where they fit.
        self.convergence.setLogMode(x=False, y=True)
        self.convergence.getAxis("left").setStyle(maxTextLevel=1)
        self.convergence_points = np.zeros((0, 2))
        self.convergence.setMinimumHeight(100)
        # A thin line without symbols on a fixed trial axis: it redraws once a trial, and with
        # symbols, a wide pen and an x axis re-ranged per point it took 5-9 ms a paint.
        self.convergence_curve = self.convergence.plot([], [], pen=pg.mkPen("y", width=1))
        self.convergence.enableAutoRange(x=False)
        self._trials_axis = None
        # Before the first trial: 1-100 % with the same 1-2-5 labels (pyqtgraph's own stacked
        # every minor tick of its default range at the top of the empty plot).
        self.convergence.getAxis("left").setTicks(log_ticks(1.0, 100.0))
        self.convergence.getViewBox().setRange(yRange=(0.0, 2.0), padding=0.02,  # log10 of %
                                               disableAutoRange=False)  # the data's range wins
        form = QFormLayout()
        self.depth_row = QHBoxLayout()
        self.depth_row.addWidget(self.depth_slider, 1)
        self.depth_row.addWidget(self.depth_spin)
        form.addRow("Focal plane", self.depth_row)
        tilt_row = QHBoxLayout()
        for spin in self.tilt_spins:
            tilt_row.addWidget(spin, 1)
        form.addRow("Tilt", tilt_row)
        # One row for both choices: at 1280x800 a row more left the convergence plot 20 px.
        choices = QHBoxLayout()
        choices.addWidget(self.estimator, 1)
        choices.addWidget(QLabel("Check"))
        choices.addWidget(self.verify, 1)
        form.addRow("Estimator", choices)
        self.form = form
        buttons = QGridLayout()
        for i, button in enumerate((self.start_button, self.pause_button, self.stop_button)):
            buttons.addWidget(button, 0, i)
        buttons.addWidget(self.snap_button, 1, 0)
        buttons.addWidget(self.reacquire_button, 1, 1, 1, 2)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addLayout(buttons)
        layout.addWidget(self.progress)
        layout.addWidget(self.progress_label)
        layout.addWidget(self.convergence, 1)

    def _spin_moved(self, value: float) -> None:
        self.depth_slider.blockSignals(True)
        self.depth_slider.setValue(round(value / DEPTH_STEP_MM))
        self.depth_slider.blockSignals(False)
        self.focal_plane_changed.emit(self.focal_plane())

    def depth_mm(self) -> float:
        return float(self.depth_spin.value())

    def focal_plane(self) -> FocalPlane:
        """The plane the controls show: depth and (rows, cols) tilt in degrees."""
        rows, cols = (float(s.value()) for s in self.tilt_spins)
        return FocalPlane(self.depth_mm(), rows, cols)

    def show_progress(self, progress) -> None:
        """Show a ``engine.lab.acquisition.LabProgress``."""
        if progress.trials_total != self._trials_axis:
            self._trials_axis = progress.trials_total
            self.convergence.setXRange(0, max(progress.trials_total, 1), padding=0.02)
        self.progress.setRange(0, max(progress.total, 1))
        self.progress.setValue(progress.done)
        self.progress_label.setText(progress.text())

    def show_convergence(self, points: np.ndarray) -> None:
        """(n, 2) rows ``(trials, change)``, change as a fraction (drawn in %)."""
        points = np.asarray(points, float).reshape(-1, 2)
        self.convergence_points = points
        keep = np.isfinite(points[:, 1]) & (points[:, 1] > 0)  # a log axis
        percent = 100 * points[keep, 1]
        self.convergence_curve.setData(points[keep, 0], percent)
        if percent.size:
            self.convergence.getAxis("left").setTicks(log_ticks(percent.min(), percent.max()))


def log_ticks(lo: float, hi: float) -> list[list[tuple[float, str]]]:
    """Ticks of a log axis from ``lo`` to ``hi`` (> 0) as two levels, decades then their 2 and
    5, labelled as plain numbers, in the axis's log10 coordinates (pyqtgraph's own log ticks
    labelled every minor tick of a short range, one over the other; ``SparseAxis`` keeps the
    labels of the second level only where they fit)."""
    first, last = int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi)))
    def level(mantissas):
        values = [m * 10.0 ** k for k in range(first, last + 1) for m in mantissas]
        return [(float(np.log10(v)), f"{v:g}") for v in values if lo / 2 <= v <= hi * 2]
    return [level((1,)), level((2, 5))]
