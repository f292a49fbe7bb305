"""The main window's results, matte and session-browser actions (a mixin of ``MainWindow``).

Every image comes from ``engine.lab``: ``result_images`` of the model's products, the
model's matte, its relighting, and ``reprocess_session`` run on a worker.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtWidgets import QFileDialog

from engine.lab.model import list_sessions, reprocess_session
from engine.lab.results import export_results, result_images
from sacapp import imaging


class ResultsMixin:
    # Results -------------------------------------------------------------------------------
    def current_results(self) -> dict:
        """The result images of the current products, computed once per products and SAP."""
        products, refocused = self.model.products, self._refocused
        if products is None:
            return {}
        cached = getattr(self, "_results_cache", None)
        if cached is None or cached[0] is not products or cached[1] is not refocused:
            cached = (products, refocused, result_images(products, refocused_sap=refocused))
            self._results_cache = cached
        return cached[2]

    def _update_results(self) -> None:
        names = list(self.current_results())
        current = self.result_choice.currentText()
        if names != [self.result_choice.itemText(i) for i in range(self.result_choice.count())]:
            self.result_choice.blockSignals(True)
            self.result_choice.clear()
            self.result_choice.addItems(names)
            pick = current if current in names else next(n for n in names if "+ SAP" in n)
            self.result_choice.setCurrentText(pick)
            self.result_choice.blockSignals(False)
        self._draw_result()

    def _draw_result(self) -> None:
        images = self.current_results()
        name = self.result_choice.currentText()
        if name in images:
            self._draw(self.result_view, images[name])

    def export_all(self, folder, suffix: str | None = None) -> list[Path]:
        suffix = suffix or self.export_format.currentText()
        written = self.attempt(export_results, self.current_results(), folder, suffix=suffix)
        if written:
            self.info(f"{len(written)} results written to {folder}")
        return written or []

    def _choose_export(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Export results to")
        if folder:
            self.export_all(folder)

    # Matte -------------------------------------------------------------------------------
    def current_matte(self) -> np.ndarray | None:
        mp = self.matte_panel
        return self.model.matte(lo=mp.lo.value(), hi=mp.hi.value(), inverse=mp.inverse.isChecked())

    def update_matte(self) -> None:
        if self.model.products is None:
            return
        alpha = self.attempt(self.current_matte)
        if alpha is not None:
            self._draw(self.matte_panel.preview, alpha)

    def light_with_matte(self) -> None:
        alpha = self.attempt(self.current_matte)
        if alpha is None:
            return
        self.matte_panel.light_button.setEnabled(False)
        self.tasks.run(lambda: self.model.light_with_matte(alpha), self._lit_ready,
                       self._lit_failed, name="sac-light")

    def _lit_ready(self, lit) -> None:
        self.matte_panel.light_button.setEnabled(True)
        self._lit = lit
        imaging.show(self.matte_panel.lit, lit.sap.image)
        self._show_live(lit.captured)
        self.info("scene lit through the matte and captured")

    def _lit_failed(self, text: str) -> None:
        self.matte_panel.light_button.setEnabled(True)
        self.error(text)

    # Sessions ----------------------------------------------------------------------------
    def refresh_sessions(self) -> None:
        panel = self.session_panel
        panel.list.clear()
        for folder in list_sessions(self.session_root()):
            panel.list.addItem(folder.name)

    def _choose_session_root(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Session folder", str(self.session_root()))
        if folder:
            self.session_panel.root.setText(folder)
            self.refresh_sessions()

    def _open_selected_session(self) -> None:
        item = self.session_panel.list.currentItem()
        if item is None:
            self.error("pick a session in the list first")
            return
        self.open_session(self.session_root() / item.text())

    def open_session(self, folder) -> None:
        """Reconstruct a saved session again (on a worker); its results replace the shown ones."""
        folder = Path(folder)
        estimator = self.model.estimator
        self.info(f"reprocessing {folder.name} ...")
        self.tasks.run(lambda: reprocess_session(folder, estimator=estimator),
                       self._session_ready, lambda text: self.error(f"{folder.name}: {text}"),
                       name="sac-reprocess")

    def _session_ready(self, reprocessed) -> None:
        self.model.adopt(reprocessed)
        self._refocused = None
        self.set_depth(self.acquire_panel.depth_mm())
        self._update_results()
        self.update_matte()
        self.info(f"{reprocessed.session.folder.name}: reprocessed "
                  f"{len(reprocessed.session.plan)} steps at {reprocessed.depth_mm:g} mm")

