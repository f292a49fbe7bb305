"""One acquisition run from the lab: sequencer on a worker, listener, live frames, products.

Everything a running acquisition shows is here, updated from the sequencer's threads and read
from the GUI thread without waiting on them: the newest camera frame and rectified views
(``LatestSlot``), the newest ``Progress`` and state, and the newest ``Products`` (recomputed on
the writer thread at most every ``products_interval_s`` and after the last step), so the GUI
thread never computes a reconstruction itself.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.base.plan import Plan
from engine.acquisition.sequencer import AcquisitionOptions, FrameEvent, Sequencer
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.lab.convergence import ConvergenceTracker
from engine.lab.live import LatestSlot, mosaic
from engine.lab.refocus import FloodlitFrame
from engine.patterns import PatternSequence
from engine.pipeline.run import build_run
from engine.pipeline.products import make_products
from engine.sessions.writer import SessionWriter
from engine.acquisition.timing import session_timing  # noqa: F401  (the GUI reports it)


@dataclass(frozen=True)
class LabProgress:
    """Where a run is, by step kind: what the counter and the progress bar show.

    done, total : steps written of the plan's steps (the floodlit step counts as one).
    head : ``((kind, written), ...)`` for the steps before the trials ("dark", "floodlit",
        "coaxial": the coaxial probe), in plan order.
    trials_done, trials_total : coded (pattern) trials written of the plan's trials.
    eta_s : seconds left from this run's rate (None before the rate is known).
    state : the sequencer's state ("idle", "running", "paused", "done", ...).
    probes : the virtual projector of each per-projector coaxial probe in ``head``, in order
        (empty for none or the single probe of the central camera).
    """

    done: int
    total: int
    head: tuple[tuple[str, bool], ...]
    trials_done: int
    trials_total: int
    eta_s: float | None
    state: str
    probes: tuple[int, ...] = ()

    @property
    def floodlit_done(self) -> bool:
        return any(kind == "floodlit" and written for kind, written in self.head)

    def text(self) -> str:
        """``"running: floodlit done, trial 5 of 16 (6 of 17 steps), ETA 3.2 s"``; per-projector
        probes as ``"coaxial probes 3 of 16 (next: projector 3)"``."""
        names = {"dark": "dark frame", "floodlit": "floodlit", "coaxial": "coaxial probe",
                 "coaxial_pattern": "coaxial pattern probe"}
        probe = ("coaxial", "coaxial_pattern")
        head = "".join(f"{names.get(kind, kind)} {'done' if written else 'pending'}, "
                       for kind, written in self.head if not (kind in probe and self.probes))
        if self.probes:
            done = [written for kind, written in self.head if kind in probe]
            pending = [j for j, written in zip(self.probes, done) if not written]
            head += (f"coaxial probes {sum(done)} of {len(done)}"
                     f"{f' (next: projector {pending[0]})' if pending else ''}, ")
        eta = "" if self.eta_s is None or self.state != "running" else f", ETA {self.eta_s:.1f} s"
        return (f"{self.state}: {head}trial {self.trials_done} of {self.trials_total} "
                f"({self.done} of {self.total} steps){eta}")


class LabAcquisition:
    """An acquisition of ``patterns`` on ``focal_plane`` into a new session ``folder``.

    Parameters
    ----------
    folder : the new session folder (must not exist or be empty).
    calibration : the rig's calibration (reference plane).
    patterns : the trials' pattern sequence.
    projector, camera : the ports.
    focal_plane : the plane (depth, tilt) the trials are composed for (``FocalPlane``).
    options : sequencer options.
    estimator : the estimator of the confocal + SAP product.
    products_interval_s : least time between two live product updates.
    coaxial : the plan's coaxial probes (``Plan.coaxial``: False, True or projector indices).

    Attributes
    ----------
    focal_plane : the run's plane (its plan's).
    listener : the ``ConfocalListener`` fed with every written frame.
    frames : ``LatestSlot`` of ``(step, frame (count, rows, cols))``, the newest camera frame.
    views : ``LatestSlot`` of the newest step's rectified views tiled into one image
        (``engine.lab.live.mosaic``, gaps 0): made here so the GUI thread only draws it.
    products : ``LatestSlot`` of ``(steps_seen, Products)``.
    convergence_points() : one point per coded trial (the convergence plot).
    floodlit_frame : the floodlit step's camera frame, once captured.
    floodlit : ``FloodlitFrame`` of it and the calibration, for refocusing.
    progress, state, message : the newest ``Progress`` and sequencer state/message.
    """

    def __init__(self, folder, *, calibration: Calibration, patterns: PatternSequence,
                 projector, camera, focal_plane: FocalPlane = FocalPlane(),
                 options: AcquisitionOptions = AcquisitionOptions(),
                 estimator: str = "normalized", products_interval_s: float = 0.25,
                 fsync: bool = True, coaxial=False):
        self.calibration, self.patterns, self.estimator = calibration, patterns, estimator
        # The focal plane is the plan's, as in ``sac acquire``, so that ``sac reconstruct`` and
        # every other reader find it in one place.
        plan = Plan.for_patterns(patterns, focal_plane=focal_plane, floodlit=True, coaxial=coaxial)
        # Refuses a plane the rig cannot focus (at or behind the devices, tilted too far)
        # before the folder exists. One rectification thread: the camera thread and the
        # writer already take a core, and a second rectifier only competes with the GUI
        # thread (bench_gui: no slower run).
        run = build_run(plan, calibration, patterns=patterns, workers=1)
        self.focal_plane = plan.focal_plane
        self.listener = run.listener
        self.frames, self.views, self.products = LatestSlot(), LatestSlot(), LatestSlot()
        self.floodlit_frame: np.ndarray | None = None
        self.floodlit: FloodlitFrame | None = None  # for refocusing
        self.progress = None
        self.started = False
        self.state, self.message = "idle", ""
        self.error: str | None = None
        self.products_interval_s = float(products_interval_s)
        self._last_products = -np.inf
        self._lock = threading.Lock()
        self._points: list[tuple[int, float]] = []
        self._points_lock = threading.Lock()
        self._convergence = ConvergenceTracker(self.listener.probe_camera)
        self.writer = SessionWriter.create(
            Path(folder), plan, calibration,
            acquisition={**options.to_dict(), "estimator": estimator},
            fsync=fsync)
        self.sequencer = Sequencer(
            self.writer, projector=projector, camera=camera,
            frame_for_step=run.frames,
            options=options, listeners=[self._on_frame], on_progress=self._on_progress,
            on_state=self._on_state)

    @property
    def folder(self) -> Path:
        return self.writer.folder

    @property
    def total(self) -> int:
        return len(self.writer.plan)

    @property
    def steps_done(self) -> int:
        """Steps written and journaled so far."""
        return self.writer.next_index

    @property
    def trial_count(self) -> int:
        """Coded trials the live reconstruction has accumulated."""
        return self.listener.accumulator.trial_count

    def lab_progress(self) -> LabProgress:
        """The run's progress by step kind (any thread)."""
        plan, progress = self.writer.plan, self.progress
        done = progress.done if progress is not None else self.steps_done
        head = plan.head_count
        steps = [plan.step(i) for i in range(head)]
        return LabProgress(done=done, total=len(plan),
                           head=tuple((step.kind, done > i) for i, step in enumerate(steps)),
                           trials_done=max(0, done - head), trials_total=plan.trials,
                           eta_s=progress.eta_s if progress is not None else None,
                           state=self.state,
                           probes=tuple(s.projector for s in steps if s.projector is not None))

    def convergence_points(self) -> np.ndarray:
        """(n, 2) float64 rows ``(trials, change)``, one per coded trial so far: ``change`` is
        ``engine.lab.convergence.relative_change`` of the confocal estimate that trial made."""
        with self._points_lock:
            return np.array(self._points, np.float64).reshape(-1, 2)

    # Control ---------------------------------------------------------------------------
    def start(self) -> None:
        self.sequencer.start()
        self.started = True

    def pause(self) -> None:
        self.sequencer.pause()

    def resume(self) -> None:
        self.sequencer.resume()

    def cancel(self) -> None:
        self.sequencer.cancel()

    def wait(self, timeout_s: float | None = None):
        return self.sequencer.wait(timeout_s)

    @property
    def finished(self) -> bool:
        return self.state in ("done", "cancelled", "failed")

    # Sequencer callbacks (its threads) -------------------------------------------------
    def _on_frame(self, event: FrameEvent) -> None:
        try:
            with self._lock:
                self.listener.on_frame(event.step, event.frame)
                views = self.listener.last_views.copy()
                if event.step.kind == "trial":
                    point = self._convergence.update(self.listener.accumulator)
                    with self._points_lock:
                        self._points.append(point)
            if event.step.kind == "floodlit":
                self.floodlit_frame = np.array(event.frame, copy=True)
                self.floodlit = FloodlitFrame(self.calibration, self.floodlit_frame)
            self.frames.put((event.step, event.frame))
            self.views.put(mosaic(views, fill=0.0))
            last = event.step.index == self.total - 1
            now = time.monotonic()
            if self.listener.accumulator.trial_count and (
                    last or now - self._last_products >= self.products_interval_s):
                self.update_products()
                self._last_products = time.monotonic()
        except SacError as exc:
            # The frame is safe on disk; only the live reconstruction stops.
            self.error = f"reconstruction stopped at step {event.step.index}: {exc}"

    def _on_progress(self, progress) -> None:
        self.progress = progress

    def _on_state(self, state: str, message: str) -> None:
        self.state, self.message = state, message

    def update_products(self) -> None:
        """Recompute the products from the trials seen so far (any thread)."""
        with self._lock:
            if not self.listener.accumulator.trial_count:
                return
            steps = self.listener.steps_seen
            products = make_products(self.listener, estimator=self.estimator)
        self.products.put((steps, products))
