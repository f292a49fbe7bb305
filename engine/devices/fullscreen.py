"""The fullscreen projector adapter: a frameless Qt window showing frames pixel for pixel.

The projector is an extra screen of the computer. The window is placed on the screen whose
``QScreen.name()`` the user gives (never an index: Qt's order differs from the system's), fills
it, and draws each frame at the projector's *physical* size, whatever the device pixel ratio
(Qt 6 always scales by it; a frame drawn at logical size is resampled). See
``docs/devices.md`` and ``../shared/design/bench-practice.md``.

Presentation is reported per frame. With the default OpenGL window the timestamp is taken on
``frameSwapped`` after ``glFinish``, i.e. once the frame has left for the display; a raster
window (no OpenGL) is stamped after its paint, backing-store flush and an X round trip, which
says the server has the pixels but not that a refresh has shown them. Neither knows the
projector's own latency (20-30 ms is usual): verify through the camera with a frame-id code.

Two ways to run: standalone (``sac acquire`` without the GUI), where the adapter creates the
``QGuiApplication`` if there is none and ``show`` pumps Qt events until the frame is presented;
and inside the GUI, where the window lives on the GUI thread and ``show`` called from a worker
thread hands the frame over to it and waits on an event the presentation callback sets.

Importing this module does not import Qt; ``open`` and ``available_screens`` do.
"""

from __future__ import annotations

import threading
import time
import types

import numpy as np

from engine.base.frames import check_frame
from engine.base.ports import DeviceError, Presented
from engine.errors import SacError

BACKENDS = ("auto", "opengl", "raster")
_QT: types.SimpleNamespace | None = None  # Qt classes, built on first use


def available_screens() -> list[tuple[str, tuple[int, int], float]]:
    """The screens Qt sees: ``[(name, (width_px, height_px), device_pixel_ratio), ...]``.

    Sizes are physical pixels. Creates a ``QGuiApplication`` when none exists.
    """
    qt = _qt()
    _ensure_app(qt)
    return _on_gui_thread(qt, lambda: [_describe(s) for s in qt.QGuiApplication.screens()],
                          timeout_s=10.0)


def serve_until(done: threading.Event, *, timeout_s: float | None = None) -> bool:
    """Process Qt events on this, the GUI thread, until ``done`` is set (or the time-out).

    For ``sac acquire``: open the projector on the main thread, run the sequencer on a worker
    (its ``show`` calls are handed to this thread), and serve the window here until the run
    ends. Returns whether ``done`` was set. Inside the GUI, its own event loop does this.
    """
    qt = _qt()
    if qt.QGuiApplication.instance() is None or not _on_gui_thread_now(qt):
        raise SacError("serve_until must be called on the thread that opened the projector")
    return _pump_until(qt, done.is_set, float("inf") if timeout_s is None else timeout_s)


class FullscreenProjector:
    """A ``Projector`` that is a fullscreen window on the screen called ``screen_name``.

    Parameters
    ----------
    screen_name : ``QScreen.name()`` of the projector's screen (see ``available_screens``).
    frame_shape : (1, rows, cols) grey or (1, rows, cols, 3) RGB; (rows, cols) must be the
        screen's native size.
    frame_dtype : "uint8", or "uint16" for grey frames (shown at the display's 8 bits).
    present_timeout_s : how long ``show`` waits for a frame to be presented.
    backend : "opengl" (frameSwapped timestamps), "raster" (paint + flush), or "auto" (OpenGL
        when a context can be made, else raster).
    """

    def __init__(self, screen_name: str, *, frame_shape: tuple[int, ...],
                 frame_dtype="uint8", present_timeout_s: float = 5.0, backend: str = "auto"):
        shape = tuple(int(n) for n in frame_shape)
        if len(shape) not in (3, 4) or shape[0] != 1 or (len(shape) == 4 and shape[3] != 3):
            raise SacError(f"frame_shape={tuple(frame_shape)} must be (1, rows, cols) or "
                           "(1, rows, cols, 3): one fullscreen window drives one projector")
        dtype = np.dtype(frame_dtype)
        if dtype not in (np.uint8, np.uint16) or (dtype == np.uint16 and len(shape) == 4):
            raise SacError(f"frame_dtype={frame_dtype} must be uint8, or uint16 for grey frames")
        if backend not in BACKENDS:
            raise SacError(f"backend={backend!r} must be one of {', '.join(BACKENDS)}")
        self.screen_name = str(screen_name)
        self.frame_shape = shape
        self.frame_dtype = dtype
        self.present_timeout_s = float(present_timeout_s)
        self.backend = backend
        self.backend_used: str | None = None
        self.device_pixel_ratio: float | None = None
        self.swap_interval: int | None = None  # granted by the driver (OpenGL backend)
        self._qt = None
        self._window = None

    # Projector port ---------------------------------------------------------------------
    def open(self) -> None:
        """Open the window on ``screen_name``; ``SacError`` when that cannot be exact."""
        self._qt = _qt()
        _ensure_app(self._qt)
        _on_gui_thread(self._qt, self._open_on_gui, timeout_s=self.present_timeout_s + 10.0)

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        """Show ``frame`` and return once it is presented, with the presentation time.

        Raises ``SacError`` for a frame of the wrong shape/dtype, ``DeviceError`` when it was
        not presented within ``present_timeout_s``.
        """
        if self._window is None:
            raise SacError(f"fullscreen projector {self.screen_name}: show() before open()")
        check_frame(frame, shape=self.frame_shape, dtype=self.frame_dtype,
                    what=f"projector frame {frame_id}")
        image = _to_qimage(self._qt, frame[0])  # built here: QImage is safe off the GUI thread
        done, box = threading.Event(), {}

        def presented(timestamp_s: float) -> None:
            box["t"] = timestamp_s
            done.set()

        window = self._window
        _post_to_gui(self._qt, lambda: window.present(image, int(frame_id), presented))
        if not _wait_pumping(self._qt, done, self.present_timeout_s):
            raise DeviceError(f"fullscreen projector {self.screen_name}: frame {frame_id} not "
                              f"presented within {self.present_timeout_s:g} s")
        return Presented(frame_id=int(frame_id), timestamp_s=box["t"])

    def close(self) -> None:
        window, self._window = self._window, None
        if window is not None:
            _on_gui_thread(self._qt, window.close, timeout_s=5.0)

    def __enter__(self) -> "FullscreenProjector":
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # GUI-thread side -----------------------------------------------------------------------
    def _open_on_gui(self) -> None:
        qt = self._qt
        screens = qt.QGuiApplication.screens()
        names = ", ".join(s.name() for s in screens) or "none"
        if len(screens) < 2:
            raise SacError(f"fullscreen projector needs its own screen; Qt sees only {names}")
        matches = [s for s in screens if s.name() == self.screen_name]
        if not matches:
            raise SacError(f"screen_name={self.screen_name!r} is not a screen; available: {names}")
        screen = matches[0]
        rows, cols = self.frame_shape[1:3]
        name, size_px, dpr = _describe(screen)
        if size_px != (cols, rows):
            raise SacError(f"screen {name} is {size_px[0]}x{size_px[1]} px, projector frames "
                           f"are {cols}x{rows} (cols x rows); set the projector's native mode")
        window = self._make_window(screen)
        if not _pump_until(qt, window.is_ready, self.present_timeout_s + 5.0):
            window.close()
            raise SacError(f"fullscreen window on screen {name} was not shown within "
                           f"{self.present_timeout_s + 5.0:g} s")
        wdpr = window.devicePixelRatio()
        covered = (round(window.width() * wdpr), round(window.height() * wdpr))
        on = window.screen().name() if window.screen() is not None else "none"
        if covered != (cols, rows) or on != name:
            window.close()
            raise SacError(f"fullscreen window on screen {on} covers {covered[0]}x{covered[1]} "
                           f"physical px at device pixel ratio {wdpr:g}, expected {cols}x{rows} "
                           f"on {name}; set the projector output to 100% scaling")
        self.device_pixel_ratio = float(wdpr)
        self._window = window

    def _make_window(self, screen):
        qt = self._qt
        kinds = {"auto": ("opengl", "raster"), "opengl": ("opengl",),
                 "raster": ("raster",)}[self.backend]
        rows, cols = self.frame_shape[1:3]
        dpr = float(screen.devicePixelRatio())
        if not ((cols / dpr).is_integer() and (rows / dpr).is_integer()):
            # Qt's OpenGL paint engine flips y with the fractional logical height and lands one
            # row off (seen: 1024x768 at QT_SCALE_FACTOR=1.25); the raster path stays exact.
            if self.backend == "opengl":
                raise SacError(f"backend='opengl' cannot show {cols}x{rows} frames exactly at "
                               f"device pixel ratio {dpr:g} on screen {screen.name()} (logical "
                               f"size {cols / dpr:g}x{rows / dpr:g}); use backend='raster' or "
                               "set the projector output to 100% scaling")
            kinds = ("raster",)
        for kind in kinds:
            window = qt.GLWindow() if kind == "opengl" else qt.RasterWindow()
            # Order matters: flags recreate the native window, which drops its screen.
            window.setFlags(qt.Qt.WindowType.Window | qt.Qt.WindowType.FramelessWindowHint
                            | qt.Qt.WindowType.WindowStaysOnTopHint)
            window.setScreen(screen)
            window.setGeometry(screen.geometry())
            window.setCursor(qt.Qt.CursorShape.BlankCursor)  # a cursor would be projected
            window.showFullScreen()
            if kind == "raster" or _pump_until(qt, window.is_ready, 5.0) and window.gl_ok():
                self.backend_used = kind
                # Drivers override the requested swap interval: record what was granted.
                self.swap_interval = window.context().format().swapInterval() \
                    if kind == "opengl" else None
                return window
            window.close()
        raise SacError(f"fullscreen projector: no OpenGL context on screen {screen.name()}; "
                       "use backend='raster'")


# Qt plumbing, imported on first use ----------------------------------------------------------
def _qt() -> types.SimpleNamespace:
    global _QT
    if _QT is not None:
        return _QT
    from PySide6.QtCore import QEventLoop, QObject, QPointF, Qt, QThread, QTimer, Signal, Slot
    from PySide6.QtGui import QGuiApplication, QImage, QPainter, QRasterWindow, QSurfaceFormat
    from PySide6.QtOpenGL import QOpenGLWindow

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

    _QT = types.SimpleNamespace(QGuiApplication=QGuiApplication, QImage=QImage, Qt=Qt,
                                QThread=QThread, QEventLoop=QEventLoop, Bridge=Bridge,
                                GLWindow=GLWindow, RasterWindow=RasterWindow, bridge=None,
                                bridge_app=None, owned_app=None)
    return _QT


def _ensure_app(qt) -> None:
    app = qt.QGuiApplication.instance()
    if app is None:
        # Standalone (``sac acquire``): this thread becomes the GUI thread. Qt would abort the
        # process without a display, so that is asked first.
        from engine.devices.display import display_problem

        problem = display_problem(command="sac ...")
        if problem:
            raise SacError(f"fullscreen projector: {problem}")
        app = qt.QGuiApplication(["sac-projector"])
        qt.owned_app = app
    if qt.bridge is None or qt.bridge_app is not app:
        bridge = qt.Bridge()
        if bridge.thread() is not app.thread():
            bridge.moveToThread(app.thread())
        qt.bridge, qt.bridge_app = bridge, app


def _on_gui_thread_now(qt) -> bool:
    return qt.QThread.currentThread() == qt.QGuiApplication.instance().thread()


def _post_to_gui(qt, fn) -> None:
    if _on_gui_thread_now(qt):
        fn()
    else:
        qt.bridge.request.emit(fn)


def _on_gui_thread(qt, fn, *, timeout_s: float):
    """Run ``fn`` on the GUI thread and return its result (exceptions are re-raised here)."""
    if _on_gui_thread_now(qt):
        return fn()
    done, box = threading.Event(), {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc
        done.set()

    qt.bridge.request.emit(run)
    if not done.wait(timeout_s):
        raise DeviceError(f"fullscreen projector: the GUI thread did not answer within "
                          f"{timeout_s:g} s (is its event loop running?)")
    if "error" in box:
        raise box["error"]
    return box.get("value")


def _pump_until(qt, predicate, timeout_s: float) -> bool:
    """Process Qt events on this (GUI) thread until ``predicate()`` or the time-out."""
    app = qt.QGuiApplication.instance()
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        app.processEvents(qt.QEventLoop.ProcessEventsFlag.AllEvents, 5)
        time.sleep(0.0005)
    return True


def _wait_pumping(qt, done: threading.Event, timeout_s: float) -> bool:
    """Wait for ``done``: pump events if this is the GUI thread, else just wait."""
    if _on_gui_thread_now(qt):
        return _pump_until(qt, done.is_set, timeout_s)
    return done.wait(timeout_s)


def _describe(screen) -> tuple[str, tuple[int, int], float]:
    dpr = float(screen.devicePixelRatio())
    geom = screen.geometry()
    return screen.name(), (round(geom.width() * dpr), round(geom.height() * dpr)), dpr


def _to_qimage(qt, frame_rc: np.ndarray):
    """(rows, cols) uint8/uint16 or (rows, cols, 3) uint8 RGB -> a QImage owning its pixels."""
    frame_rc = np.ascontiguousarray(frame_rc)
    rows, cols = frame_rc.shape[:2]
    fmt = qt.QImage.Format
    if frame_rc.ndim == 3:
        kind = fmt.Format_RGB888
    else:
        kind = fmt.Format_Grayscale16 if frame_rc.dtype == np.uint16 else fmt.Format_Grayscale8
    image = qt.QImage(frame_rc.data, cols, rows, frame_rc.strides[0], kind)
    return image.copy()  # detach from the numpy buffer the caller may reuse
