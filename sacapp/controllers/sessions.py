"""The Sessions page's controller (Output dock): the folder where new sessions go, the saved
sessions under it, and a saved session reconstructed again on a worker
(``engine.lab.sessions.reprocess_session``); its products replace the shown ones."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QObject, Signal
from PySide6.QtWidgets import QFileDialog

from engine.lab.sessions import list_sessions, reprocess_session


class SessionControl(QObject):
    """Drives ``panel`` (``sacapp.panes.sessions.SessionPanel``) for ``window`` (its model,
    tasks and messages). ``products_changed()`` is emitted once a reprocessed session's
    products are the model's."""

    products_changed = Signal()

    def __init__(self, window, panel):
        super().__init__(window)
        self.window, self.panel, self.model = window, panel, window.model
        panel.browse_button.clicked.connect(self._choose_root)
        panel.root.editingFinished.connect(self.refresh)
        panel.open_button.clicked.connect(self._open_selected)

    def root(self) -> Path:
        """Where new sessions go and the list looks."""
        return Path(self.panel.root.text()).expanduser()

    def refresh(self) -> None:
        """List the sessions under the root again."""
        self.panel.list.clear()
        for folder in list_sessions(self.root()):
            self.panel.list.addItem(folder.name)

    def _choose_root(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.panel, "Session folder", str(self.root()))
        if folder:
            self.panel.root.setText(folder)
            self.refresh()

    def _open_selected(self) -> None:
        item = self.panel.list.currentItem()
        if item is None:
            self.window.error("pick a session in the list first")
            return
        self.open(self.root() / item.text())

    def open(self, folder) -> None:
        """Reconstruct a saved session again (on a worker); its results replace the shown ones."""
        folder, window = Path(folder), self.window
        estimator = self.model.estimator
        window.info(f"reprocessing {folder.name} ...")
        window.tasks.run(lambda: reprocess_session(folder, estimator=estimator),
                         self._ready, lambda text: window.error(f"{folder.name}: {text}"),
                         name="sac-reprocess")

    def _ready(self, reprocessed) -> None:
        self.model.adopt(reprocessed)
        self.products_changed.emit()
        self.window.info(f"{reprocessed.session.folder.name}: reprocessed "
                         f"{len(reprocessed.session.plan)} steps at "
                         f"{reprocessed.focal_plane.describe()}")

    def restore(self, settings, session_root=None) -> None:
        root = session_root or settings.value("session_root", str(Path.home() / "sac-sessions"))
        self.panel.root.setText(str(root))

    def save(self, settings) -> None:
        settings.setValue("session_root", str(self.root()))
