"""The Acquisition dock's controller: Start, Stop, Pause, Snap, Reacquire, the focal plane,
the estimator and the capture check; on the window's tick the acquisition's progress,
convergence and state, and its newest camera frame and rectified views on the Live tab.

The acquisition is built on a worker (``LabModel.start_acquisition``: patterns, listener,
session folder) and then runs on the sequencer's thread; this controller only reads its
one-slot queues.
"""

from __future__ import annotations

import time

from PySide6.QtCore import QObject, Signal

from engine.lab.live import strided_camera_view
from engine.lab.sessions import new_session_folder
from sacapp import imaging
from sacapp.controllers.stored import restore_levels, save_levels


class AcquisitionControl(QObject):
    """Drives ``panel`` (``sacapp.panes.acquire.AcquirePanel``), the Live tab's ``camera``
    and ``views`` panes and the status bar's ``state`` label for ``window`` (its model, tasks, messages, draw queue and ``fsync``).
    ``session_root()`` is where new sessions go, ``settings()`` the Patterns page's
    ``PatternSettings``.

    Signals: ``focal_plane_changed(FocalPlane)`` when the operator moves the plane (the model
    has it already); ``products_changed(bool)`` when the acquisition's newest products are
    adopted (True: the floodlit views came with them, refocus anew), emitted while the draw
    queue defers; ``session_written()`` when a run ends with its session on disk.
    """

    focal_plane_changed = Signal(object)
    products_changed = Signal(bool)
    session_written = Signal()

    def __init__(self, window, panel, *, camera, views, state, session_root, settings):
        super().__init__(window)
        self.window, self.panel, self.model = window, panel, window.model
        self.camera, self.views, self.state = camera, views, state
        self.session_root, self.settings = session_root, settings
        self._starting = False
        self._last_state: tuple[object, str] | None = None
        self._convergence_shown = -1
        self._progress_shown = None
        panel.start_button.clicked.connect(lambda: self.start())
        panel.stop_button.clicked.connect(self.stop)
        panel.pause_button.toggled.connect(self.pause)
        panel.snap_button.clicked.connect(self.snap)
        panel.reacquire_button.clicked.connect(lambda: self.start(panel.focal_plane()))
        panel.focal_plane_changed.connect(self.set_focal_plane)
        panel.estimator.currentTextChanged.connect(self._estimator_changed)
        panel.verify.currentTextChanged.connect(
            lambda mode: window.attempt(self.model.set_verify, mode))

    # The operator's actions -----------------------------------------------------------------
    def start(self, focal_plane=None) -> bool:
        """Start acquiring the Patterns page's settings into a new session folder; returns
        whether the request was accepted (refusals and build errors appear as messages)."""
        window = self.window
        plane = self.panel.focal_plane() if focal_plane is None else focal_plane
        if self._starting or self.model.running:
            window.error("an acquisition is already running (stop it first)")
            return False
        if self.model.live_confocal is not None:
            window.error("live confocal is running on the bench (stop it first)")
            return False
        root = self.session_root()
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            window.error(f"session folder {str(root)!r} cannot be created: {exc.strerror}")
            return False
        folder = new_session_folder(root, stamp=time.strftime("%Y%m%d-%H%M%S"))
        settings, fsync = self.settings(), window.fsync
        self._starting = True
        window.tasks.run(lambda: self.model.start_acquisition(folder, focal_plane=plane,
                                                              settings=settings, fsync=fsync),
                         self._started, self._start_failed, name="sac-start")
        return True

    def _started(self, acq) -> None:
        self._starting = False
        self.panel.pause_button.setChecked(False)
        self.window.info(f"acquiring {acq.total} steps at {acq.focal_plane.describe()} into "
                         f"{acq.folder.name}")

    def _start_failed(self, text: str) -> None:
        self._starting = False
        self.window.error(text)

    def stop(self) -> None:
        # Never wait for the worker here: it may be waiting for this thread to present a frame.
        if self.model.running:
            self.model.acquisition.cancel()

    def pause(self, paused: bool) -> None:
        acq = self.model.acquisition
        if acq is None or not self.model.running:
            return
        acq.pause() if paused else acq.resume()

    def snap(self) -> None:
        self.window.tasks.run(self.model.snap, lambda c: self.show_camera_frame(c.image),
                              self.window.error, name="sac-snap")

    def show_camera_frame(self, frame) -> None:
        """A captured frame (1, rows, cols) in the Live tab's camera pane."""
        imaging.show(self.camera, strided_camera_view(frame))

    def set_focal_plane(self, focal_plane) -> None:
        """The depth slider or a tilt control moved (a ``FocalPlane``): the model's plane,
        then ``focal_plane_changed`` (the SAP refocuses, the pattern preview recomposes, live
        confocal re-aims); the confocal image waits for a new run."""
        self.model.focal_plane = focal_plane
        self.focal_plane_changed.emit(focal_plane)

    def show_verify(self) -> None:
        """The capture check of the bench just opened (its file's, else auto)."""
        combo = self.panel.verify
        combo.blockSignals(True)
        combo.setCurrentText(self.model.verify)
        combo.blockSignals(False)

    def _estimator_changed(self, name: str) -> None:
        if self.model.set_estimator(name):
            # Recomputed off this thread; the tick picks the result up.
            self.window.tasks.run(self.model.recompute_products, lambda _: None,
                                  self.window.error, name="sac-products")

    # The window's tick ----------------------------------------------------------------------
    @property
    def idle(self) -> bool:
        """No acquisition, or one finished whose last frame, views, products and state
        are all shown."""
        acq = self.model.acquisition
        return acq is None or (acq.finished and not (acq.frames.fresh or acq.views.fresh
                                                     or acq.products.fresh)
                               and self._last_state == (acq, acq.state))

    def queue_frames(self) -> None:
        """The acquisition's newest camera frame and views mosaic, queued for drawing."""
        acq = self.model.acquisition
        if acq is None:
            return
        item = acq.frames.take()
        if item is not None:
            self.window.images.queue(self.camera, make=lambda f=item[1]: strided_camera_view(f))
        views = acq.views.take()  # already a mosaic (made on the acquisition's thread)
        if views is not None:
            self.window.images.queue(self.views, views)

    def refresh(self) -> None:
        """New products, progress, convergence points and state of the acquisition."""
        acq = self.model.acquisition
        if acq is None:
            return
        had_floodlit = self.model.can_refocus
        if self.model.take_products() is not None:
            with self.window.images.deferred():  # new products redraw several views
                self.products_changed.emit(not had_floodlit)
        # The state is read before the progress, so a final state recorded below never goes
        # with a progress text from before it.
        state = (acq, acq.state)
        progress = self.model.progress()
        text = progress.text()
        if text != self._progress_shown:
            # Every Qt call lets the acquisition's threads take the GIL, and taking it back
            # waits up to a switch interval: touch the widgets only when the text changed.
            self._progress_shown = text
            self.panel.show_progress(progress)
            # Short: the dock's progress line says the rest, the messages need the width.
            self.state.setText(f"{progress.state} {progress.done}/{progress.total}")
        points = acq.convergence_points()
        if len(points) != self._convergence_shown:
            self._convergence_shown = len(points)
            self.window.images.queue(self.panel.convergence, points,
                                     show=lambda plot, p: self.panel.show_convergence(p))
        if state != self._last_state:
            self._last_state = state
            self._state_changed(acq)

    def _state_changed(self, acq) -> None:
        window = self.window
        if acq.state == "done":
            from engine.lab.acquisition import session_timing

            window.info(f"{acq.folder.name}: {acq.message}; "
                        f"{window.attempt(session_timing, acq.folder)}")
            self.session_written.emit()
        elif acq.state in ("paused", "failed", "cancelled") and acq.message:
            (window.info if acq.state == "cancelled" or acq.message == "paused"
             else window.error)(f"{acq.folder.name}: {acq.message}")
            self.session_written.emit()
        if acq.error:
            window.error(acq.error)

    def close(self) -> None:
        """Let a running acquisition reach its end (it may need the GUI thread to present a
        last frame), for up to 10 s."""
        from PySide6.QtCore import QCoreApplication

        if self.model.running:
            self.model.acquisition.cancel()
            deadline = time.monotonic() + 10.0
            while self.model.running and time.monotonic() < deadline:
                QCoreApplication.processEvents()
                time.sleep(0.005)

    # Settings -------------------------------------------------------------------------------
    def restore(self, settings) -> None:
        restore_levels(settings, self.camera, "levels/live")
        try:
            self.panel.depth_spin.setValue(float(settings.value("depth_mm", 0.0)))
        except (TypeError, ValueError):
            pass
        self.panel.estimator.setCurrentText(str(settings.value("estimator", "normalized")))

    def save(self, settings) -> None:
        save_levels(settings, self.camera, "levels/live")
        settings.setValue("depth_mm", self.panel.depth_mm())
        settings.setValue("estimator", self.panel.estimator.currentText())
