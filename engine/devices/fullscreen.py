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

Importing this module does not import Qt; ``open``, ``available_screens`` and ``serve_until``
import the Qt side, ``engine.devices.fullscreen_qt`` (the windows and the GUI-thread bridge).
"""

from __future__ import annotations

import threading

import numpy as np

from engine.base.frames import check_frame
from engine.base.ports import DeviceError, OpenedInWith, Presented
from engine.errors import SacError

BACKENDS = ("auto", "opengl", "raster")


def available_screens() -> list[tuple[str, tuple[int, int], float]]:
    """The screens Qt sees: ``[(name, (width_px, height_px), device_pixel_ratio), ...]``.

    Sizes are physical pixels. Creates a ``QGuiApplication`` when none exists.
    """
    qt = _qt()
    qt.ensure_app()
    return qt.on_gui_thread(lambda: [qt.describe(s) for s in qt.QGuiApplication.screens()],
                            timeout_s=10.0)


def serve_until(done: threading.Event, *, timeout_s: float | None = None) -> bool:
    """Process Qt events on this, the GUI thread, until ``done`` is set (or the time-out).

    For ``sac acquire``: open the projector on the main thread, run the sequencer on a worker
    (its ``show`` calls are handed to this thread), and serve the window here until the run
    ends. Returns whether ``done`` was set. Inside the GUI, its own event loop does this.
    """
    qt = _qt()
    if qt.QGuiApplication.instance() is None or not qt.on_gui_thread_now():
        raise SacError("serve_until must be called on the thread that opened the projector")
    return qt.pump_until(done.is_set, float("inf") if timeout_s is None else timeout_s)


class FullscreenProjector(OpenedInWith):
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
        self._qt.ensure_app()
        self._qt.on_gui_thread(self._open_on_gui, timeout_s=self.present_timeout_s + 10.0)

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        """Show ``frame`` and return once it is presented, with the presentation time.

        Raises ``SacError`` for a frame of the wrong shape/dtype, ``DeviceError`` when it was
        not presented within ``present_timeout_s``.
        """
        if self._window is None:
            raise SacError(f"fullscreen projector {self.screen_name}: show() before open()")
        check_frame(frame, shape=self.frame_shape, dtype=self.frame_dtype,
                    what=f"projector frame {frame_id}")
        image = self._qt.to_qimage(frame[0])  # built here: QImage is safe off the GUI thread
        done, box = threading.Event(), {}

        def presented(timestamp_s: float) -> None:
            box["t"] = timestamp_s
            done.set()

        window = self._window
        self._qt.post_to_gui(lambda: window.present(image, int(frame_id), presented))
        if not self._qt.wait_pumping(done, self.present_timeout_s):
            raise DeviceError(f"fullscreen projector {self.screen_name}: frame {frame_id} not "
                              f"presented within {self.present_timeout_s:g} s")
        return Presented(frame_id=int(frame_id), timestamp_s=box["t"])

    def close(self) -> None:
        window, self._window = self._window, None
        if window is not None:
            self._qt.on_gui_thread(window.close, timeout_s=5.0)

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
        name, size_px, dpr = qt.describe(screen)
        if size_px != (cols, rows):
            raise SacError(f"screen {name} is {size_px[0]}x{size_px[1]} px, projector frames "
                           f"are {cols}x{rows} (cols x rows); set the projector's native mode")
        window = self._make_window(screen)
        if not qt.pump_until(window.is_ready, self.present_timeout_s + 5.0):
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
            if kind == "raster" or qt.pump_until(window.is_ready, 5.0) and window.gl_ok():
                self.backend_used = kind
                # Drivers override the requested swap interval: record what was granted.
                self.swap_interval = window.context().format().swapInterval() \
                    if kind == "opengl" else None
                return window
            window.close()
        raise SacError(f"fullscreen projector: no OpenGL context on screen {screen.name()}; "
                       "use backend='raster'")


def _qt():
    """The Qt side (``engine.devices.fullscreen_qt``), imported on first use."""
    from engine.devices import fullscreen_qt

    return fullscreen_qt
