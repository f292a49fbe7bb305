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

import numpy as np

XVFB = shutil.which("Xvfb")
HAVE_XLIBS = bool(ctypes.util.find_library("X11") and ctypes.util.find_library("Xrandr"))


class _MonitorInfo(ctypes.Structure):
    _fields_ = [("name", ctypes.c_ulong), ("primary", ctypes.c_int),
                ("automatic", ctypes.c_int), ("noutput", ctypes.c_int),
                ("x", ctypes.c_int), ("y", ctypes.c_int), ("width", ctypes.c_int),
                ("height", ctypes.c_int), ("mwidth", ctypes.c_int), ("mheight", ctypes.c_int),
                ("outputs", ctypes.POINTER(ctypes.c_ulong))]


class _XImage(ctypes.Structure):
    # The leading fields of Xlib's XImage (the function table that follows is not needed).
    _fields_ = [("width", ctypes.c_int), ("height", ctypes.c_int), ("xoffset", ctypes.c_int),
                ("format", ctypes.c_int), ("data", ctypes.POINTER(ctypes.c_ubyte)),
                ("byte_order", ctypes.c_int), ("bitmap_unit", ctypes.c_int),
                ("bitmap_bit_order", ctypes.c_int), ("bitmap_pad", ctypes.c_int),
                ("depth", ctypes.c_int), ("bytes_per_line", ctypes.c_int),
                ("bits_per_pixel", ctypes.c_int), ("red_mask", ctypes.c_ulong),
                ("green_mask", ctypes.c_ulong), ("blue_mask", ctypes.c_ulong)]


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
    x11.XGetImage.restype = ctypes.POINTER(_XImage)
    x11.XGetImage.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_int,
                              ctypes.c_uint, ctypes.c_uint, ctypes.c_ulong, ctypes.c_int]
    x11.XFree.argtypes = [ctypes.c_void_p]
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
    """Screenshot of ``rect = (x, y, width, height)`` of the root window, (rows, cols, 3) RGB.

    Read with ``XGetImage`` from the server itself, independent of Qt.
    """
    x11, _ = _xlibs()
    dpy = x11.XOpenDisplay(display.encode())
    if not dpy:
        raise RuntimeError(f"cannot open X display {display}")
    try:
        x, y, w, h = rect
        z_pixmap, all_planes = 2, 0xFFFFFFFF
        ximage = x11.XGetImage(dpy, x11.XDefaultRootWindow(dpy), x, y, w, h, all_planes, z_pixmap)
        if not ximage:
            raise RuntimeError("XGetImage failed")
        im = ximage.contents
        if im.bits_per_pixel != 32 or im.byte_order != 0 or im.red_mask != 0xFF0000:
            raise RuntimeError(f"unexpected X image layout: {im.bits_per_pixel} bpp, "
                               f"byte order {im.byte_order}, red mask {im.red_mask:#x}")
        line = im.bytes_per_line
        raw = np.ctypeslib.as_array(im.data, shape=(h * line,)).copy()
        # XDestroyImage is a macro: free the pixels, then the structure.
        x11.XFree(im.data)
        x11.XFree(ximage)
    finally:
        x11.XCloseDisplay(dpy)
    bgrx = raw.reshape(h, line)[:, : 4 * w].reshape(h, w, 4)
    return bgrx[..., 2::-1].copy()  # little-endian 0x00RRGGBB -> B, G, R, X in memory
