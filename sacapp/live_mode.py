"""Live mode in the lab window (a mixin of ``MainWindow``): the camera streams while the
projector shows flood, black, the frame-id card or a focus target; the newest frame is drawn
with its clipped pixels in red, a bar per mirror region shows its focus measure, and the
status line gives frames per second, clipped pixels and the brightest code."""

from __future__ import annotations

from engine.errors import SacError
from engine.lab.framing import clipped_overlay, framing_stats
from engine.lab.live import display_frame


class LiveModeMixin:
    def _wire_live_mode(self) -> None:
        panel = self.live_mode_panel
        panel.start_button.toggled.connect(self._live_toggled)
        panel.frame.currentTextChanged.connect(self._live_frame_changed)
        panel.exposure.valueChanged.connect(lambda v: self._live_controls(exposure_s=v))
        panel.gain.valueChanged.connect(lambda v: self._live_controls(gain=v))

    def show_camera_controls(self) -> None:
        """The camera's exposure and gain in the fields (they showed the fields' minimum,
        0.0001 s, until streaming started)."""
        controls = self.attempt(self.model.camera_controls)
        if controls is None:
            return
        panel = self.live_mode_panel
        for box, value in zip((panel.exposure, panel.gain), controls):
            if value is not None:
                box.blockSignals(True)
                box.setValue(float(value))
                box.blockSignals(False)

    def _live_toggled(self, on: bool) -> None:
        panel = self.live_mode_panel
        panel.start_button.setText("Stop live" if on else "Start live")
        if not on:
            self.model.stop_live()
            panel.status.setText("not streaming")
            return
        try:
            stream = self.model.start_live(panel.frame.currentText())
        except SacError as exc:
            panel.start_button.setChecked(False)
            self.error(str(exc))
            return
        self.show_camera_controls()
        self._live_regions = self.model.live_regions()
        self._live_white = self.white_level()
        self.info(f"live mode: {panel.frame.currentText()} on the projector")
        return stream

    def white_level(self) -> int:
        """The camera's white level: from its pixel format (Mono12: 4095), else the
        calibration's camera format."""
        digits = "".join(ch for ch in str(self.model.camera_pixel_format()) if ch.isdigit())
        if digits:
            return 2 ** int(digits) - 1
        cal = self.model.calibration
        return cal.camera_format.saturation_level if cal is not None else 65535

    def _live_frame_changed(self, kind: str) -> None:
        if self.model.live is not None:
            try:
                self.model.live.show(self.model.live_mode_frame(kind))
            except SacError as exc:
                self.error(str(exc))

    def _live_controls(self, **controls) -> None:
        if self.model.live is not None:
            self.model.live.set_controls(**controls)

    def _refresh_live_mode(self) -> None:
        stream = self.model.live
        if stream is None:
            return
        panel = self.live_mode_panel
        if stream.error:
            self.error(stream.error)
            panel.start_button.setChecked(False)
            return
        while stream.notes:
            self.error(stream.notes.pop(0))
        captured = stream.frames.take()
        if captured is None:
            return
        stats = framing_stats(captured.image, self._live_regions, white_level=self._live_white)
        view = clipped_overlay(display_frame(captured.image), white_level=self._live_white)
        self._pending[panel.image] = lambda v=view: v
        panel.show_focus(stats.focus)
        fps = stream.rate.fps
        panel.status.setText(f"{'--' if fps is None else f'{fps:.1f}'} frames/s, "
                             f"{stats.clipped} clipped px ({100 * stats.clipped_fraction:.2f} %), "
                             f"brightest {stats.brightest} of {self._live_white}; exposure "
                             f"{captured.exposure_s:g} s")
