"""The Live tab: the newest camera frame, the rectified views, the SAP at the focal plane and
the confocal + SAP image as the trials arrive (before, it showed only on the Results tab)."""

from __future__ import annotations

from PySide6.QtWidgets import QGridLayout, QWidget

from sacapp.imaging import make_view


class LiveTab(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        # (attribute, object name, title, what will appear and what makes it appear)
        panes = (("camera", "live", "Camera (newest frame)", "Start (F5) acquires: the "
                  "camera's newest frame appears here; Snap (F6) takes one frame"),
                 ("views", "views", "Rectified views", "each step's views, rectified onto "
                  "the reference plane, during an acquisition"),
                 ("focus", "focus", "SAP at the focal plane", "the floodlit views combined at "
                  "the focal plane, after the first step; the depth slider refocuses them"),
                 ("confocal", "live-result", "Confocal + SAP", "the confocal + SAP image, "
                  "built up trial by trial during an acquisition"))
        for attribute, name, title, hint in panes:
            setattr(self, attribute, make_view(name, title, hint=hint))
        grid = QGridLayout(self)
        grid.setContentsMargins(0, 0, 0, 0)
        grid.addWidget(self.camera, 0, 0)
        grid.addWidget(self.views, 0, 1)
        grid.addWidget(self.focus, 1, 0)
        grid.addWidget(self.confocal, 1, 1)

    def panes(self):
        return (self.camera, self.views, self.focus, self.confocal)
