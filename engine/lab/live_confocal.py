"""Live confocal mode of the lab: confocal video on a worker thread, newest image in a slot.

The simulated bench renders a frame in a few hundred milliseconds, far slower than a camera,
so live mode records one cycle of the plan's patterns (one frame per pattern, on the aimed
plane) and then replays those frames continuously through the live window
(``engine.live.session.LiveSession``), as a real bench would deliver them.
``aim(focal_plane)`` (the depth slider and tilt controls) records the patterns of the new
plane and restarts the window. The replay runs at the session's ``rate_hz``, trial t at
t / rate_hz as its time stamp says (a camera's pace): faster, it would only add and subtract
the same frames again and take the cores the images need. The GUI takes the newest ``(LiveImages, picture)`` from ``images`` (a one-slot queue; ``picture`` is the
confocal + SAP with the never-extracted margins filled, made here so the GUI thread only draws)
at its redraw rate; ``images_per_s`` is the rate at which they are made.
"""

from __future__ import annotations

import threading
import time

from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.lab.live import LatestSlot
from engine.live.images import images_from_rectified, sa_views_needed
from engine.live.session import LiveSession
from engine.pipeline.products import filled
from engine.patterns.sequence import PatternSequence


# Behind its pace by up to this long, the replay catches up (a camera's trials keep their time
# stamps); further behind, the pace restarts from now, so a load stall never becomes a burst.
CATCH_UP_S = 0.1


class LiveConfocal:
    """Runs live confocal imaging on ``devices`` until :meth:`stop`.

    Parameters
    ----------
    devices : anything with ``projector`` and ``camera`` ports: in the lab, the model's
        device lease (``LabModel.start_live_confocal``), whose projector is mirrored to the
        projector window; in tests, a ``SimulatedBench``.
    calibration, patterns : as for an acquisition. window : W, a multiple of len(patterns).
    focal_plane : the first plane (``FocalPlane``). estimator : "differential" or "normalized".
    rate_hz : trials replayed per second (the live session's trial rate).

    Attributes
    ----------
    show : which image the picture is: "confocal_sap" (every camera combined) or "confocal"
        (the reference camera's); may be changed while it runs.
    """

    def __init__(self, devices, calibration, patterns: PatternSequence, *, window: int,
                 focal_plane: FocalPlane = FocalPlane(), estimator: str = "differential",
                 rate_hz: float = 100.0):
        self.projector, self.camera = devices.projector, devices.camera
        self.calibration, self.patterns = calibration, patterns
        self.images = LatestSlot()
        self.show = "confocal_sap"
        self.error: str | None = None
        self.state = "recording"
        self._recorded: list = []
        self._plane_request: FocalPlane | None = focal_plane
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self.images_made = 0
        self._made_times: list[float] = []
        # an image every few trials: the estimator sums kept per trial are cheaper here
        self.session = LiveSession(calibration, patterns, self._replay, window=window,
                                   focal_plane=focal_plane, estimator=estimator, sums="class",
                                   ring=window, rate_hz=rate_hz)
        self._state_lock = threading.Lock()     # the session, between trials and images
        self._want_image = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sac-live-trials", daemon=True)
        self._drawer = threading.Thread(target=self._draw, name="sac-live-images", daemon=True)
        self._thread.start()
        self._drawer.start()

    def _replay(self, projector_frame, *, trial: int, time_s: float):
        return self._recorded[trial % len(self._recorded)]

    def _record(self) -> None:
        """Capture one frame per pattern on the aimed plane (the slow part)."""
        recorded = []
        for p in range(len(self.patterns)):
            if self._stop.is_set():
                return
            self.projector.show(self.session.projector_frame(p), frame_id=p)
            recorded.append(self.camera.capture().image)
        with self._state_lock:
            self._recorded = recorded
            self.session.trial = 0
            self.state = "live"

    def _run(self) -> None:
        """Trials: record when (re-)aimed, else replay one trial after another."""
        opened = []
        try:
            for port in (self.projector, self.camera):
                port.open()
                opened.append(port)
            clock = None   # (time, trial) the replay's pace is counted from
            while not self._stop.is_set():
                with self._lock:
                    plane, self._plane_request = self._plane_request, None
                if plane is not None:
                    with self._state_lock:        # the image thread sees no half-aimed session
                        self.state = "recording"
                        self.session.aim(plane)
                    self._record()
                    clock = None
                    continue
                if self._want_image.is_set():
                    time.sleep(0.0005)            # let the image thread take the lock
                    continue
                now, trial = time.monotonic(), self.session.trial
                if clock is None or now - (clock[0] + (trial - clock[1]) / self.session.rate_hz) > CATCH_UP_S:
                    clock = (now, trial)          # started, or fell behind: no burst to catch up
                due = clock[0] + (trial - clock[1]) / self.session.rate_hz
                if due > now:
                    time.sleep(min(due - now, 0.005))
                    continue
                with self._state_lock:
                    self.session.step()
        except Exception as exc:  # a worker must never die silently
            self._fail(exc)
        finally:
            self._stop.set()
            for port in reversed(opened):
                try:
                    port.close()
                except Exception as exc:  # closing must not hide the run's own error
                    if self.error is None:
                        self._fail(exc)

    def _draw(self) -> None:
        """Images, on their own thread: the window is rectified under the lock (the warps
        read the sums), the estimator runs beside the next trials (a second core)."""
        try:
            while not self._stop.is_set():
                if self.state != "live" or self.images.fresh or not self.session.window_full:
                    time.sleep(0.002)
                    continue
                self._want_image.set()
                with self._state_lock:
                    self._want_image.clear()
                    live = self.session.live
                    if self.state != "live" or not self.session.window_full:
                        continue
                    r = live.rectified(sa_views=sa_views_needed(
                        live, estimator=self.session.estimator, sap=False))
                    r = {**r, "n1": r["n1"].copy(), "n0": r["n0"].copy()}
                images = images_from_rectified(r, live, estimator=self.session.estimator, sap=False)
                shown = images.confocal if self.show == "confocal" else images.confocal_sap
                self.images.put((images, filled(shown)))
                self.images_made += 1
                self._made_times = (self._made_times + [time.monotonic()])[-30:]
        except Exception as exc:
            self._fail(exc)
            self._stop.set()

    def _fail(self, exc: Exception) -> None:
        self.error = str(exc) if isinstance(exc, SacError) else f"live confocal stopped: {exc}"
        self.state = "failed"

    def save_ring(self, folder) -> "Path":
        """Write the last window's camera frames (the ring) and their description to ``folder``
        (``LiveSession.save_ring``); safe while it runs."""
        from copy import copy
        with self._state_lock:
            snapshot = copy(self.session)
            snapshot.ring = type(self.session.ring)(self.session.ring)
        return snapshot.save_ring(folder)

    def aim(self, focal_plane: FocalPlane) -> None:
        """Re-aim the patterns at ``focal_plane`` (recorded and live again shortly)."""
        with self._lock:
            self._plane_request = focal_plane

    @property
    def images_per_s(self) -> float:
        times = self._made_times
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    def stop(self, timeout_s: float = 10.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)
        self._drawer.join(timeout_s)
        if self.state != "failed":
            self.state = "stopped"

    @property
    def running(self) -> bool:
        return self._thread.is_alive() or self._drawer.is_alive()
