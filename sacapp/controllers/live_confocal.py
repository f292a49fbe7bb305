"""The Live confocal tab's controller: Start/Stop on the model's device lease
(``LabModel.start_live_confocal``), the image choice, saving the window's frames, and the
newest image and status drawn on the window's tick."""

from __future__ import annotations

import time

from sacapp.controllers.toggle import toggle_stream


class LiveConfocalControl:
    """Drives ``tab`` (``sacapp.panes.live_confocal.LiveConfocalTab``) for ``window``: uses its
    model, tasks, messages and draw queue; ``focal_plane()`` is the Acquisition dock's plane,
    ``session_root()`` where saved frames go."""

    def __init__(self, window, tab, *, focal_plane, session_root):
        self.window, self.tab, self.model = window, tab, window.model
        self.focal_plane, self.session_root = focal_plane, session_root
        tab.start_button.toggled.connect(self.toggle)
        tab.image.currentIndexChanged.connect(self.image_changed)
        tab.save_button.clicked.connect(self.save_frames)

    def toggle(self, on: bool):
        """Start or stop live confocal video (refused while an acquisition or live mode holds
        the devices)."""
        tab = self.tab
        live = toggle_stream(on, tab.start_button, tab.status,
                             labels=("Start live confocal", "Stop live confocal"),
                             start=self._start, stop=self.model.stop_live_confocal,
                             stopped="stopped")
        if live is not None:
            self.image_changed(tab.image.currentIndex())
        return live

    def _start(self):
        tab = self.tab
        return self.window.attempt(self.model.start_live_confocal,
                                   window_cycles=tab.window.value(),
                                   estimator=tab.estimator.currentText(),
                                   focal_plane=self.focal_plane())

    def aim(self, focal_plane) -> None:
        """The focal plane moved: re-aim the live patterns for the next window."""
        if self.model.live_confocal is not None:
            self.model.live_confocal.aim(focal_plane)

    def save_frames(self) -> None:
        """Save the live window's camera frames (kept in memory) on request, on a worker."""
        live, window = self.model.live_confocal, self.window
        if live is None:
            window.error("live confocal is not running: no frames to save")
            return
        folder = self.session_root() / time.strftime("live-frames-%Y%m%d-%H%M%S")
        window.tasks.run(lambda: live.save_ring(folder),
                         lambda path: window.info(f"saved {path.parent}"), window.error,
                         name="sac-live-save")

    def image_changed(self, index: int) -> None:
        if self.model.live_confocal is not None:
            self.model.live_confocal.show = "confocal" if index == 1 else "confocal_sap"

    def refresh(self) -> None:
        """On the window's tick: queue the newest image, update the status line."""
        live = self.model.live_confocal
        if live is None:
            return
        item = live.images.take()
        if item is not None:   # (LiveImages, the confocal + SAP with margins filled)
            self.window.images.queue(self.tab.video, item[1])
        text = (f"{live.state}: {live.images_per_s:.0f} images/s, window {live.session.window} "
                f"trials at {live.session.focal_plane.describe()}" if not live.error else live.error)
        if text != self.tab.status.text():
            self.tab.status.setText(text)
