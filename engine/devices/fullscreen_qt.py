"""The fullscreen projector's Qt side: its windows, the GUI-thread bridge and event pumping.

Qt-only: imported by ``engine.devices.fullscreen`` when a projector is opened or the screens are
listed, never by ``import engine`` (``tests/test_headless.py``; the import-linter contract in
``pyproject.toml`` allows Qt here and nowhere else in the engine).
"""

from __future__ import annotations

import threading
import time
import types

import numpy as np
from PySide6.QtCore import QEventLoop, QObject, QPointF, Qt, QThread, QTimer, Signal, Slot
from PySide6.QtGui import QGuiApplication, QImage, QPainter, QRasterWindow, QSurfaceFormat
from PySide6.QtOpenGL import QOpenGLWindow

from engine.base.ports import DeviceError
from engine.errors import SacError

# The bridge to the GUI thread of the current application, and the application the adapter
# made itself (standalone ``sac acquire``), if any.
_state = types.SimpleNamespace(bridge=None, bridge_app=None, owned_app=None)


class Bridge(QObject):
    """Lives on the GUI thread; runs the callables other threads emit to it."""

    request = Signal(object)

    def __init__(self):
        super().__init__()
        self.request.connect(self.run, Qt.ConnectionType.QueuedConnection)

    @Slot(object)
    def run(self, fn) -> None:
        fn()

def draw(window, painter) -> None:
    painter.setCompositionMode(QPainter.CompositionMode.CompositionMode_Source)
    painter.setRenderHint(QPainter.RenderHint.SmoothPixmapTransform, False)
    if window.image is None:
        painter.fillRect(0, 0, window.width(), window.height(), Qt.GlobalColor.black)
    else:
        # The image carries the window's device pixel ratio, so its logical size times
        # that ratio is the physical frame: drawn 1:1, never resampled.
        window.image.setDevicePixelRatio(window.devicePixelRatio())
        painter.drawImage(QPointF(0, 0), window.image)

class PresentMixin:
    def _init_present(self):
        self.image = None
        self.painted_id = None
        self.waiting: dict[int, object] = {}
        self.swaps = 0

    def present(self, image, frame_id, callback) -> None:
        self.image = image
        self.pending_id = frame_id
        self.waiting[frame_id] = callback
        self.update()

    def _stamp(self, frame_id) -> None:
        t = time.monotonic()
        callback = self.waiting.pop(frame_id, None) if frame_id is not None else None
        if callback is not None:
            callback(t)

class GLWindow(QOpenGLWindow, PresentMixin):
    def __init__(self):
        super().__init__()
        fmt = QSurfaceFormat()
        fmt.setSwapInterval(1)  # one frame per refresh; drivers may override (read back)
        self.setFormat(fmt)
        self._init_present()
        self.pending_id = None
        self.frameSwapped.connect(self._swapped)

    def gl_ok(self) -> bool:
        ctx = self.context()
        return ctx is not None and ctx.isValid()

    def is_ready(self) -> bool:
        return self.isExposed() and self.swaps > 0

    def paintGL(self) -> None:
        painter = QPainter(self)
        draw(self, painter)
        painter.end()
        self.painted_id, self.pending_id = self.pending_id, None

    def _swapped(self) -> None:
        # frameSwapped follows the (blocking) swap; glFinish waits for the GPU as well.
        self.makeCurrent()
        self.context().functions().glFinish()
        self.swaps += 1
        painted, self.painted_id = self.painted_id, None
        self._stamp(painted)

class RasterWindow(QRasterWindow, PresentMixin):
    def __init__(self):
        super().__init__()
        self._init_present()
        self.pending_id = None

    def gl_ok(self) -> bool:
        return True

    def is_ready(self) -> bool:
        return self.isExposed() and self.swaps > 0

    def paintEvent(self, event) -> None:
        painter = QPainter(self)
        draw(self, painter)
        painter.end()
        painted, self.pending_id = self.pending_id, None
        # The backing store is flushed when this handler returns; stamp after that and
        # after a round trip to the window system, from the next event-loop turn.
        QTimer.singleShot(0, lambda: self._flushed(painted))

    def _flushed(self, painted) -> None:
        QGuiApplication.sync()
        self.swaps += 1
        self._stamp(painted)


def ensure_app() -> None:
    app = QGuiApplication.instance()
    if app is None:
        # Standalone (``sac acquire``): this thread becomes the GUI thread. Qt would abort the
        # process without a display, so that is asked first.
        from engine.devices.display import display_problem

        problem = display_problem(command="sac ...")
        if problem:
            raise SacError(f"fullscreen projector: {problem}")
        app = QGuiApplication(["sac-projector"])
        _state.owned_app = app
    if _state.bridge is None or _state.bridge_app is not app:
        bridge = Bridge()
        if bridge.thread() is not app.thread():
            bridge.moveToThread(app.thread())
        _state.bridge, _state.bridge_app = bridge, app


def on_gui_thread_now() -> bool:
    return QThread.currentThread() == QGuiApplication.instance().thread()


def post_to_gui(fn) -> None:
    if on_gui_thread_now():
        fn()
    else:
        _state.bridge.request.emit(fn)


def on_gui_thread(fn, *, timeout_s: float):
    """Run ``fn`` on the GUI thread and return its result (exceptions are re-raised here)."""
    if on_gui_thread_now():
        return fn()
    done, box = threading.Event(), {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc
        done.set()

    _state.bridge.request.emit(run)
    if not done.wait(timeout_s):
        raise DeviceError(f"fullscreen projector: the GUI thread did not answer within "
                          f"{timeout_s:g} s (is its event loop running?)")
    if "error" in box:
        raise box["error"]
    return box.get("value")


def pump_until(predicate, timeout_s: float) -> bool:
    """Process Qt events on this (GUI) thread until ``predicate()`` or the time-out."""
    app = QGuiApplication.instance()
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        app.processEvents(QEventLoop.ProcessEventsFlag.AllEvents, 5)
        time.sleep(0.0005)
    return True


def wait_pumping(done: threading.Event, timeout_s: float) -> bool:
    """Wait for ``done``: pump events if this is the GUI thread, else just wait."""
    if on_gui_thread_now():
        return pump_until(done.is_set, timeout_s)
    return done.wait(timeout_s)


def describe(screen) -> tuple[str, tuple[int, int], float]:
    dpr = float(screen.devicePixelRatio())
    geom = screen.geometry()
    return screen.name(), (round(geom.width() * dpr), round(geom.height() * dpr)), dpr


def to_qimage(frame_rc: np.ndarray):
    """(rows, cols) uint8/uint16 or (rows, cols, 3) uint8 RGB -> a QImage owning its pixels."""
    frame_rc = np.ascontiguousarray(frame_rc)
    rows, cols = frame_rc.shape[:2]
    fmt = QImage.Format
    if frame_rc.ndim == 3:
        kind = fmt.Format_RGB888
    else:
        kind = fmt.Format_Grayscale16 if frame_rc.dtype == np.uint16 else fmt.Format_Grayscale8
    image = QImage(frame_rc.data, cols, rows, frame_rc.strides[0], kind)
    return image.copy()  # detach from the numpy buffer the caller may reuse
