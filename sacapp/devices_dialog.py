"""The devices dialog: choose the projector and camera from what this machine has (OpenCV
cameras probed: only indices that open and give a frame are offered), edit the camera's
controls, test the pair (frame-id cards shown and captured, the last captured frame shown,
latency printed), save it as a bench file and open it in the lab."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (QComboBox, QDialog, QDialogButtonBox, QDoubleSpinBox,
                               QFileDialog, QFormLayout, QGroupBox, QHBoxLayout, QLineEdit,
                               QPlainTextEdit, QPushButton, QVBoxLayout)

from engine.lab.bench import PROJECTOR_ADAPTERS, BenchSpec, DeviceEntry, Timing, probe_opencv_cameras
from engine.errors import SacError
from engine.lab.bench import resource_names
from engine.lab.model import VERIFY_MODES
from sacapp.panes.acquire import VERIFY_TIPS
from sacapp.imaging import ImagePane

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
        self.response = QLineEdit()
        self.response.setPlaceholderText("the calibration's (or: linear, or a gamma such as 2.2)")
        self.response.setToolTip("the projector's response as the bench file states it; when "
                                 "given it wins over the calibration's measured one")
        self.camera = QComboBox()
        self.camera.addItems(["pylon", "opencv", "folder"])
        self.camera.setCurrentText("pylon" if devices["pylon"] else "opencv")
        self.device = QComboBox(editable=True)
        self.device.setToolTip("pylon: serial or model; opencv: device index, file or URL; "
                               "folder: the tethering folder")
        self._pylon = [c["serial"] for c in devices["pylon"]]
        self._pylon_error = devices["pylon_error"]
        self._opencv = None  # probe results, once probed (off the GUI thread: seconds)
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
        self.verify = QComboBox()
        self.verify.addItems(VERIFY_MODES)
        self.verify.setToolTip("How acquisitions on this bench check each capture:\n"
                               + "\n".join(VERIFY_TIPS[m] for m in VERIFY_MODES))
        self.output = QPlainTextEdit(readOnly=True)
        self.output.setPlaceholderText("Test: shows frame-id cards, captures them, prints the "
                                       "latency, late frames and a settle time")
        self.frame_pane = ImagePane("devices-frame", "Last captured frame",
                                    hint="Test shows the camera's last frame here")
        self.frame_pane.setMinimumSize(220, 200)
        self.frame_pane.setToolTip("the camera's last frame of the test, as it delivered it")
        self.camera.currentTextChanged.connect(self._camera_changed)
        self._camera_changed(self.camera.currentText())
        bench = QGroupBox("Bench")
        f = QFormLayout(bench)
        f.addRow("Rig", self.rig)
        f.addRow("Calibration", self.calibration)
        f.addRow("Settle", self.settle)
        f.addRow("Check captures", self.verify)
        proj = QGroupBox("Projector")
        f = QFormLayout(proj)
        f.addRow("Adapter", self.projector)
        f.addRow("Screen", self.screen)
        f.addRow("Response", self.response)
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
        tested = QHBoxLayout()
        tested.addWidget(self.output, 1)
        tested.addWidget(self.frame_pane, 1)
        layout = QVBoxLayout(self)
        for w in (bench, proj, cam, self.test_button):
            layout.addWidget(w)
        layout.addLayout(tested, 1)
        layout.addWidget(buttons)

    def _camera_changed(self, adapter: str) -> None:
        self.device.clear()
        if adapter == "pylon":
            self.device.addItems(self._pylon or [""])
            if not self._pylon:
                self.output.setPlainText(self._pylon_error or "no pylon camera found")
        elif adapter == "opencv":
            if self._opencv is None:
                self._opencv = []
                self.output.setPlainText("probing OpenCV cameras ...")
                self.window.tasks.run(probe_opencv_cameras, self._probed, self._probe_failed,
                                      name="sac-opencv-probe")
            self._fill_opencv()

    def _probed(self, found: list) -> None:
        self._opencv = found
        if self.camera.currentText() == "opencv":
            self._fill_opencv()
            self.output.setPlainText("OpenCV cameras: " + ("; ".join(
                f"{c['index']}: " + (f"{c['shape'][1]}x{c['shape'][0]}" if c["ok"] else c["problem"])
                for c in found) or "none found (a file, URL or device node can be typed)"))

    def _probe_failed(self, text: str) -> None:
        self.output.setPlainText(f"probing OpenCV cameras failed: {text}")

    def _fill_opencv(self) -> None:
        self.device.clear()
        self.device.addItems([str(c["index"]) for c in self._opencv if c["ok"]])

    def spec(self, *, name: str = "bench") -> BenchSpec:
        """The bench the dialog describes, named ``name`` (``SacError`` naming what is
        missing)."""
        adapter = self.camera.currentText()
        key = {"pylon": "device", "opencv": "source", "folder": "path"}[adapter]
        settings = {key: self.device.currentText().strip()}
        if adapter != "pylon" and not settings[key]:
            raise SacError(f"camera {adapter}: give the {key}")
        for control, value in (("pixel_format", self.pixel_format.currentText()),
                               ("trigger", self.trigger.currentText())):
            if value:
                settings[control] = value
        if self.exposure.value() > 0:
            settings["exposure_s"] = self.exposure.value()
        if self.gain.value() >= 0:
            settings["gain"] = self.gain.value()
        proj = self.projector.currentText()
        projector = DeviceEntry(proj, {"screen": self.screen.currentText()} if proj == "fullscreen" else {})
        response = self.response.text().strip()
        if response:
            try:
                projector.settings["response"] = "linear" if response == "linear" else \
                    {"gamma": float(response)}
            except ValueError:
                raise SacError(f"projector response {response!r}: give linear or a gamma such "
                               "as 2.2") from None
        if proj == "fullscreen" and not self.screen.currentText():
            raise SacError("no screen to put the projector window on")
        calibration = self.calibration.text().strip()
        calibration = str(Path(calibration).resolve()) if calibration else None
        return BenchSpec(name, self.rig.currentText(), calibration,
                         projector, DeviceEntry(adapter, settings),
                         Timing(settle_s=self.settle.value()), base=Path.cwd(),
                         verify=self.verify.currentText())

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
        if report.cards and report.seen == 0 and self.verify.currentText() in ("auto", "frame-id"):
            # Checked by the card, every acquisition on this bench would pause at step 0.
            self.verify.setCurrentText("brightness")
            notes = [*notes, "no frame-id card seen: Check captures set to brightness (the "
                             "camera does not see the projector's card)"]
        self.output.setPlainText("\n".join(report.lines() + [f"note: {n}" for n in notes]))
        if report.frame is not None:
            self.frame_pane.show_image(report.frame)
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
            save_bench(path, self.spec(name=Path(path).stem))  # as `sac bench new` names it
        except SacError as exc:
            self.output.setPlainText(str(exc))
            return
        self.window.bench_control.open_bench_file(path)
        self.accept()
