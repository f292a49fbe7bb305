"""An Xvfb server with named RandR monitors, so Qt sees several ``QScreen``s by name.

Xvfb has one output; its ``+xinerama`` mode stacks every screen at (0, 0). Instead one wide
screen is split into RandR 1.5 monitors (what ``xrandr --setmonitor`` does), which Qt 6 turns
into one QScreen per monitor. ``-noreset`` keeps the monitors when the last client leaves.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import shutil
import subprocess

import cv2
import numpy as np

XVFB = shutil.which("Xvfb")
IMPORT = shutil.which("import")  # ImageMagick, for screenshots independent of Qt


class _MonitorInfo(ctypes.Structure):
    _fields_ = [("name", ctypes.c_ulong), ("primary", ctypes.c_int),
                ("automatic", ctypes.c_int), ("noutput", ctypes.c_int),
                ("x", ctypes.c_int), ("y", ctypes.c_int), ("width", ctypes.c_int),
                ("height", ctypes.c_int), ("mwidth", ctypes.c_int), ("mheight", ctypes.c_int),
                ("outputs", ctypes.POINTER(ctypes.c_ulong))]


def _xlibs():
    x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    xrr = ctypes.CDLL(ctypes.util.find_library("Xrandr") or "libXrandr.so.2")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XDefaultRootWindow.restype = ctypes.c_ulong
    x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x11.XInternAtom.restype = ctypes.c_ulong
    x11.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x11.XSync.argtypes = [ctypes.c_void_p, ctypes.c_int]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    xrr.XRRAllocateMonitor.restype = ctypes.POINTER(_MonitorInfo)
    xrr.XRRAllocateMonitor.argtypes = [ctypes.c_void_p, ctypes.c_int]
    xrr.XRRSetMonitor.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(_MonitorInfo)]
    return x11, xrr


def set_monitors(display: str, monitors: list[tuple[str, int, int, int, int]]) -> None:
    """Replace the server's monitors by ``(name, x, y, width, height)`` rectangles."""
    x11, xrr = _xlibs()
    dpy = x11.XOpenDisplay(display.encode())
    if not dpy:
        raise RuntimeError(f"cannot open X display {display}")
    root = x11.XDefaultRootWindow(dpy)
    for i, (name, x, y, w, h) in enumerate(monitors):
        info = xrr.XRRAllocateMonitor(dpy, 0)
        m = info.contents
        m.name = x11.XInternAtom(dpy, name.encode(), 0)
        m.primary, m.automatic, m.noutput = int(i == 0), 0, 0
        m.x, m.y, m.width, m.height = x, y, w, h
        m.mwidth, m.mheight = w * 254 // 960, h * 254 // 960  # 96 dpi
        xrr.XRRSetMonitor(dpy, root, info)
    # The output's own automatic monitor ("screen", spanning all) stays: Xvfb refuses to
    # delete it, so Qt lists it as one more screen.
    x11.XSync(dpy, 0)
    x11.XCloseDisplay(dpy)


@contextlib.contextmanager
def xvfb_monitors(monitors: list[tuple[str, int, int]], *, split: bool = True):
    """Start Xvfb with monitors ``(name, width, height)`` side by side; yield the display.

    Yields (display, {name: (x, y, width, height)}). ``split=False`` leaves the server's one
    output monitor (named "screen") alone.
    """
    rects, x = {}, 0
    for name, w, h in monitors:
        rects[name] = (x, 0, w, h)
        x += w
    height = max(h for _, _, h in monitors)
    read_fd, write_fd = os.pipe()
    proc = subprocess.Popen([XVFB, "-displayfd", str(write_fd), "-noreset", "-nolisten", "tcp",
                             "-screen", "0", f"{x}x{height}x24"], pass_fds=(write_fd,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write_fd)
    try:
        with os.fdopen(read_fd) as r:
            number = r.readline().strip()
        if not number:
            raise RuntimeError("Xvfb did not start")
        display = f":{number}"
        if split:
            set_monitors(display, [(n, *rects[n]) for n, _, _ in monitors])
        yield display, rects
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


def grab(display: str, rect: tuple[int, int, int, int]) -> np.ndarray:
    """Screenshot of ``rect = (x, y, width, height)`` of the root window, (rows, cols, 3) RGB."""
    png = subprocess.run([IMPORT, "-display", display, "-window", "root", "png:-"],
                         capture_output=True, check=True, timeout=20).stdout
    shot = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    x, y, w, h = rect
    return cv2.cvtColor(shot[y:y + h, x:x + w], cv2.COLOR_BGR2RGB)
