"""The Projector dock: the screen for the projector window and the frames shown."""

from __future__ import annotations

from PySide6.QtWidgets import QComboBox, QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

from sacapp.imaging import make_view


class ProjectorPanel(QWidget):
    """Screen chooser for the projector window and the preview of the frames shown."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.screen = QComboBox()
        self.screen.setToolTip("Screen for the fullscreen projector window (by name)")
        self.refresh_button = QPushButton("Refresh")
        self.refresh_button.setToolTip("List the connected screens again")
        self.size_label = QLabel()
        self.size_label.setWordWrap(True)
        self.open_button = QPushButton("Open window")
        self.open_button.setToolTip("Fullscreen window on the chosen screen; refused unless it "
                                    "is at the projector's native size")
        self.close_button = QPushButton("Close window")
        self.close_button.setToolTip("Close the projector window (not while acquiring)")
        self.preview = make_view("projector", "Projector frame shown",
                                 hint="every frame sent to the projector appears here "
                                      "(Start, Snap, live mode)")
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
