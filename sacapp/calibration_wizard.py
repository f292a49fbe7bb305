"""The calibration wizard: choose where the calibration comes from, check it device by
device, save it.

There is no step-by-step measuring procedure in the engine yet (``engine/calib/procedure.py``
has not landed), so the wizard's steps are: 1. source (simulator truth or a calibration file,
refused if it belongs to another rig), 2. per-device errors and frame formats, as the
calibration records them, 3. save to a file.
"""

from __future__ import annotations

from PySide6.QtWidgets import (QFileDialog, QHBoxLayout, QLabel, QLineEdit, QPushButton,
                               QRadioButton, QTableWidget, QTableWidgetItem, QVBoxLayout,
                               QWizard, QWizardPage)

from engine.calib.io import save_calibration
from sacapp.tasks import error_text


class SourcePage(QWizardPage):
    def __init__(self, window):
        super().__init__()
        self.window = window
        self.setTitle("1. Where the calibration comes from")
        self.truth = QRadioButton("The simulated bench's true geometry", checked=True)
        self.file = QRadioButton("A calibration file")
        self.path = QLineEdit()
        browse = QPushButton("Browse...")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        layout = QVBoxLayout(self)
        layout.addWidget(self.truth)
        layout.addWidget(self.file)
        layout.addLayout(row)
        self.path.textChanged.connect(lambda *_: self.file.setChecked(True))

    def _browse(self):
        path, _ = QFileDialog.getOpenFileName(self, "Calibration file", "", "JSON (*.json)")
        if path:
            self.path.setText(path)

    def validatePage(self) -> bool:
        """Apply the choice; a refused file keeps the page (message shown) and the old one."""
        model = self.window.model
        try:
            if self.file.isChecked():
                model.load_calibration(self.path.text())
            else:
                model.use_truth()
        except Exception as exc:
            self.wizard().error_label.setText(error_text(exc))
            self.window.error(error_text(exc))
            return False
        self.wizard().error_label.setText("")
        self.window._show_calibration()
        return True


class CheckPage(QWizardPage):
    def __init__(self, window):
        super().__init__()
        self.window = window
        self.setTitle("2. Per-device errors")
        self.summary = QLabel()
        self.table = QTableWidget(0, 2)
        self.table.setHorizontalHeaderLabels(["device", "error"])
        layout = QVBoxLayout(self)
        layout.addWidget(self.summary)
        layout.addWidget(self.table, 1)

    def initializePage(self) -> None:
        model = self.window.model
        cal = model.calibration
        rows = model.calibration_errors()
        self.summary.setText(
            f"rig {cal.rig_name} ({cal.source}): {len(cal.cameras)} cameras, "
            f"{len(cal.projectors)} projectors; projector frames {cal.projector_format.array_shape}, "
            f"camera frames {cal.camera_format.array_shape}"
            + ("" if rows else "; no fit errors recorded (simulator truth is exact)"))
        self.table.setRowCount(len(rows))
        for i, (device, text) in enumerate(rows):
            self.table.setItem(i, 0, QTableWidgetItem(device))
            self.table.setItem(i, 1, QTableWidgetItem(text))


class SavePage(QWizardPage):
    def __init__(self, window):
        super().__init__()
        self.window = window
        self.setTitle("3. Save (optional)")
        self.path = QLineEdit()
        layout = QVBoxLayout(self)
        layout.addWidget(QLabel("Save the calibration to (leave empty to skip):"))
        layout.addWidget(self.path)

    def validatePage(self) -> bool:
        if not self.path.text():
            return True
        try:
            save_calibration(self.path.text(), self.window.model.calibration)
        except Exception as exc:
            self.wizard().error_label.setText(error_text(exc))
            self.window.error(error_text(exc))
            return False
        self.window.info(f"calibration saved to {self.path.text()}")
        return True


class CalibrationWizard(QWizard):
    def __init__(self, window):
        super().__init__(window)
        self.setWindowTitle("Calibration")
        self.error_label = QLabel()
        self.error_label.setStyleSheet("color: #c0392b")
        self.source, self.check, self.save = SourcePage(window), CheckPage(window), SavePage(window)
        for page in (self.source, self.check, self.save):
            self.addPage(page)
        self.setSideWidget(self.error_label)
