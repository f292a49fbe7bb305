"""The Live tab: the newest camera frame (large), the rectified views and the SAP at the
focal plane."""

from __future__ import annotations

from PySide6.QtWidgets import QGridLayout, QWidget

from sacapp.imaging import make_view


class LiveTab(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.camera = make_view("live", "Camera (newest frame)")
        self.views = make_view("views", "Rectified views")
        self.focus = make_view("focus", "SAP at the focal plane")
        grid = QGridLayout(self)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.addWidget(self.camera, 0, 0, 2, 1)
        grid.addWidget(self.views, 0, 1)
        grid.addWidget(self.focus, 1, 1)
        grid.setColumnStretch(0, 3)
        grid.setColumnStretch(1, 2)

    def panes(self):
        return (self.camera, self.views, self.focus)
