"""The calibration wizard: measure the rig with the calibration procedure step by step (or
take the simulator's truth or a file), see the per-device errors, use it, save it.

1. Source: measure (``engine.calib.procedure`` through ``engine.lab.calibration``; on the
   simulated bench the screen and the checker board are moved for the operator, on real
   devices a dialog asks the operator to place them at each station while the page streams
   the camera, so the operator sees what is placed), simulator truth, or a
   calibration file (refused if it belongs to another rig).
2. Procedure (measuring only): runs on a worker; each step appears as the procedure announces
   it; Next is enabled once it has finished. On real devices, after each station's captures
   the page shows the capture with what was detected (mirror regions, the Gray code's decoded
   fraction per region, the checker corners; ``engine.lab.calibration.detection_overlay``)
   and its summary lines, with Accept and Retake (the station is captured again and the new
   captures replace the old).
3. Errors: per virtual device, the fit's mean and max reprojection error in reference pixels
   and (simulated bench) the mean distance to the truth; the other recorded figures below.
   Finishing the wizard makes this the calibration in use.
4. Save (optional).
"""

from __future__ import annotations

import threading

from PySide6.QtCore import Signal
from PySide6.QtGui import QImage, QPixmap
from PySide6.QtWidgets import (QFileDialog, QHBoxLayout, QLabel, QLineEdit, QListWidget,
                               QMessageBox,
                               QPushButton, QRadioButton, QTableWidget, QTableWidgetItem,
                               QVBoxLayout, QWidget, QWizard, QWizardPage)

from engine.errors import SacError
from engine.lab.calibration import save_calibration
from engine.lab.calibration import (detection_overlay, device_errors, figure_lines, run_procedure,
                                    station_live_picture)
from sacapp.tasks import error_text

# While the operator places the screen or board, the page streams the camera at about this
# interval (None: no stream; tests whose camera replays a fixed sequence of frames).
LIVE_INTERVAL_S = 0.1


class SourcePage(QWizardPage):
    def __init__(self, wizard):
        super().__init__()
        self.setTitle("1. Where the calibration comes from")
        self.measure = QRadioButton("Measure it: run the calibration procedure", checked=True)
        self.truth = QRadioButton("The simulated bench's true geometry")
        self.file = QRadioButton("A calibration file")
        self.path = QLineEdit()
        browse = QPushButton("Browse...")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        layout = QVBoxLayout(self)
        for w in (self.measure, self.truth, self.file):
            layout.addWidget(w)
        layout.addLayout(row)
        self.path.textChanged.connect(lambda *_: self.file.setChecked(True))

    def _browse(self):
        path, _ = QFileDialog.getOpenFileName(self, "Calibration file", "", "JSON (*.json)")
        if path:
            self.path.setText(path)

    def validatePage(self) -> bool:
        wizard = self.wizard()
        wizard.result, wizard.versus_truth = None, None
        try:
            model = wizard.window.model
            if self.file.isChecked():
                wizard.result = model.read_calibration(self.path.text())
            elif self.truth.isChecked():
                wizard.result = model.truth()
                if wizard.result is None:
                    return wizard.refuse("this bench has no true calibration (it is not simulated)")
        except Exception as exc:
            return wizard.refuse(error_text(exc))
        wizard.error_label.setText("")
        return True

    def nextId(self) -> int:
        return 1 if self.measure.isChecked() else 2


class StationReview(QWidget):
    """A station's capture with what was detected, its summary, and Accept / Retake."""

    def __init__(self):
        super().__init__()
        self.picture = QLabel()
        self.summary = QLabel()
        self.summary.setWordWrap(True)
        self.accept_button, self.retake_button = QPushButton("Accept"), QPushButton("Retake")
        buttons = QHBoxLayout()
        buttons.addStretch(1)
        buttons.addWidget(self.retake_button)
        buttons.addWidget(self.accept_button)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.addWidget(self.picture, 1)
        layout.addWidget(self.summary)
        layout.addLayout(buttons)
        self.live_frames = 0  # live pictures shown (while the operator placed something)
        self.set_pending(False)

    def show_picture(self, rgb) -> None:
        """Draw an (rows, cols, 3) uint8 picture (a live frame or the detections)."""
        self.shown = rgb
        image = QImage(rgb.data, rgb.shape[1], rgb.shape[0], 3 * rgb.shape[1], QImage.Format.Format_RGB888)
        self.picture.setPixmap(QPixmap.fromImage(image.copy()))

    def show_live(self, rgb, text: str) -> None:
        """A live camera frame while the operator places the screen or board."""
        if rgb is not None:
            self.live_frames += 1
            self.show_picture(rgb)
        self.summary.setStyleSheet("")
        self.summary.setText(text)

    def show_detections(self, detections) -> None:
        self.show_picture(detection_overlay(detections, max_side_px=420))
        problems = bool(detections.problems)
        self.summary.setStyleSheet("color: #c0392b" if problems else "")
        self.summary.setText("\n".join(detections.lines()))
        self.set_pending(True)

    def set_pending(self, pending: bool) -> None:
        self.accept_button.setEnabled(pending)
        self.retake_button.setEnabled(pending)


class ProcedurePage(QWizardPage):
    step = Signal(str)  # emitted from the procedure's thread, delivered on the GUI thread
    station = Signal(str)  # an operator prompt (real devices), answered on the GUI thread
    detected = Signal(object)  # a station's detections (real devices), reviewed on the GUI thread
    live = Signal(object, str)  # a live camera picture while the operator places (real devices)

    def __init__(self, wizard):
        super().__init__()
        self.setTitle("2. Calibration procedure")
        self.steps = QListWidget()
        self.status = QLabel()
        self.review_box = StationReview()
        top = QHBoxLayout()
        top.addWidget(self.steps, 1)
        top.addWidget(self.review_box, 1)
        layout = QVBoxLayout(self)
        layout.addLayout(top, 1)
        layout.addWidget(self.status)
        self.step.connect(self.steps.addItem)
        self.station.connect(self._prompt)
        self.detected.connect(self.review_box.show_detections)
        self.live.connect(self.review_box.show_live)
        self.review_box.accept_button.clicked.connect(lambda: self._answer(True))
        self.review_box.retake_button.clicked.connect(lambda: self._answer(False))
        self.running = False
        self._placed = threading.Event()
        self._reviewed = threading.Event()
        self._accepted = True
        self._cancelled = False
        self.reviews = 0  # stations shown for review in this run
        self._live_camera, self._white = None, 65535

    def initializePage(self) -> None:
        wizard = self.wizard()
        model = wizard.window.model
        self.steps.clear()
        self.running, wizard.result = True, None
        self.status.setText(f"measuring rig {model.rig_name} ...")
        emit, options = self.step.emit, dict(wizard.procedure_options)
        rig = model.bench_spec.rig_path if model.bench_spec is not None else model.rig_name
        self._live_camera, lease = None, None
        if model.truth() is None:  # real devices: the operator sets up each station
            # The procedure drives the bench's ports through the model's lease, as every
            # job does: no acquisition, live mode or snap can take them meanwhile.
            try:
                lease = model.lease("calibrate", job="the calibration wizard")
            except SacError as exc:
                self._failed(str(exc))
                return
            settle = model.bench_spec.timing.settle_s if model.bench_spec is not None else 0.0
            options.update(devices=(lease.projector, lease.camera), ask=self.ask,
                           settle_s=settle, review=self.review)
            self._live_camera, self._white = lease.camera, model.camera_white_level()
        self.reviews, self._cancelled = 0, False

        def measure():
            try:
                return run_procedure(rig, on_step=emit, **options)
            finally:
                if lease is not None:
                    lease.release()

        wizard.window.tasks.run(measure, self._done, self._failed, name="sac-calibrate")
        self.completeChanged.emit()

    def ask(self, surface: str, depth_mm: float, text: str) -> None:
        """On the procedure's thread: show the prompt on the GUI thread and, until OK, stream
        the camera into the page so the operator sees the screen or board as it is placed."""
        self._placed.clear()
        self.station.emit(text)
        interval = LIVE_INTERVAL_S if self._live_camera is not None else None
        while not self._placed.wait(interval):
            try:
                frame = self._live_camera.capture(timeout_s=2.0).image
            except Exception as exc:  # a live view is a help: the station's captures decide
                self.live.emit(None, f"live view stopped: {error_text(exc)}")
                interval = None
                continue
            self.live.emit(station_live_picture(frame, white_level=self._white),
                           f"live: {text} (clipped pixels red)")
        self._stop_if_cancelled()

    def review(self, detections) -> bool:
        """On the procedure's thread: show a station's detections, wait for Accept or Retake."""
        self._reviewed.clear()
        self.detected.emit(detections)
        self._reviewed.wait()
        self._stop_if_cancelled()
        return self._accepted

    def cancel(self) -> None:
        """The wizard was closed: a procedure waiting for the operator stops (one line)."""
        self._cancelled = True
        self.review_box.set_pending(False)
        self._placed.set()
        self._reviewed.set()

    def _stop_if_cancelled(self) -> None:
        if self._cancelled:
            raise SacError("calibration cancelled by the operator; nothing was measured")

    def _answer(self, accepted: bool) -> None:
        self.reviews += 1
        self.steps.addItem(f"operator: {'accepted' if accepted else 'retake'}")
        self.review_box.set_pending(False)
        self._accepted = accepted
        self._reviewed.set()

    def _prompt(self, text: str) -> None:
        self.steps.addItem(f"operator: {text}")
        QMessageBox.information(self, "Calibration station", f"{text}, then press OK.")
        self._placed.set()

    def _done(self, result) -> None:
        wizard = self.wizard()
        self.running = False
        wizard.result, wizard.versus_truth = result.calibration, result.versus_truth
        self.status.setText(f"done: {len(result.steps)} steps")
        self.completeChanged.emit()

    def _failed(self, text: str) -> None:
        self.running = False
        self.status.setText(f"failed: {text}")
        self.wizard().refuse(text)
        self.completeChanged.emit()

    def isComplete(self) -> bool:
        return not self.running and self.wizard().result is not None


class ErrorsPage(QWizardPage):
    def __init__(self, wizard):
        super().__init__()
        self.setTitle("3. Per-device errors")
        self.summary = QLabel()
        self.summary.setWordWrap(True)
        self.table = QTableWidget(0, 4)
        self.table.setHorizontalHeaderLabels(["device", "mean (ref px)", "max (ref px)",
                                              "vs truth mean (ref px)"])
        self.figures = QLabel()
        self.figures.setWordWrap(True)
        layout = QVBoxLayout(self)
        layout.addWidget(self.summary)
        layout.addWidget(self.table, 1)
        layout.addWidget(self.figures)

    def initializePage(self) -> None:
        wizard = self.wizard()
        cal = wizard.result
        rows = device_errors(cal, versus_truth=wizard.versus_truth)
        self.summary.setText(
            f"rig {cal.rig_name} ({cal.source}): {len(cal.cameras)} cameras, "
            f"{len(cal.projectors)} projectors, focal distance {cal.focal_distance_mm:.1f} mm"
            + ("" if any(r[1] is not None for r in rows) else
               "; no fit errors recorded (the simulator's truth is exact)"))
        self.table.setRowCount(len(rows))
        for i, row in enumerate(rows):
            for j, value in enumerate(row):
                text = "" if value is None else value if j == 0 else f"{value:.3f}"
                self.table.setItem(i, j, QTableWidgetItem(text))
        self.figures.setText("\n".join(figure_lines(cal)))

    def validatePage(self) -> bool:
        wizard = self.wizard()
        try:
            wizard.window.model.use_calibration(wizard.result)
        except Exception as exc:
            return wizard.refuse(error_text(exc))
        wizard.bench.show_calibration()
        wizard.window.info(f"calibration in use: {wizard.result.source}")
        return True


class SavePage(QWizardPage):
    def __init__(self, wizard):
        super().__init__()
        self.setTitle("4. Save (optional)")
        self.path = QLineEdit()
        layout = QVBoxLayout(self)
        layout.addWidget(QLabel("Save the calibration to (leave empty to skip):"))
        layout.addWidget(self.path)

    def validatePage(self) -> bool:
        if not self.path.text():
            return True
        wizard = self.wizard()
        try:
            save_calibration(self.path.text(), wizard.result)
        except Exception as exc:
            return wizard.refuse(error_text(exc))
        wizard.window.info(f"calibration saved to {self.path.text()}")
        return True


class CalibrationWizard(QWizard):
    """The wizard over ``window`` (a ``MainWindow``: its model, tasks and messages) for
    ``bench`` (its ``sacapp.controllers.bench.BenchControl``, which shows the calibration put
    in use); ``procedure_options`` go to ``engine.lab.calibration.run_procedure`` (depths,
    radiometry, a stand-in procedure)."""

    def __init__(self, window, bench, **procedure_options):
        super().__init__(window)
        self.window, self.bench = window, bench
        self.procedure_options = procedure_options
        self.result = None
        self.versus_truth = None
        self.setWindowTitle("Calibration")
        self.error_label = QLabel()
        self.error_label.setWordWrap(True)
        self.error_label.setStyleSheet("color: #c0392b")
        self.source, self.procedure = SourcePage(self), ProcedurePage(self)
        self.errors, self.save = ErrorsPage(self), SavePage(self)
        for i, page in enumerate((self.source, self.procedure, self.errors, self.save)):
            self.setPage(i, page)
        self.setSideWidget(self.error_label)
        self.rejected.connect(self.procedure.cancel)

    def refuse(self, text: str) -> bool:
        """Show why a step cannot go on (here and in the main window); the page stays."""
        self.error_label.setText(text)
        self.window.error(text)
        return False
