"""The Live confocal tab: confocal + SAP video of the last trials, Start/Stop and the window.

The depth slider of the Acquisition dock re-aims the patterns while it runs."""

from __future__ import annotations

from PySide6.QtWidgets import (QComboBox, QGridLayout, QLabel, QPushButton,
                               QSizePolicy, QSpinBox, QWidget)

from sacapp.imaging import make_view


class LiveConfocalTab(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.video = make_view("live-confocal", "Confocal image of the last trials (live)",
                               hint="Start live confocal: the confocal + SAP image of the "
                                    "last trials as video")
        self.start_button = QPushButton("Start live confocal", checkable=True)
        self.start_button.setToolTip("Project the patterns continuously and show the confocal "
                                     "image of the last trials as video (the depth slider re-aims)")
        self.window = QSpinBox(minimum=1, maximum=4096, value=2)
        self.window.setPrefix("window: ")
        self.window.setSuffix(" cycles")
        self.window.setToolTip("Trials in the sliding window, in whole cycles of the plan "
                               "(so every window is as balanced as the plan)")
        self.estimator = QComboBox()
        self.estimator.addItems(["differential", "normalized"])
        self.estimator.setToolTip("differential: E1 - E0, needs no floodlit (live mode has none); "
                                  "normalized: E1 - f F with F synthesised from the window")
        self.image = QComboBox()
        self.image.addItems(["confocal + SAP", "confocal (reference camera)"])
        self.image.setToolTip("Every camera's confocal image combined, or the reference camera's")
        self.save_button = QPushButton("Save frames")
        self.save_button.setToolTip("Write the window's camera frames and live.json into the "
                                    "sessions folder (live-frames-<time>)")
        self.status = QLabel("stopped")
        # Its text changes per frame: it must neither widen the window nor re-lay it out.
        self.status.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        self.start_button.toggled.connect(
            lambda on: self.start_button.setText("Stop live confocal" if on else "Start live confocal"))
        # Two rows of controls: in one they set the window's minimum width (1344 px, wider
        # than a 1280 screen; tests/gui/test_layout.py).
        row = QGridLayout()
        for i, widget in enumerate((self.start_button, self.window, self.estimator, self.image,
                                    self.save_button)):
            row.addWidget(widget, i // 3, i % 3)
        row.addWidget(self.status, 1, 2)
        grid = QGridLayout(self)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.addLayout(row, 0, 0)
        grid.addWidget(self.video, 1, 0)
        grid.setRowStretch(1, 1)

    def panes(self):
        return (self.video,)
