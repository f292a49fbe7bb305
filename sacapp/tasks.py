"""Background work for the GUI: run a function on a thread, get its result on the GUI thread.

Errors a user can cause (``SacError``, ``DeviceError``) come back as their one-line message;
anything else as ``"<Type>: <message>"`` — never a traceback in the window.
"""

from __future__ import annotations

import threading

from PySide6.QtCore import QObject, Qt, Signal, Slot

from engine.base.ports import DeviceError
from engine.errors import SacError


def error_text(exc: BaseException) -> str:
    if isinstance(exc, (SacError, DeviceError)):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


class Tasks(QObject):
    """Runs callables on daemon threads; ``busy`` counts the ones not yet delivered."""

    _delivered = Signal(object, object, object)  # callback, result, error text

    def __init__(self, parent=None):
        super().__init__(parent)
        self.busy = 0
        self._delivered.connect(self._deliver, Qt.ConnectionType.QueuedConnection)

    def run(self, fn, on_done, on_error, *, name: str = "sac-task") -> None:
        """``fn()`` on a thread; then ``on_done(result)`` or ``on_error(text)`` on the GUI thread."""
        self.busy += 1

        def work():
            try:
                result = fn()
            except BaseException as exc:  # reported in the window, never lost on a thread
                self._delivered.emit(on_error, None, error_text(exc))
            else:
                self._delivered.emit(on_done, result, None)

        threading.Thread(target=work, name=name, daemon=True).start()

    @Slot(object, object, object)
    def _deliver(self, callback, result, error) -> None:
        self.busy -= 1
        callback(result if error is None else error)
