"""The Matte dock's controller: the matte of the newest products at the panel's thresholds
(``LabModel.matte``, on a worker) and lighting the scene through it
(``LabModel.light_with_matte``: projected, captured, its SAP shown)."""

from __future__ import annotations

import numpy as np

from sacapp import imaging
from sacapp.tasks import LatestJob


class MatteControl:
    """Drives ``panel`` (``sacapp.panes.matte.MattePanel``) for ``window`` (its model, tasks,
    messages and draw queue); ``show_camera_frame(frame)`` shows the lit capture."""

    def __init__(self, window, panel, *, show_camera_frame):
        self.window, self.panel, self.model = window, panel, window.model
        self.show_camera_frame = show_camera_frame
        self.lit = None  # the last scene lit through the matte (``engine.lab`` LitResult)
        self.matte_job = LatestJob(
            window.tasks, lambda lo, hi, inv: self.model.matte(lo=lo, hi=hi, inverse=inv),
            lambda alpha: window.images.draw(panel.preview, alpha), window.error,
            name="sac-matte")
        panel.changed.connect(self.update)
        panel.light_button.clicked.connect(self.light)

    def thresholds(self) -> dict:
        panel = self.panel
        return {"lo": panel.lo.value(), "hi": panel.hi.value(),
                "inverse": panel.inverse.isChecked()}

    def current(self) -> np.ndarray | None:
        """The matte at the panel's thresholds (computed here, on the calling thread)."""
        return self.model.matte(**self.thresholds())

    def update(self, *_) -> None:
        """Recompute the preview for the newest products (on a worker)."""
        if self.model.products is not None:
            self.matte_job.submit(*self.thresholds().values())

    def light(self) -> None:
        """Light the scene through the current matte and capture it (on a worker)."""
        alpha = self.window.attempt(self.current)
        if alpha is None:
            return
        self.panel.light_button.setEnabled(False)
        self.window.tasks.run(lambda: self.model.light_with_matte(alpha), self._lit_ready,
                              self._lit_failed, name="sac-light")

    def _lit_ready(self, lit) -> None:
        self.panel.light_button.setEnabled(True)
        self.lit = lit
        imaging.show(self.panel.lit, lit.sap.image)
        self.show_camera_frame(lit.captured)
        self.window.info("scene lit through the matte and captured")

    def _lit_failed(self, text: str) -> None:
        self.panel.light_button.setEnabled(True)
        self.window.error(text)
