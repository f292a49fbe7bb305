"""The Sessions dock: saved sessions under a folder; open one to reconstruct it again."""

from __future__ import annotations

from PySide6.QtWidgets import QHBoxLayout, QLineEdit, QListWidget, QPushButton, QVBoxLayout, QWidget


class SessionPanel(QWidget):
    """Saved sessions under a folder; open one to reconstruct it again."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.root = QLineEdit()
        self.root.setToolTip("Folder where new sessions go and saved ones are listed")
        self.browse_button = QPushButton("Browse...")
        self.browse_button.setToolTip("Choose the session folder")
        self.list = QListWidget()
        self.list.setToolTip("Saved sessions, newest first")
        self.open_button = QPushButton("Open and reprocess")
        self.open_button.setToolTip("Reconstruct the chosen session again (read-only); its "
                                    "results replace the shown ones")
        row = QHBoxLayout()
        row.addWidget(self.root, 1)
        row.addWidget(self.browse_button)
        layout = QVBoxLayout(self)
        layout.addLayout(row)
        layout.addWidget(self.list, 1)
        layout.addWidget(self.open_button)
