"""The Help menu: the documentation rendered in a window of the program, the keyboard
shortcuts, about.

The pages are the project's ``docs/*.md``. An installed copy carries them as the package data
of ``sacapp.docs`` (``setup.py`` maps the top-level ``docs/`` folder there, as it maps
``resources/`` to ``engine.shipped``); a source tree reads its own ``docs/``. They are shown
by Qt's Markdown renderer in a ``QTextBrowser``: no desktop viewer, no network.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from PySide6.QtCore import QUrl
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QDialog, QMessageBox, QTextBrowser, QVBoxLayout

PACKAGE = "sacapp.docs"
_SOURCE_DOCS = Path(__file__).resolve().parent.parent / "docs"
TOPICS = (("Using the lab application", "gui.md"), ("Architecture and data flow", "architecture.md"),
          ("Focal sweeps", "sweep.md"))


def docs_dir() -> Path | None:
    """The folder holding the ``*.md`` pages: the installed package's, else the source tree's
    (None when neither has them)."""
    spec = importlib.util.find_spec(PACKAGE)
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        if Path(location, "gui.md").is_file():
            return Path(location)
    return _SOURCE_DOCS if (_SOURCE_DOCS / "gui.md").is_file() else None


class HelpBrowser(QDialog):
    """One help window (non-modal): a page rendered from Markdown; links to other pages of the
    docs open in it, links elsewhere are not followed."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setWindowTitle("sac help")
        self.resize(820, 700)
        self.browser = QTextBrowser()
        self.browser.setOpenLinks(False)
        self.browser.anchorClicked.connect(self._follow)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(2, 2, 2, 2)
        layout.addWidget(self.browser)
        self.page: Path | None = None

    def show_page(self, path: Path) -> None:
        self.page = path
        self.browser.setSearchPaths([str(path.parent)])  # images beside the page
        self.browser.setMarkdown(path.read_text(encoding="utf-8"))
        self.setWindowTitle(f"sac help: {path.name}")

    def _follow(self, url: QUrl) -> None:
        target = (self.page.parent / url.path()) if self.page and url.isRelative() else None
        if target is not None and target.suffix == ".md" and target.is_file():
            self.show_page(target)


def open_doc(window, name: str) -> HelpBrowser | None:
    """Show docs/``name`` in the window's help browser (None and a message if it is missing)."""
    folder = docs_dir()
    if folder is None or not (folder / name).is_file():
        window.error(f"the help page {name} is missing from this installation (reinstall it)")
        return None
    browser = getattr(window, "help_browser", None)
    if browser is None:
        browser = window.help_browser = HelpBrowser(window)
    browser.show_page(folder / name)
    browser.show()
    browser.raise_()
    return browser


def add_help_menu(window, shortcuts: dict[str, tuple[str, str]]) -> None:
    """Help menu of ``window``; ``shortcuts`` is ``{name: (key, what it does)}``."""
    menu = window.menuBar().addMenu("&Help")
    for title, name in TOPICS:
        action = QAction(title, window)
        action.setToolTip(f"Show docs/{name}")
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
    window.help_menu = menu
