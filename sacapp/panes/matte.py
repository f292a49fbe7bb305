"""The Matte dock: thresholds, holdout/inverse, the matte and the scene lit through it."""

from __future__ import annotations

from PySide6.QtCore import Signal
from PySide6.QtWidgets import (QCheckBox, QDoubleSpinBox, QFormLayout, QHBoxLayout, QPushButton,
                               QVBoxLayout, QWidget)

from sacapp.imaging import make_view


class MattePanel(QWidget):
    """Matte thresholds, holdout/inverse, preview, and lighting the scene through it."""

    changed = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.lo = QDoubleSpinBox(decimals=2, minimum=0.0, maximum=5.0, singleStep=0.05, value=0.3)
        self.lo.setToolTip("Confocal / floodlit ratio below which the matte is 0")
        self.hi = QDoubleSpinBox(decimals=2, minimum=0.0, maximum=5.0, singleStep=0.05, value=0.6)
        self.hi.setToolTip("Ratio above which the matte is 1 (linear in between)")
        self.inverse = QCheckBox("Inverse")
        self.inverse.setToolTip("Use 1 - matte: light everything except the focal plane")
        self.light_button = QPushButton("Light through the matte")
        self.light_button.setToolTip("Show the matte's projector frame and capture the scene it "
                                     "lights (paper figure 10)")
        self.preview = make_view("matte", "Matte", hint="the matte of the confocal image, "
                                 "after an acquisition")
        # "Lit", not "Lit (SAP)": at 1280x800 the pane is 144 px wide and a second title line
        # took the image below 60 % of it; the tooltip says the rest.
        self.lit = make_view("lit", "Lit", hint="Light through the matte shows the lit scene")
        self.lit.setToolTip("The scene lit through the matte: the capture's views combined "
                            "(SAP) at the products' focal plane")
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
