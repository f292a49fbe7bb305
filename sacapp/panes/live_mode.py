"""The Live mode dock: stream the camera to frame, focus and expose the scene."""

from __future__ import annotations

import pyqtgraph as pg
from PySide6.QtWidgets import (QComboBox, QDoubleSpinBox, QFormLayout, QLabel, QPushButton,
                               QVBoxLayout, QWidget)

from engine.lab.framing import FRAMES
from sacapp.imaging import ImagePane
from sacapp.plots import sparse_plot


class LiveModePanel(QWidget):
    """Frame choice, start/stop, exposure and gain, the live frame with clipped pixels in red,
    and a bar per mirror region for its focus measure."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.frame = QComboBox()
        self.frame.addItems(FRAMES)
        self.frame.setToolTip("What the projector shows while the camera streams")
        self.start_button = QPushButton("Start live")
        self.start_button.setCheckable(True)
        self.start_button.setToolTip("Stream the camera (acquisitions wait until it stops)")
        self.exposure = QDoubleSpinBox(decimals=4, minimum=0.0001, maximum=10.0, singleStep=0.005)
        self.exposure.setSuffix(" s")
        self.exposure.setToolTip("Camera exposure, applied between two frames")
        self.gain = QDoubleSpinBox(decimals=2, minimum=0.0, maximum=1000.0, singleStep=1.0)
        self.gain.setToolTip("Camera gain in the camera's units, applied between two frames")
        self.status = QLabel("not streaming")
        self.status.setWordWrap(True)
        self.image = ImagePane("live-mode", "Live camera frame (clipped pixels red)",
                               hint="Start live streams the camera here while the projector "
                                    "shows the frame chosen above")
        self.focus_plot = sparse_plot(title="focus per mirror region")
        self.focus_plot.setObjectName("focus-bars")
        self.focus_plot.setMinimumHeight(60)
        self.focus_plot.setLabel("bottom", "camera region")
        self.bars = pg.BarGraphItem(x=[], height=[], width=0.8, brush="c")
        self.focus_plot.addItem(self.bars)
        form = QFormLayout()  # one control a row: the dock stays as narrow as its neighbours
        form.addRow("Shows", self.frame)
        form.addRow("Exposure", self.exposure)
        form.addRow("Gain", self.gain)
        layout = QVBoxLayout(self)
        layout.addLayout(form)
        layout.addWidget(self.start_button)
        layout.addWidget(self.status)
        layout.addWidget(self.image, 3)
        layout.addWidget(self.focus_plot, 1)

    def show_focus(self, focus) -> None:
        self.bars.setOpts(x=list(range(len(focus))), height=list(focus), width=0.8)
