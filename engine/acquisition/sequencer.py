"""The acquisition sequencer: show, settle, capture, verify, write, notify; step after step.

Engine protocol in the manner of pymmcore-plus: ``setup()`` opens the devices, ``run()`` runs
the plan's missing steps synchronously (the CLI), ``teardown()`` closes everything; ``start()``
does all three on a worker thread (the GUI) and ``pause()``, ``resume()``, ``cancel()`` and
``wait()`` control it from any thread.

Per step: the projector frame comes from ``frame_for_step(step)`` (``PlanFrames``, which
stamps the step's frame-id code: the in-memory path shows the very same frames), is shown (``projector.show`` returns once presented; a GUI projector marshals that to
its own thread), then the sequencer waits ``settle_s``, captures, checks the frame's size and id
(see ``engine.acquisition.verify``) and hands it to the writer thread, which writes it (frame
files, then the journal line) and only then tells the listeners. A stale or unreadable frame is
captured again; a time-out, dropped or wrong-size frame is shown and captured again; after
``max_retries`` failed attempts the sequencer pauses with a one-line message (or, with
``stop_on_fault``, ends the run with state "paused"), and everything already written stays.

Writing runs on its own thread behind a one-slot queue so disk I/O overlaps the next capture
while memory stays constant: at most one frame waits and one is being written.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import asdict, dataclass, replace
from typing import Callable

import numpy as np

from engine.base.plan import Step
from engine.acquisition.verify import make_check
from engine.base.frames import as_stack, check_frame
from engine.base.ports import CapturedFrame, DeviceError
from engine.errors import SacError
from engine.storage.limits import MAX_RETRIES, MAX_SETTLE_S, MAX_TIMEOUT_S, check_number
from engine.sessions.writer import SessionWriter


@dataclass(frozen=True)
class AcquisitionOptions:
    """Sequencer settings (written into the session manifest).

    settle_s : wait between a frame being presented and the capture.
    capture_timeout_s : passed to ``camera.capture``.
    max_retries : failed attempts allowed per step before pausing.
    verify : "auto" | "frame-id" | "brightness" | "none" (see ``engine.acquisition.verify``).
    pipelined : write frames on a writer thread (True) or inline (False).
    """

    settle_s: float = 0.0
    capture_timeout_s: float = 5.0
    max_retries: int = 3
    verify: str = "auto"
    pipelined: bool = True

    def __post_init__(self):
        # the carrier of the timing: the command line, a bench file and a resumed manifest all
        # build one, so the bounds hold for every surface (a bench's max_retries 1e9 retried
        # for ever, its settle_s 1e9 hung sac sweep)
        check_number(self.settle_s, name="settle_s", unit="s", low=0.0, high=MAX_SETTLE_S)
        check_number(self.capture_timeout_s, name="capture_timeout_s", unit="s", positive=True,
                     high=MAX_TIMEOUT_S)
        check_number(self.max_retries, name="max_retries", low=0, high=MAX_RETRIES, integer=True)
        if not isinstance(self.max_retries, int):
            raise SacError(f"max_retries must be an integer, got {self.max_retries!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Progress:
    """``done`` of ``total`` steps written; ``eta_s`` from this run's rate (None at first)."""

    done: int
    total: int
    step: Step | None
    elapsed_s: float
    eta_s: float | None
    rate_hz: float | None


@dataclass(frozen=True)
class FrameEvent:
    """A step's frame, written and journaled. ``frame`` is (count, rows, cols[, ch])."""

    step: Step
    frame: np.ndarray
    captured: CapturedFrame
    entry: dict


@dataclass(frozen=True)
class Outcome:
    """How a run ended: state "done" | "paused" | "cancelled" | "failed", with a message."""

    state: str
    written: int
    total: int
    message: str = ""


class _ListenerError(Exception):
    pass


class _Fault(Exception):
    def __init__(self, reason: str, *, reshow: bool):
        super().__init__(reason)
        self.reshow = reshow


class Sequencer:
    """Drives ``projector`` and ``camera`` through ``writer.plan`` from ``writer.next_index``.

    Parameters
    ----------
    writer : a ``SessionWriter`` (new or resumed); its plan and calibration are used.
    projector, camera : the ports.
    frame_for_step : ``step -> (count, rows, cols)`` projector frame (not modified).
    options : ``AcquisitionOptions``.
    listeners : callables taking a ``FrameEvent``, called on the writer thread after the
        frame is on disk, in step order.
    on_progress : callable taking a ``Progress`` (writer thread).
    on_state : callable ``(state, message)`` on every state change (any thread).
    """

    def __init__(self, writer: SessionWriter, *, projector, camera,
                 frame_for_step: Callable[[Step], np.ndarray],
                 options: AcquisitionOptions = AcquisitionOptions(), listeners=(),
                 on_progress=None, on_state=None):
        self.writer = writer
        self.projector, self.camera = projector, camera
        self.frame_for_step = frame_for_step
        self.options = options
        self.listeners = list(listeners)
        self.on_progress, self.on_state = on_progress, on_state
        self.check = make_check(writer.calibration, options.verify)
        self.state, self.message = "idle", ""
        self._lock = threading.Condition()
        self._pause_requested = self._cancel_requested = False
        self._thread: threading.Thread | None = None
        self._outcome: Outcome | None = None
        self._write_error: BaseException | None = None
        self._opened = False

    # Control (any thread) --------------------------------------------------------------
    def pause(self) -> None:
        with self._lock:
            self._pause_requested = True
            self._lock.notify_all()

    def resume(self) -> None:
        with self._lock:
            self._pause_requested = False
            self._lock.notify_all()

    def cancel(self) -> None:
        with self._lock:
            self._cancel_requested = True
            self._lock.notify_all()

    def _set_state(self, state: str, message: str = "") -> None:
        self.state, self.message = state, message
        if self.on_state is not None:
            self.on_state(state, message)

    def _wait_if_paused(self, reason: str = "") -> bool:
        """Block while paused; False when cancelled."""
        with self._lock:
            if self._cancel_requested:
                return False
            if not self._pause_requested:
                return True
            self._set_state("paused", reason or "paused")
            while self._pause_requested and not self._cancel_requested:
                self._lock.wait(0.1)
            if self._cancel_requested:
                return False
            self._set_state("running")
            return True

    # Protocol --------------------------------------------------------------------------
    def setup(self) -> None:
        """Open the devices and check the projector takes the calibration's frames."""
        fmt = self.writer.calibration.projector_format
        if tuple(self.projector.frame_shape) != tuple(fmt.array_shape):
            raise SacError(f"projector frame shape {tuple(self.projector.frame_shape)} does not "
                           f"match the calibration's {fmt.array_shape}")
        self.projector.open()
        self.camera.open()
        self._opened = True
        # A camera that declares its frame size is checked once here, so a wrong camera is one
        # clear error instead of a retry storm of wrong-size frames.
        cam_fmt = self.writer.calibration.camera_format
        shape = getattr(self.camera, "frame_shape", None)
        allowed = {tuple(cam_fmt.array_shape)}
        if cam_fmt.count == 1:
            allowed.add(tuple(cam_fmt.array_shape[1:]))
        if shape is not None and tuple(shape) not in allowed:
            raise SacError(f"camera frame shape {tuple(shape)} does not match the "
                           f"calibration's {cam_fmt.array_shape}")

    def teardown(self) -> None:
        """Close the devices and the session (its manifest gets the completion time)."""
        try:
            if self._opened:
                for device in (self.camera, self.projector):
                    try:
                        device.close()
                    except DeviceError:
                        pass
                self._opened = False
        finally:
            if self.writer.complete:
                self.writer.finish()
            self.writer.close()

    def start(self) -> None:
        """Run setup, run and teardown on a worker thread; returns at once."""
        if self._thread is not None:
            raise SacError("this acquisition was already started")
        self._thread = threading.Thread(target=self._thread_main, name="sac-acquisition",
                                        daemon=True)
        self._thread.start()

    def wait(self, timeout_s: float | None = None) -> Outcome | None:
        """Join the worker thread; its ``Outcome`` (None if still running after ``timeout_s``)."""
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                return None
        return self._outcome

    def _thread_main(self) -> None:
        try:
            self.setup()
            self.run()
        except (SacError, DeviceError) as exc:
            self._finish("failed", str(exc))
        except Exception as exc:  # a bug: report it rather than die silently on a thread
            self._finish("failed", f"{type(exc).__name__}: {exc}")
        finally:
            try:
                self.teardown()
            except (SacError, OSError) as exc:
                self._finish("failed", str(exc))

    def _finish(self, state: str, message: str = "") -> Outcome:
        self._outcome = Outcome(state, self.writer.next_index, len(self.writer.plan), message)
        self._set_state(state, message)
        return self._outcome

    # The loop --------------------------------------------------------------------------
    def run(self, *, stop_on_fault: bool = False) -> Outcome:
        """Acquire every missing step; returns how the run ended.

        With ``stop_on_fault`` a step that still fails after ``max_retries`` ends the run with
        state "paused" (the CLI, which has nobody to press resume); otherwise the sequencer
        pauses and waits for ``resume()`` or ``cancel()``.
        """
        plan, total = self.writer.plan, len(self.writer.plan)
        self._set_state("running")
        writes: queue.Queue | None = None
        worker = None
        if self.options.pipelined:
            writes = queue.Queue(maxsize=1)
            worker = threading.Thread(target=self._write_loop, args=(writes,),
                                      name="sac-session-writer", daemon=True)
            worker.start()
        self._t0, self._done0 = time.monotonic(), self.writer.next_index
        state, message = "done", ""
        try:
            for step in self.writer.missing_steps():
                if not self._wait_if_paused():
                    state = "cancelled"
                    break
                result = self._acquire(step, stop_on_fault=stop_on_fault)
                if result is None:
                    state = "cancelled"
                    break
                if isinstance(result, str):
                    state, message = "paused", result
                    break
                if self._write_error is not None:
                    break
                if writes is not None:
                    writes.put((step, *result))
                    del result  # the queue owns the frame now: hold no extra one meanwhile
                else:
                    try:
                        self._write(step, *result)
                    except Exception as exc:  # reported below, like the writer thread's
                        self._write_error = exc
                        break
        finally:
            if writes is not None:
                writes.put(None)
                worker.join()
        if isinstance(self._write_error, _ListenerError):
            return self._finish("failed", str(self._write_error))
        if self._write_error is not None:
            return self._finish("failed", f"writing the session failed: {self._write_error}")
        if state == "done" and not self.writer.complete:
            state = "cancelled"
        if state == "done":
            message = f"{total} of {total} steps written"
        elif state == "cancelled":
            message = message or f"cancelled after {self.writer.next_index} of {total} steps"
        return self._finish(state, message)

    def _acquire(self, step: Step, *, stop_on_fault: bool):
        """Show and capture ``step``: (captured, stack, attempts, seen_id), a pause message, or
        None when cancelled."""
        fmt = self.writer.calibration.projector_format
        frame = np.array(self.frame_for_step(step), copy=True)
        check_frame(frame, shape=fmt.array_shape, dtype=fmt.dtype,
                    what=f"projector frame of step {step.index}")
        attempts, reshow, presented = 0, True, None
        while True:
            attempts += 1
            try:
                if reshow:
                    presented = self.projector.show(frame, frame_id=step.frame_id)
                    if self.options.settle_s:
                        time.sleep(self.options.settle_s)
                    reshow = False
                captured = self.camera.capture(timeout_s=self.options.capture_timeout_s)
                try:
                    # the one conversion of the port's frame: the writer and listeners take it
                    stack = as_stack(captured.image, self.writer.calibration.camera_format,
                                     what=f"camera frame of step {step.index}")
                except SacError as exc:
                    raise _Fault(f"wrong-size frame: {exc}", reshow=True) from None
                verdict = self.check.check(step, stack)
                if not verdict.ok:
                    raise _Fault(verdict.reason, reshow=False)
            except (DeviceError, _Fault) as exc:
                reshow = reshow or not isinstance(exc, _Fault) or exc.reshow
                if attempts <= self.options.max_retries:
                    continue
                # Every earlier step was captured; the writer thread may still be finishing
                # the last one, so count steps, not the files already written.
                safe = (f"; the {step.index} frames before it are safe on disk"
                        if step.index else "")  # at step 0 the advice says what is left
                reason = f"step {step.index} ({step.name}) failed {attempts} times, last: {exc}{safe}"
                if stop_on_fault:
                    return reason
                self.pause()
                if not self._wait_if_paused(reason):
                    return None
                attempts, reshow = 0, True
                continue
            if presented is not None:
                captured = replace(captured, meta={**captured.meta,
                                                   "presented_s": presented.timestamp_s})
            return captured, stack, attempts, verdict.seen_id

    def _write_loop(self, writes: queue.Queue) -> None:
        while True:
            item = writes.get()
            if item is None:
                return
            if self._write_error is None:
                try:
                    self._write(*item)
                except Exception as exc:  # reported by run(); keep draining the queue
                    self._write_error = exc
            del item  # do not hold the written frame while waiting for the next one

    def _write(self, step: Step, captured: CapturedFrame, stack, attempts: int, seen_id) -> None:
        entry = self.writer.write(step, captured, stack=stack, attempts=attempts, seen_id=seen_id)
        event = FrameEvent(step, stack, captured, entry)
        for listener in self.listeners:
            try:
                listener(event)
            except Exception as exc:
                raise _ListenerError(f"a frame listener failed at step {step.index} "
                                     f"({type(exc).__name__}: {exc}); the frames up to it are "
                                     "on disk") from exc
        if self.on_progress is not None:
            done, total = self.writer.next_index, len(self.writer.plan)
            elapsed = time.monotonic() - self._t0
            run_done = done - self._done0
            rate = run_done / elapsed if elapsed > 0 and run_done else None
            self.on_progress(Progress(done, total, step, elapsed,
                                      (total - done) / rate if rate else None, rate))
