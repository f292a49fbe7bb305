"""The main window's results, matte, pattern-preview, sweep and session actions (a mixin of
``MainWindow``).

Every image comes from ``engine.lab``: ``result_images`` of the model's products, the
model's matte, its relighting, ``reprocess_session``; all of them are computed on workers
(``LatestJob``), the GUI thread only draws.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PySide6.QtWidgets import QFileDialog

from engine.lab.export import export_image
from engine.lab.sessions import list_sessions, reprocess_session
from engine.lab.results import contact_sheet, export_results, result_images
from engine.lab.sweep_view import open_sweep
from sacapp import imaging
from sacapp.tasks import LatestJob


class ResultsMixin:
    def wire_results(self) -> None:
        self._results = {}  # name -> image of the products shown
        self._results_for = None  # (products, refocused) they were computed from
        self.results_job = LatestJob(self.tasks, self._compute_results, self._results_ready,
                                     self.error, name="sac-results")
        self.matte_job = LatestJob(self.tasks, lambda lo, hi, inv: self.model.matte(
            lo=lo, hi=hi, inverse=inv), lambda alpha: self._draw(self.matte_panel.preview, alpha),
            self.error, name="sac-matte")
        self.pattern_job = LatestJob(
            self.tasks, lambda trial, settings, plane: self.model.pattern_preview(
                trial, settings=settings, focal_plane=plane),
            self._pattern_ready, lambda text: None, name="sac-pattern-preview")
        rt = self.results_tab
        rt.choice.currentTextChanged.connect(lambda *_: self._draw_result())
        rt.compare_choice.currentTextChanged.connect(lambda *_: self._draw_result())
        rt.export_button.triggered.connect(self._choose_export)
        rt.view_button.triggered.connect(self._choose_view_export)
        rt.sheet_button.triggered.connect(self._choose_contact_sheet)
        self.sweep_tab.open_button.clicked.connect(self._choose_sweep)

    # Results -------------------------------------------------------------------------------
    @staticmethod
    def _compute_results(products, refocused):
        return (products, refocused), result_images(products, refocused_sap=refocused)

    def current_results(self) -> dict:
        """The result images shown (computed on a worker for the newest products and SAP)."""
        return self._results

    def _update_results(self) -> None:
        """Ask for the result images of the current products and refocused SAP."""
        if self.model.products is not None:
            self.results_job.submit(self.model.products, self._refocused)

    def _results_ready(self, result) -> None:
        self._results_for, self._results = result
        names = list(self._results)
        rt = self.results_tab
        for combo, prefer in ((rt.choice, "+ SAP"), (rt.compare_choice, "floodlit")):
            current = combo.currentText()
            if names != [combo.itemText(i) for i in range(combo.count())]:
                combo.blockSignals(True)
                combo.clear()
                combo.addItems(names)
                pick = current if current in names else next(n for n in names if prefer in n)
                combo.setCurrentText(pick)
                combo.blockSignals(False)
        self._draw_result()

    def _draw_result(self) -> None:
        images, rt = self._results, self.results_tab
        live = next((name for name in images if "+ SAP" in name), None)  # the Live tab's
        for name, view in ((rt.choice.currentText(), rt.view),
                           (rt.compare_choice.currentText(), rt.compare),
                           (live, self.live_tab.confocal)):
            if name in images:
                view.title.setText(name)
                self._draw(view, images[name])

    def export_all(self, folder, suffix: str | None = None) -> list[Path]:
        suffix = suffix or self.export_format.currentText()
        cal = self.model.calibration
        written = self.attempt(export_results, self.current_results(), folder, suffix=suffix,
                               ref_px_mm=None if cal is None else cal.ref_px_mm)
        if written:
            self.info(f"{len(written)} results written to {folder}")
        return written or []

    def export_view(self, path) -> Path | None:
        """The left result image as shown: PNG from its black to its white level."""
        view = self.result_view
        if view.data is None:
            self.error("nothing to export yet: run an acquisition or open a session")
            return None
        lo, hi = view.levels()
        written = self.attempt(export_image, path, view.data, black=lo, white=hi)
        if written:
            self.info(f"view written to {written}")
        return written

    def export_contact_sheet(self, path) -> Path | None:
        levels = {self.result_choice.currentText(): tuple(self.result_view.levels() or ())}
        levels = {k: v for k, v in levels.items() if v}
        # the results are reference-plane images: the scale bar's mm are the result pane's
        sheet = self.attempt(contact_sheet, self.current_results(), levels=levels,
                             ref_px_mm=self.result_view.px_mm)
        if sheet is None:
            return None
        written = self.attempt(export_image, path, sheet, black=0.0, white=255.0)
        if written:
            self.info(f"contact sheet of {len(self.current_results())} results written to {written}")
        return written

    def _choose_export(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Export results to")
        if folder:
            self.export_all(folder)

    def _choose_view_export(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Export the view", "view.png", "PNG (*.png)")
        if path:
            self.export_view(path)

    def _choose_contact_sheet(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Contact sheet", "contact-sheet.png",
                                              "PNG (*.png)")
        if path:
            self.export_contact_sheet(path)

    # Patterns ------------------------------------------------------------------------------
    def update_pattern_preview(self) -> None:
        if self.model.bench_open and self.model.calibration is not None:
            self.pattern_job.submit(self.pattern_panel.trial.value(), self.pattern_panel.settings(),
                                    self.acquire_panel.focal_plane())

    def _pattern_ready(self, result) -> None:
        pattern, frame = result
        self.pattern_panel.pattern_view.show_image(pattern)
        self.pattern_panel.frame_view.show_image(frame)

    # Matte -------------------------------------------------------------------------------
    def current_matte(self) -> np.ndarray | None:
        mp = self.matte_panel
        return self.model.matte(lo=mp.lo.value(), hi=mp.hi.value(), inverse=mp.inverse.isChecked())

    def update_matte(self) -> None:
        if self.model.products is None:
            return
        mp = self.matte_panel
        self.matte_job.submit(mp.lo.value(), mp.hi.value(), mp.inverse.isChecked())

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

    # Sweeps ------------------------------------------------------------------------------
    def open_sweep(self, folder) -> None:
        folder = Path(folder)
        self.tasks.run(lambda: open_sweep(folder), self._sweep_ready,
                       lambda text: self.error(f"{folder.name}: {text}"), name="sac-sweep")

    def _sweep_ready(self, sweep) -> None:
        cal = self.model.calibration
        self.sweep_tab.show_sweep(sweep, px_mm=None if cal is None else cal.ref_px_mm)
        self.tabs.setCurrentWidget(self.sweep_tab)
        self.info(f"sweep {sweep.folder.name}: {len(sweep.depths_mm)} depths")

    def _choose_sweep(self) -> None:
        folder = QFileDialog.getExistingDirectory(self, "Sweep folder", str(self.session_root()))
        if folder:
            self.open_sweep(folder)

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
        self.set_focal_plane(self.acquire_panel.focal_plane())
        self._update_results()
        self.update_matte()
        self.info(f"{reprocessed.session.folder.name}: reprocessed "
                  f"{len(reprocessed.session.plan)} steps at {reprocessed.focal_plane.describe()}")
