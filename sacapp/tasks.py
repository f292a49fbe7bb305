"""Background work for the GUI: run a function on a thread, get its result on the GUI thread.

Errors a user can cause (``SacError``, ``DeviceError``) come back as their one-line message;
anything else as ``"<Type>: <message>"`` — never a traceback in the window.
"""

from __future__ import annotations

import os
import queue
import threading

from PySide6.QtCore import QObject, Qt, Signal, Slot

from engine.lab.bench import DeviceError
from engine.errors import SacError


BACKGROUND_NICE = 5  # added to the process's nice value for worker threads


def lower_this_thread(by: int = BACKGROUND_NICE) -> None:
    """Give the calling thread a lower CPU priority than the GUI thread (Linux: nice is per
    thread, and threads it starts inherit it, so a sequencer started from a worker runs its
    camera, writer and rectification threads at this priority too). On a loaded machine the
    GUI thread then waits for the cores behind other processes, not behind our own workers
    (bench/bench_gui.py splits each stall into GUI work, run-queue wait and sleep)."""
    try:
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + by))
    except (AttributeError, OSError):  # not Linux, or not allowed: keep the priority
        pass


def error_text(exc: BaseException) -> str:
    if isinstance(exc, (SacError, DeviceError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


class WorkerPool:
    """Daemon threads that stay alive between jobs, at a lower priority than the GUI thread.

    Starting a thread waits until the new thread has run (``Thread.start`` blocks on it), and
    while an acquisition's threads hold the GIL that wait fell on the GUI thread at every
    result, matte and preview job (bench/bench_gui.py); handing a job to an idle worker is a
    queue put. A new worker starts only when all are busy (a calibration waiting for the
    operator keeps one), so a long job never delays a short one. Daemon threads: a device
    call that never returns cannot keep the application from quitting.
    """

    def __init__(self, *, name: str = "sac-worker"):
        self.name = name
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._idle = 0
        self.workers = 0

    def submit(self, job) -> None:
        """Run ``job()`` on a worker thread (exceptions are the job's to handle)."""
        with self._lock:
            start = self._idle == 0
            if start:
                self.workers += 1
            else:
                self._idle -= 1
        self._jobs.put(job)
        if start:
            threading.Thread(target=self._work, name=f"{self.name}-{self.workers}",
                             daemon=True).start()

    def _work(self) -> None:
        lower_this_thread()
        while True:
            job = self._jobs.get()
            try:
                job()
            finally:
                with self._lock:
                    self._idle += 1


class Tasks(QObject):
    """Runs callables on pooled worker threads; ``busy`` counts the ones not yet delivered."""

    _delivered = Signal(object, object, object)  # callback, result, error text

    def __init__(self, parent=None):
        super().__init__(parent)
        self.busy = 0
        self.pool = WorkerPool()
        self._delivered.connect(self._deliver, Qt.ConnectionType.QueuedConnection)

    def run(self, fn, on_done, on_error, *, name: str = "sac-task") -> None:
        """``fn()`` on a worker; then ``on_done(result)`` or ``on_error(text)`` on the GUI thread."""
        self.busy += 1

        def work():
            threading.current_thread().name = name
            try:
                result = fn()
            except BaseException as exc:  # reported in the window, never lost on a thread
                delivery = (on_error, None, error_text(exc))
            else:
                delivery = (on_done, result, None)
            try:
                self._delivered.emit(*delivery)
            except RuntimeError:  # the window closed meanwhile: nobody to tell
                pass

        self.pool.submit(work)

    @Slot(object, object, object)
    def _deliver(self, callback, result, error) -> None:
        self.busy -= 1
        callback(result if error is None else error)


class LatestJob:
    """One kind of background computation whose newest request is the only one that matters
    (result images for the newest products, the matte for the newest thresholds).

    ``submit(*args)`` runs ``fn(*args)`` on a worker; requests made while it runs are
    coalesced into one run with the newest arguments. ``on_done(result)`` is called on the
    GUI thread for a run only if no newer request is waiting, so a stale result never
    replaces a fresh one.
    """

    def __init__(self, tasks: Tasks, fn, on_done, on_error, *, name: str):
        self.tasks, self.fn, self.on_done, self.on_error, self.name = tasks, fn, on_done, on_error, name
        self._running = False
        self._waiting = None  # the newest arguments not yet run

    @property
    def busy(self) -> bool:
        return self._running or self._waiting is not None

    def submit(self, *args) -> None:
        self._waiting = args
        if not self._running:
            self._next()

    def _next(self) -> None:
        args, self._waiting = self._waiting, None
        self._running = True
        self.tasks.run(lambda: self.fn(*args), self._done, self._failed, name=self.name)

    def _done(self, result) -> None:
        self._running = False
        if self._waiting is not None:
            self._next()
        else:
            self.on_done(result)

    def _failed(self, text: str) -> None:
        self._running = False
        if self._waiting is not None:
            self._next()
        else:
            self.on_error(text)
