"""The main window's bench, calibration and pattern actions (a mixin of ``MainWindow``):
the bench built on a worker, calibrations loaded, taken from the truth or measured by the
wizard, pattern settings checked on a worker and adopted with their figures."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog

from engine.errors import SacError
from engine.lab.model import open_bench
from engine.lab.patterns import PatternSettings, design_settings, metric_rows


class BenchMixin:
    # Bench, calibration, patterns -----------------------------------------------------------
    def open_bench(self) -> None:
        if self.model.running:
            self.error("cannot change the bench while an acquisition is running (stop it first)")
            return
        rig, scene = self.bench_panel.rig.currentText(), self.bench_panel.scene.currentText()
        self.settings.remove("bench_file")  # the simulated bench chosen: reopen it next time
        self.bench_panel.open_button.setEnabled(False)
        self.info(f"opening the simulated bench {rig} / {scene} ...")
        self.tasks.run(lambda: (open_bench(rig, scene, render_process=True), rig, scene),
                       self._bench_ready, self._bench_failed, name="sac-open-bench")

    def _bench_failed(self, text: str) -> None:
        self.bench_panel.open_button.setEnabled(True)
        self.error(text)

    def _bench_ready(self, result) -> None:
        rig, rig_name, scene_name = result
        self.bench_panel.open_button.setEnabled(True)
        try:
            self.model.set_bench(rig, rig_name, scene_name)
        except SacError as exc:
            self.error(str(exc))
            return
        self.show_calibration()
        self.set_pattern_settings(self.pattern_panel.settings())
        self.projector_control.refresh_screens()
        self.show_verify()
        self.live_mode_control.show_camera_controls()
        self.bench_label.setText(f"bench {rig_name} / {scene_name}")
        self.info(f"bench {rig_name} / {scene_name} ready")

    def show_verify(self) -> None:
        """The capture check of the bench just opened (its file's, else auto)."""
        combo = self.acquire_panel.verify
        combo.blockSignals(True)
        combo.setCurrentText(self.model.verify)
        combo.blockSignals(False)

    def show_calibration(self) -> None:
        cal = self.model.calibration
        # Reference-plane images: readout in mm and a scale bar.
        for pane in (self.focus_view, self.result_view, self.compare_view, self.live_tab.confocal,
                     self.matte_panel.preview, self.matte_panel.lit,
                     self.pattern_panel.pattern_view):
            pane.set_px_mm(cal.ref_px_mm)
        where = self.model.calibration_path or "simulator truth"
        fmt = cal.projector_format
        self.bench_panel.calibration_label.setText(
            f"calibration: {where}\nrig {cal.rig_name}, {len(cal.cameras)} cameras, "
            f"{len(cal.projectors)} projectors, projector {fmt.shape_rc[1]}x{fmt.shape_rc[0]}")

    def load_calibration(self, path) -> bool:
        if self.attempt(self.model.load_calibration, path) is None:
            return False
        self.show_calibration()
        self.info(f"calibration {Path(path).name} loaded")
        return True

    def use_truth(self) -> None:
        if self.attempt(self.model.use_truth) is not None:
            self.show_calibration()

    def _choose_calibration(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Calibration file", "", "JSON (*.json)")
        if path:
            self.load_calibration(path)

    def open_wizard(self, **procedure_options):
        """The calibration wizard (non-modal, so the window keeps drawing)."""
        from sacapp.calibration_wizard import CalibrationWizard
        if not self.model.bench_open:
            self.error("the bench is not open yet")
            return None
        if self.model.running:
            self.error("cannot calibrate while an acquisition is running (stop it first)")
            return None
        self.wizard = CalibrationWizard(self, **procedure_options)
        self.wizard.show()
        return self.wizard

    def set_pattern_settings(self, settings: PatternSettings) -> None:
        """Check the panel's settings on a worker (a large design takes a while) and adopt
        them with their figures, unless the operator has changed them again meanwhile."""
        self._pattern_request = settings
        self.pattern_panel.status.setText("computing the pattern figures ...")
        def check():  # the designed family is designed for the calibration first
            designed = design_settings(settings, self.model.calibration)
            return designed, self.model.check_settings(designed)

        self.tasks.run(check, lambda done: self._pattern_checked(settings, *done),
                       lambda text: self._pattern_refused(settings, text), name="sac-patterns")

    def _pattern_checked(self, settings: PatternSettings, designed: PatternSettings,
                         summary: dict) -> None:
        if settings != self._pattern_request:
            return
        self.model.adopt_settings(designed)
        self.pattern_panel.show_metrics(metric_rows(summary, designed),
                                        trials=int(summary.get("trials", 1)))
        self.update_pattern_preview()

    def _pattern_refused(self, settings: PatternSettings, text: str) -> None:
        if settings != self._pattern_request:
            return
        self.pattern_panel.show_problem(text)
        self.error(text)

    def _estimator_changed(self, name: str) -> None:
        if self.model.set_estimator(name):
            # Recomputed off this thread; the refresh picks the result up.
            self.tasks.run(self.model.recompute_products, lambda _: None, self.error,
                           name="sac-products")
