"""The Live mode page's controller: the camera streams (on the model's device lease) while
the projector shows flood, black, the frame-id card or a focus target; the newest frame is
drawn with its clipped pixels in red, a bar per mirror region shows its focus measure, and
the status line gives frames per second, clipped pixels and the brightest code."""

from __future__ import annotations

from engine.errors import SacError
from engine.lab.framing import clipped_overlay, framing_stats
from engine.lab.live import display_frame
from sacapp.controllers.toggle import toggle_stream


class LiveModeControl:
    """Drives ``panel`` (``sacapp.panes.live_mode.LiveModePanel``) for ``window``: uses its
    model, messages and draw queue."""

    def __init__(self, window, panel):
        self.window, self.panel, self.model = window, panel, window.model
        self.regions, self.white = [], 65535
        panel.start_button.toggled.connect(self.toggle)
        panel.frame.currentTextChanged.connect(self.frame_changed)
        panel.exposure.valueChanged.connect(lambda v: self.set_controls(exposure_s=v))
        panel.gain.valueChanged.connect(lambda v: self.set_controls(gain=v))

    def show_camera_controls(self) -> None:
        """The camera's exposure and gain in the fields (they showed the fields' minimum,
        0.0001 s, until streaming started)."""
        controls = self.window.attempt(self.model.camera_controls)
        if controls is None:
            return
        panel = self.panel
        for box, value in zip((panel.exposure, panel.gain), controls):
            if value is not None:
                box.blockSignals(True)
                box.setValue(float(value))
                box.blockSignals(False)

    def toggle(self, on: bool):
        panel = self.panel
        return toggle_stream(on, panel.start_button, panel.status,
                             labels=("Start live", "Stop live"), start=self._start,
                             stop=self.model.stop_live, stopped="not streaming")

    def _start(self):
        stream = self.window.attempt(self.model.start_live, self.panel.frame.currentText())
        if stream is not None:
            self.show_camera_controls()
            self.regions = self.model.live_regions()
            self.white = self.model.camera_white_level()
            self.window.info(f"live mode: {self.panel.frame.currentText()} on the projector")
        return stream

    def frame_changed(self, kind: str) -> None:
        if self.model.live is not None:
            try:
                self.model.live.show(self.model.live_mode_frame(kind))
            except SacError as exc:
                self.window.error(str(exc))

    def set_controls(self, **controls) -> None:
        if self.model.live is not None:
            self.model.live.set_controls(**controls)

    def refresh(self) -> None:
        stream = self.model.live
        if stream is None:
            return
        panel = self.panel
        if stream.error:
            self.window.error(stream.error)
            panel.start_button.setChecked(False)
            return
        while stream.notes:
            self.window.error(stream.notes.pop(0))
        captured = stream.frames.take()
        if captured is None:
            return
        stats = framing_stats(captured.image, self.regions, white_level=self.white)
        view = clipped_overlay(display_frame(captured.image), white_level=self.white)
        self.window.images.queue(panel.image, view)
        panel.show_focus(stats.focus)
        fps = stream.rate.fps
        panel.status.setText(f"{'--' if fps is None else f'{fps:.1f}'} frames/s, "
                             f"{stats.clipped} clipped px ({100 * stats.clipped_fraction:.2f} %), "
                             f"brightest {stats.brightest} of {self.white}; exposure "
                             f"{captured.exposure_s:g} s")
