"""The Sweep tab's controller: a sweep folder opened on a worker (``engine.lab.sweep_view``)
and browsed by depth in the tab."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog

from engine.lab.sweep_view import open_sweep


class SweepControl:
    """Drives ``tab`` (``sacapp.panes.sweep.SweepTab``) for ``window`` (its model, tasks and
    messages); ``session_root()`` is where the folder dialog starts, ``show_tab()`` brings
    the tab to the front."""

    def __init__(self, window, tab, *, session_root, show_tab):
        self.window, self.tab, self.model = window, tab, window.model
        self.session_root, self.show_tab = session_root, show_tab
        tab.open_button.clicked.connect(self._choose)

    def open(self, folder) -> None:
        """Open the sweep in ``folder`` (on a worker) and show it."""
        folder = Path(folder)
        self.window.tasks.run(lambda: open_sweep(folder), self._ready,
                              lambda text: self.window.error(f"{folder.name}: {text}"),
                              name="sac-sweep")

    def _ready(self, sweep) -> None:
        cal = self.model.calibration
        self.tab.show_sweep(sweep, px_mm=None if cal is None else cal.ref_px_mm)
        self.show_tab()
        self.window.info(f"sweep {sweep.folder.name}: {len(sweep.depths_mm)} depths")

    def _choose(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.tab, "Sweep folder", str(self.session_root()))
        if folder:
            self.open(folder)
