"""The Results tab's controller, with the Live tab's SAP and confocal panes: the SAP refocused
at the focal plane, the result images of the newest products (``engine.lab.results``), both
computed on workers (``LatestJob``), and the exports of the results, the view and a contact
sheet."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog

from engine.lab.export import export_image
from engine.lab.results import contact_sheet, export_results, result_images
from sacapp.controllers.stored import restore_levels, save_levels
from sacapp.tasks import LatestJob


def _result_images(products, refocused):
    return (products, refocused), result_images(products, refocused_sap=refocused)


class ResultsControl:
    """Drives ``tab`` (``sacapp.panes.results.ResultsTab``) and the Live tab's ``focus`` and
    ``confocal`` panes for ``window`` (its model, tasks, messages and draw queue)."""

    def __init__(self, window, tab, *, focus, confocal):
        self.window, self.tab, self.model = window, tab, window.model
        self.focus, self.confocal = focus, confocal
        self.refocused = None  # the SAP at the focal plane (``engine.lab`` Estimate), or None
        self._results = {}  # name -> image of the products shown
        self._results_for = None  # (products, refocused) they were computed from
        self.refocus_job = LatestJob(window.tasks, lambda plane: self.model.refocused_sap(plane),
                                     self._refocus_ready, window.error, name="sac-refocus")
        self.results_job = LatestJob(window.tasks, _result_images, self._results_ready,
                                     window.error, name="sac-results")
        tab.choice.currentTextChanged.connect(lambda *_: self._draw_results())
        tab.compare_choice.currentTextChanged.connect(lambda *_: self._draw_results())
        tab.export_button.triggered.connect(self._choose_export)
        tab.view_button.triggered.connect(self._choose_view_export)
        tab.sheet_button.triggered.connect(self._choose_contact_sheet)

    # Refocusing and the result images -------------------------------------------------------
    def refocus(self, focal_plane) -> None:
        """Refocus the SAP at ``focal_plane`` on a worker (0.1-0.2 s; a drag is coalesced
        into the newest plane), if there are floodlit views."""
        if self.model.can_refocus:
            self.refocus_job.submit(focal_plane)

    def _refocus_ready(self, refocused) -> None:
        self.refocused = refocused
        self.window.images.draw(self.focus, refocused.image)
        self.update()

    def products_changed(self, new_floodlit: bool, focal_plane) -> None:
        """New products (of an acquisition or a session): refocus where the floodlit views
        are new or nothing is refocused yet, and ask for their result images."""
        if new_floodlit:
            self.refocused = None
        if self.refocused is None:
            self.refocus(focal_plane)
        self.update()

    def update(self) -> None:
        """Ask for the result images of the current products and refocused SAP."""
        if self.model.products is not None:
            self.results_job.submit(self.model.products, self.refocused)

    def current(self) -> dict:
        """The result images shown (computed on a worker for the newest products and SAP)."""
        return self._results

    def _results_ready(self, result) -> None:
        self._results_for, self._results = result
        names = list(self._results)
        tab = self.tab
        for combo, prefer in ((tab.choice, "+ SAP"), (tab.compare_choice, "floodlit")):
            current = combo.currentText()
            if names != [combo.itemText(i) for i in range(combo.count())]:
                combo.blockSignals(True)
                combo.clear()
                combo.addItems(names)
                pick = current if current in names else next(n for n in names if prefer in n)
                combo.setCurrentText(pick)
                combo.blockSignals(False)
        self._draw_results()

    def _draw_results(self) -> None:
        images, tab = self._results, self.tab
        live = next((name for name in images if "+ SAP" in name), None)  # the Live tab's
        for name, view in ((tab.choice.currentText(), tab.view),
                           (tab.compare_choice.currentText(), tab.compare),
                           (live, self.confocal)):
            if name in images:
                view.title.setText(name)
                self.window.images.draw(view, images[name])

    # Exports --------------------------------------------------------------------------------
    def export_all(self, folder, suffix: str | None = None) -> list[Path]:
        """Every result image into ``folder`` (TIFF keeps the values)."""
        window = self.window
        suffix = suffix or self.tab.export_format.currentText()
        cal = self.model.calibration
        written = window.attempt(export_results, self.current(), folder, suffix=suffix,
                                 ref_px_mm=None if cal is None else cal.ref_px_mm)
        if written:
            window.info(f"{len(written)} results written to {folder}")
        return written or []

    def export_view(self, path) -> Path | None:
        """The left result image as shown: PNG from its black to its white level."""
        view, window = self.tab.view, self.window
        if view.data is None:
            window.error("nothing to export yet: run an acquisition or open a session")
            return None
        lo, hi = view.levels()
        written = window.attempt(export_image, path, view.data, black=lo, white=hi)
        if written:
            window.info(f"view written to {written}")
        return written

    def export_contact_sheet(self, path) -> Path | None:
        window, view = self.window, self.tab.view
        levels = {self.tab.choice.currentText(): tuple(view.levels() or ())}
        levels = {k: v for k, v in levels.items() if v}
        # the results are reference-plane images: the scale bar's mm are the result pane's
        sheet = window.attempt(contact_sheet, self.current(), levels=levels,
                               ref_px_mm=view.px_mm)
        if sheet is None:
            return None
        written = window.attempt(export_image, path, sheet, black=0.0, white=255.0)
        if written:
            window.info(f"contact sheet of {len(self.current())} results written to {written}")
        return written

    def _choose_export(self) -> None:
        folder = QFileDialog.getExistingDirectory(self.tab, "Export results to")
        if folder:
            self.export_all(folder)

    def _choose_view_export(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.tab, "Export the view", "view.png",
                                              "PNG (*.png)")
        if path:
            self.export_view(path)

    def _choose_contact_sheet(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self.tab, "Contact sheet", "contact-sheet.png",
                                              "PNG (*.png)")
        if path:
            self.export_contact_sheet(path)

    def restore(self, settings) -> None:
        restore_levels(settings, self.tab.view, "levels/result")

    def save(self, settings) -> None:
        save_levels(settings, self.tab.view, "levels/result")
