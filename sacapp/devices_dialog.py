"""The devices dialog: choose the projector and camera from what this machine has, edit the
camera's controls, test the pair (frame-id cards shown and captured, latency printed), save it
as a bench file and open it in the lab."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox,
                               QFileDialog, QFormLayout, QGroupBox, QLineEdit, QPlainTextEdit,
                               QPushButton, QVBoxLayout)

from engine.lab.bench import PROJECTOR_ADAPTERS, BenchSpec, DeviceEntry, Timing
from engine.errors import SacError
from engine.lab.bench import resource_names

TRIGGERS = ("software", "free", "line1", "line2", "line3")
FORMATS = ("", "Mono8", "Mono10", "Mono12", "Mono16", "BayerRG8", "BayerRG12", "BayerGB8",
           "BayerGR8", "BayerBG8")


class DevicesDialog(QDialog):
    """Build a ``BenchSpec`` from choices; ``window`` is the lab window (tasks, bench files)."""

    def __init__(self, window, devices: dict):
        super().__init__(window)
        self.window = window
        self.setWindowTitle("Devices")
        self.rig = QComboBox()
        self.rig.addItems(resource_names("rigs"))
        self.rig.setCurrentText(window.model.rig_name if window.model.rig_name in
                                resource_names("rigs") else "demo")
        self.calibration = QLineEdit()
        self.calibration.setPlaceholderText("calibration JSON (none: calibrate with the wizard)")
        self.projector = QComboBox()
        self.projector.addItems([a for a in PROJECTOR_ADAPTERS if a != "simulated"])
        self.projector.setCurrentText("fullscreen")
        self.screen = QComboBox()
        self.screen.addItems([f"{n}" for n, _ in devices["screens"]])
        self.screen.setToolTip("; ".join(f"{n} {w}x{h}" for n, (w, h) in devices["screens"])
                               or devices["screens_error"])
        self.camera = QComboBox()
        self.camera.addItems(["pylon", "opencv", "folder"])
        self.camera.setCurrentText("pylon" if devices["pylon"] else "opencv")
        self.device = QComboBox(editable=True)
        self.device.setToolTip("pylon: serial or model; opencv: device index, file or URL; "
                               "folder: the tethering folder")
        self._pylon = [c["serial"] for c in devices["pylon"]]
        self._pylon_error = devices["pylon_error"]
        self.pixel_format = QComboBox(editable=True)
        self.pixel_format.addItems(FORMATS)
        self.trigger = QComboBox()
        self.trigger.addItems(("",) + TRIGGERS)
        self.exposure = QDoubleSpinBox(decimals=4, minimum=0.0, maximum=10.0, singleStep=0.005,
                                       specialValueText="camera's own")
        self.exposure.setSuffix(" s")
        self.gain = QDoubleSpinBox(decimals=2, minimum=-1.0, maximum=1000.0,
                                   specialValueText="camera's own", value=-1.0)
        self.settle = QDoubleSpinBox(decimals=3, minimum=0.0, maximum=10.0, singleStep=0.01)
        self.settle.setSuffix(" s")
        self.output = QPlainTextEdit(readOnly=True)
        self.output.setPlaceholderText("Test: shows frame-id cards, captures them, prints the "
                                       "latency, late frames and a settle time")
        self.camera.currentTextChanged.connect(self._camera_changed)
        self._camera_changed(self.camera.currentText())
        bench = QGroupBox("Bench")
        f = QFormLayout(bench)
        f.addRow("Rig", self.rig)
        f.addRow("Calibration", self.calibration)
        f.addRow("Settle", self.settle)
        proj = QGroupBox("Projector")
        f = QFormLayout(proj)
        f.addRow("Adapter", self.projector)
        f.addRow("Screen", self.screen)
        cam = QGroupBox("Camera")
        f = QFormLayout(cam)
        for label, widget in (("Adapter", self.camera), ("Device", self.device),
                              ("Pixel format", self.pixel_format), ("Trigger", self.trigger),
                              ("Exposure", self.exposure), ("Gain", self.gain)):
            f.addRow(label, widget)
        self.test_button = QPushButton("Test")
        self.test_button.clicked.connect(self.test)
        buttons = QDialogButtonBox()
        self.save_button = buttons.addButton("Save and open...", QDialogButtonBox.ButtonRole.AcceptRole)
        self.save_button.clicked.connect(self.save)
        buttons.addButton(QDialogButtonBox.StandardButton.Close).clicked.connect(self.reject)
        layout = QVBoxLayout(self)
        for w in (bench, proj, cam, self.test_button, self.output, buttons):
            layout.addWidget(w)

    def _camera_changed(self, adapter: str) -> None:
        self.device.clear()
        if adapter == "pylon":
            self.device.addItems(self._pylon or [""])
            if not self._pylon:
                self.output.setPlainText(self._pylon_error or "no pylon camera found")
        elif adapter == "opencv":
            self.device.addItems(["0", "1", "2"])

    def spec(self) -> BenchSpec:
        """The bench the dialog describes (``SacError`` naming what is missing)."""
        adapter = self.camera.currentText()
        key = {"pylon": "device", "opencv": "source", "folder": "path"}[adapter]
        settings = {key: self.device.currentText().strip()}
        if adapter != "pylon" and not settings[key]:
            raise SacError(f"camera {adapter}: give the {key}")
        for name, value in (("pixel_format", self.pixel_format.currentText()),
                            ("trigger", self.trigger.currentText())):
            if value:
                settings[name] = value
        if self.exposure.value() > 0:
            settings["exposure_s"] = self.exposure.value()
        if self.gain.value() >= 0:
            settings["gain"] = self.gain.value()
        proj = self.projector.currentText()
        projector = DeviceEntry(proj, {"screen": self.screen.currentText()} if proj == "fullscreen" else {})
        if proj == "fullscreen" and not self.screen.currentText():
            raise SacError("no screen to put the projector window on")
        calibration = self.calibration.text().strip()
        calibration = str(Path(calibration).resolve()) if calibration else None
        return BenchSpec("bench", self.rig.currentText(), calibration,
                         projector, DeviceEntry(adapter, settings),
                         Timing(settle_s=self.settle.value()), base=Path.cwd())

    def test(self) -> None:
        from engine.lab.bench import check_bench_file

        try:
            spec = self.spec()
        except SacError as exc:
            self.output.setPlainText(str(exc))
            return
        self.test_button.setEnabled(False)
        self.output.setPlainText("testing ...")
        self.window.tasks.run(lambda: check_bench_file(spec, cards=3), self._tested,
                              self._test_failed, name="sac-devices-test")

    def _tested(self, result) -> None:
        report, notes = result
        self.test_button.setEnabled(True)
        self.output.setPlainText("\n".join(report.lines() + [f"note: {n}" for n in notes]))
        if report.recommended_settle_s > self.settle.value():
            self.settle.setValue(report.recommended_settle_s)

    def _test_failed(self, text: str) -> None:
        self.test_button.setEnabled(True)
        self.output.setPlainText(text)

    def save(self) -> None:
        from engine.lab.bench import save_bench

        path, _ = QFileDialog.getSaveFileName(self, "Save bench file", "bench.json", "Bench (*.json)")
        if not path:
            return
        try:
            save_bench(path, self.spec())
        except SacError as exc:
            self.output.setPlainText(str(exc))
            return
        self.window.open_bench_file(path)
        self.accept()
