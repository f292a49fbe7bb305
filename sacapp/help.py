"""The Help menu: the documentation beside the program, the keyboard shortcuts, about."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QUrl
from PySide6.QtGui import QAction, QDesktopServices
from PySide6.QtWidgets import QMessageBox

DOCS = Path(__file__).resolve().parent.parent / "docs"
TOPICS = (("Using the lab application", "gui.md"), ("Architecture and data flow", "architecture.md"),
          ("Focal sweeps", "sweep.md"))


def open_doc(window, name: str) -> bool:
    """Open docs/``name`` with the desktop's viewer (no network: the local file only)."""
    path = DOCS / name
    if not path.is_file():
        window.error(f"docs/{name} is not installed beside the program (see the project's "
                     f"docs folder)")
        return False
    return QDesktopServices.openUrl(QUrl.fromLocalFile(str(path)))


def add_help_menu(window, shortcuts: dict[str, tuple[str, str]]) -> None:
    """Help menu of ``window``; ``shortcuts`` is ``{name: (key, what it does)}``."""
    menu = window.menuBar().addMenu("&Help")
    for title, name in TOPICS:
        action = QAction(title, window)
        action.setToolTip(f"Open docs/{name}")
        action.triggered.connect(lambda *_, n=name: open_doc(window, n))
        menu.addAction(action)
    keys = QAction("Keyboard shortcuts", window)
    text = "\n".join(f"{key:>8}   {what}" for key, what in shortcuts.values())
    keys.triggered.connect(lambda *_: QMessageBox.information(window, "Keyboard shortcuts", text))
    menu.addAction(keys)
    about = QAction("About sac", window)
    about.triggered.connect(lambda *_: QMessageBox.about(
        window, "About sac", "sac: synthetic aperture confocal imaging (Levoy et al., "
        "SIGGRAPH 2004) on a simulated or real bench."))
    menu.addAction(about)
