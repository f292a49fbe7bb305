"""The Bench page's controller (Setup dock) and the Bench menu: the bench opened on a worker
(the simulated one by rig and scene, or a bench file: ``sacapp --bench FILE``, Bench > Open
bench file, or the last one used, reopened on start), the devices dialog, and the calibration
in use (a file, the simulator's truth, or measured by the wizard).

The model gets the bench's ports and calibration (``LabModel.set_bench``,
``LabModel.set_bench_file``); the simulated bench is one bench file among others.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QAction
from PySide6.QtWidgets import QFileDialog

from engine.errors import SacError
from engine.lab.model import open_bench

BENCH_FILE = "bench_file"  # the setting holding the bench file used last


class BenchControl(QObject):
    """Drives ``panel`` (``sacapp.panes.bench.BenchPanel``) and the status bar's ``label``
    for ``window`` (its model, tasks, messages and settings); ``reference_panes`` are the
    panes showing reference-plane images (their readout in mm and scale bar follow the
    calibration). ``bench_opened()`` is emitted once the model has the new bench."""

    bench_opened = Signal()

    def __init__(self, window, panel, *, label, reference_panes):
        super().__init__(window)
        self.window, self.panel, self.model = window, panel, window.model
        self.label, self.reference_panes = label, reference_panes
        self.wizard = self.devices_dialog = None
        panel.open_button.clicked.connect(self.open_simulated)
        panel.load_button.clicked.connect(self._choose_calibration)
        panel.truth_button.clicked.connect(self.use_truth)
        panel.wizard_button.clicked.connect(lambda: self.open_wizard())

    def add_menu(self, menu_bar) -> None:
        menu = menu_bar.addMenu("&Bench")
        for text, slot in (("Open bench file...", self.choose_bench_file),
                           ("Devices...", self.open_devices_dialog)):
            action = QAction(text, self.window)
            action.triggered.connect(lambda *_, s=slot: s())
            menu.addAction(action)
        self.menu = menu

    # Opening a bench ------------------------------------------------------------------------
    def _refuse_while_running(self) -> bool:
        if self.model.running:
            self.window.error("cannot change the bench while an acquisition is running "
                              "(stop it first)")
        return self.model.running

    def open_simulated(self) -> None:
        """The simulated bench of the panel's rig and scene, built on a worker."""
        if self._refuse_while_running():
            return
        rig, scene = self.panel.rig.currentText(), self.panel.scene.currentText()
        self.window.settings.remove(BENCH_FILE)  # the simulated bench chosen: reopen it next time
        self.panel.open_button.setEnabled(False)
        self.window.info(f"opening the simulated bench {rig} / {scene} ...")
        self.window.tasks.run(lambda: (open_bench(rig, scene, render_process=True), rig, scene),
                              self.use_simulated, self._failed, name="sac-open-bench")

    def _failed(self, text: str) -> None:
        self.panel.open_button.setEnabled(True)
        self.window.error(text)

    def use_simulated(self, opened) -> None:
        """Use ``(rig, rig_name, scene_name)``: a ready simulated bench."""
        rig, rig_name, scene_name = opened
        self.panel.open_button.setEnabled(True)
        try:
            self.model.set_bench(rig, rig_name, scene_name)
        except SacError as exc:
            self.window.error(str(exc))
            return
        self.show_calibration()
        self.bench_opened.emit()
        self.label.setText(f"bench {rig_name} / {scene_name}")
        self.window.info(f"bench {rig_name} / {scene_name} ready")

    def open_bench_file(self, path) -> None:
        """Build the bench of ``path`` off the GUI thread, then use it."""
        from engine.lab.bench import open_bench_file

        if self._refuse_while_running():
            return
        path = str(Path(path))
        self.window.info(f"opening bench file {path} ...")
        self.window.tasks.run(lambda: (open_bench_file(path, render_process=True), path),
                              self._bench_file_ready, self._failed, name="sac-open-bench-file")

    def _bench_file_ready(self, result) -> None:
        opened, path = result
        try:
            self.model.set_bench_file(opened)
        except SacError as exc:
            self.window.error(str(exc))
            return
        self.window.settings.setValue(BENCH_FILE, path)
        name = f"{opened.spec.name} ({Path(path).name})"
        self.label.setText(f"bench {name}")
        if self.model.calibration is not None:
            self.show_calibration()
        else:
            self.panel.calibration_label.setText(
                "calibration: none yet (calibrate with the wizard, or load a file)")
        self.bench_opened.emit()
        self.window.info(f"bench {name} ready: projector {opened.spec.projector.adapter}, camera "
                         f"{opened.spec.camera.adapter}")

    def choose_bench_file(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Bench file", "", "Bench (*.json)")
        if path:
            self.open_bench_file(path)

    def last_bench_file(self) -> str | None:
        """The bench file used last, if it still exists (a simulated bench chosen in the bench
        panel clears it)."""
        value = self.window.settings.value(BENCH_FILE, None)
        return str(value) if value and Path(str(value)).is_file() else None

    def open_devices_dialog(self):
        """The devices dialog (non-modal), filled with what this machine has."""
        from engine.lab.bench import available_devices
        from sacapp.devices_dialog import DevicesDialog

        self.devices_dialog = DevicesDialog(self.window, available_devices())
        self.devices_dialog.show()
        return self.devices_dialog

    # The calibration ------------------------------------------------------------------------
    def show_calibration(self) -> None:
        """The calibration in use: in the panel, and the reference panes' mm."""
        cal = self.model.calibration
        for pane in self.reference_panes:
            pane.set_px_mm(cal.ref_px_mm)
        where = self.model.calibration_path or "simulator truth"
        fmt = cal.projector_format
        self.panel.calibration_label.setText(
            f"calibration: {where}\nrig {cal.rig_name}, {len(cal.cameras)} cameras, "
            f"{len(cal.projectors)} projectors, projector {fmt.shape_rc[1]}x{fmt.shape_rc[0]}")

    def load_calibration(self, path) -> bool:
        if self.window.attempt(self.model.load_calibration, path) is None:
            return False
        self.show_calibration()
        self.window.info(f"calibration {Path(path).name} loaded")
        return True

    def use_truth(self) -> None:
        if self.window.attempt(self.model.use_truth) is not None:
            self.show_calibration()

    def _choose_calibration(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.window, "Calibration file", "",
                                              "JSON (*.json)")
        if path:
            self.load_calibration(path)

    def open_wizard(self, **procedure_options):
        """The calibration wizard (non-modal, so the window keeps drawing)."""
        from sacapp.calibration_wizard import CalibrationWizard

        if not self.model.bench_open:
            self.window.error("the bench is not open yet")
            return None
        if self.model.running:
            self.window.error("cannot calibrate while an acquisition is running (stop it first)")
            return None
        self.wizard = CalibrationWizard(self.window, self, **procedure_options)
        self.wizard.show()
        return self.wizard

    # Settings -------------------------------------------------------------------------------
    def restore(self, settings) -> None:
        for combo, key, default in ((self.panel.rig, "rig", "demo"),
                                    (self.panel.scene, "scene", "soldier")):
            value = settings.value(key, default)
            if combo.findText(str(value)) >= 0:
                combo.setCurrentText(str(value))

    def save(self, settings) -> None:
        settings.setValue("rig", self.panel.rig.currentText())
        settings.setValue("scene", self.panel.scene.currentText())
