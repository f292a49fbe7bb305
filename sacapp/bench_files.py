"""Bench files in the lab window (a mixin of ``MainWindow``): open one (``sacapp --bench
FILE``, File > Open bench file, or the last one used, reopened on start) and show its devices.

The model gets the bench's ports and calibration (``LabModel.set_bench_file``); the simulated
bench is one bench file among others.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QFileDialog

from engine.errors import SacError

SETTING = "bench_file"


class BenchFileMixin:
    def add_bench_menu(self) -> None:
        from PySide6.QtGui import QAction

        menu = self.menuBar().addMenu("&Bench")
        action = QAction("Open bench file...", self)
        action.triggered.connect(lambda *_: self.choose_bench_file())
        menu.addAction(action)
        devices = QAction("Devices...", self)
        devices.triggered.connect(lambda *_: self.open_devices_dialog())
        menu.addAction(devices)
        self.bench_menu = menu

    def open_devices_dialog(self):
        """The devices dialog (non-modal), filled with what this machine has."""
        from engine.lab.bench import available_devices
        from sacapp.devices_dialog import DevicesDialog

        dialog = DevicesDialog(self, available_devices())
        dialog.show()
        self.devices_dialog = dialog
        return dialog

    def open_bench_file(self, path) -> None:
        """Build the bench of ``path`` off the GUI thread, then use it."""
        from engine.lab.bench import open_bench_file

        if self.model.running:
            self.error("cannot change the bench while an acquisition is running (stop it first)")
            return
        path = str(Path(path))
        self.info(f"opening bench file {path} ...")
        self.tasks.run(lambda: (open_bench_file(path, render_process=True), path), self._bench_file_ready,
                       self._bench_failed, name="sac-open-bench-file")

    def _bench_file_ready(self, result) -> None:
        opened, path = result
        try:
            self.model.set_bench_file(opened)
        except SacError as exc:
            self.error(str(exc))
            return
        self.settings.setValue(SETTING, path)
        name = f"{opened.spec.name} ({Path(path).name})"
        self.bench_label.setText(f"bench {name}")
        if self.model.calibration is not None:
            self.show_calibration()
            self.set_pattern_settings(self.pattern_panel.settings())
        else:
            self.bench_panel.calibration_label.setText(
                "calibration: none yet (calibrate with the wizard, or load a file)")
        self.projector_control.refresh_screens()
        self.show_verify()
        self.live_mode_control.show_camera_controls()
        self.info(f"bench {name} ready: projector {opened.spec.projector.adapter}, camera "
                  f"{opened.spec.camera.adapter}")

    def choose_bench_file(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Bench file", "", "Bench (*.json)")
        if path:
            self.open_bench_file(path)

    def last_bench_file(self) -> str | None:
        """The bench file used last, if it still exists (a simulated bench chosen in the bench
        panel clears it)."""
        value = self.settings.value(SETTING, None)
        return str(value) if value and Path(str(value)).is_file() else None
