"""The Bench dock: rig, scene and calibration choosers."""

from __future__ import annotations

from PySide6.QtWidgets import QComboBox, QFormLayout, QHBoxLayout, QLabel, QPushButton, QWidget

from engine.lab.bench import resource_names


class BenchPanel(QWidget):
    """Rig, scene and calibration choosers."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.rig = QComboBox()
        self.rig.addItems(resource_names("rigs"))
        self.rig.setToolTip("Rig description (resources/rigs): cameras, projectors, geometry")
        self.scene = QComboBox()
        self.scene.addItems(resource_names("scenes"))
        self.scene.setToolTip("Simulated scene in front of the rig (resources/scenes)")
        self.open_button = QPushButton("Open bench")
        self.open_button.setToolTip("Build the simulated bench for this rig and scene")
        self.calibration_label = QLabel("calibration: none")
        self.calibration_label.setWordWrap(True)
        self.load_button = QPushButton("Load calibration...")
        self.load_button.setToolTip("Use a calibration file (refused if it is another rig's)")
        self.truth_button = QPushButton("Simulator truth")
        self.truth_button.setToolTip("Use the simulated bench's true geometry")
        self.wizard_button = QPushButton("Calibration wizard...")
        self.wizard_button.setToolTip("Measure the calibration step by step and compare it "
                                      "with the truth")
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
