"""The Patterns page's controller (Setup dock): the panel's settings checked on a worker (a
large design takes a while: ``engine.lab.patterns``) and adopted with their figures unless
the operator has changed them again meanwhile, and the preview of a trial's pattern and
projector frame at the focal plane."""

from __future__ import annotations

import json

from PySide6.QtCore import QTimer

from engine.lab.patterns import PatternSettings, design_settings, metric_rows
from sacapp.tasks import LatestJob


class PatternControl:
    """Drives ``panel`` (``sacapp.panes.patterns.PatternPanel``) for ``window`` (its model,
    tasks and messages); ``focal_plane()`` is the Acquisition dock's plane."""

    def __init__(self, window, panel, *, focal_plane):
        self.window, self.panel, self.model = window, panel, window.model
        self.focal_plane = focal_plane
        self._request = None  # the settings checked last
        # Typing in a spin box changes it per keystroke: check once the operator pauses.
        self._timer = QTimer(window, singleShot=True, interval=150)
        self._timer.timeout.connect(self.check_panel)
        panel.changed.connect(lambda *_: self._timer.start())
        panel.trial_changed.connect(lambda *_: self.update_preview())
        self.preview_job = LatestJob(
            window.tasks, lambda trial, settings, plane: self.model.pattern_preview(
                trial, settings=settings, focal_plane=plane),
            self._preview_ready, lambda text: None, name="sac-pattern-preview")

    @property
    def idle(self) -> bool:
        """No edit waiting to be checked."""
        return not self._timer.isActive()

    def bench_opened(self) -> None:
        """A new bench: its calibration's figures for the panel's settings (none before a
        calibration)."""
        if self.model.calibration is not None:
            self.check_panel()

    def check_panel(self) -> None:
        """Check the panel's settings (the bench just opened, or the operator paused)."""
        self.set_settings(self.panel.settings())

    def set_settings(self, settings: PatternSettings) -> None:
        """Check ``settings`` on a worker and adopt them with their figures, unless the
        operator has changed them again meanwhile."""
        self._request = settings
        self.panel.status.setText("computing the pattern figures ...")

        def check():  # the designed family is designed for the calibration first
            designed = design_settings(settings, self.model.calibration)
            return designed, self.model.check_settings(designed)

        self.window.tasks.run(check, lambda done: self._checked(settings, *done),
                              lambda text: self._refused(settings, text), name="sac-patterns")

    def _checked(self, settings: PatternSettings, designed: PatternSettings,
                 summary: dict) -> None:
        if settings != self._request:
            return
        self.model.adopt_settings(designed)
        self.panel.show_metrics(metric_rows(summary, designed),
                                trials=int(summary.get("trials", 1)))
        self.update_preview()

    def _refused(self, settings: PatternSettings, text: str) -> None:
        if settings != self._request:
            return
        self.panel.show_problem(text)
        self.window.error(text)

    def update_preview(self, *_) -> None:
        """Recompose the chosen trial's pattern and projector frame (on a worker)."""
        if self.model.bench_open and self.model.calibration is not None:
            self.preview_job.submit(self.panel.trial.value(), self.panel.settings(),
                                    self.focal_plane())

    def _preview_ready(self, result) -> None:
        pattern, frame = result
        self.panel.pattern_view.show_image(pattern)
        self.panel.frame_view.show_image(frame)

    def restore(self, settings) -> None:
        try:
            pattern = json.loads(str(settings.value("pattern", "{}")))
        except ValueError:
            pattern = {}
        self.panel.set_settings(PatternSettings.from_dict(pattern))

    def save(self, settings) -> None:
        settings.setValue("pattern", json.dumps(self.panel.settings().to_dict()))
