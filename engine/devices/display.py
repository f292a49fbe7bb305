"""Is there a display Qt can open windows on? Asked before Qt is started, because Qt aborts
the whole process (with a hint about plugins that is usually wrong) when there is none.

``display_problem()`` returns None when a window can be opened, else one line saying what is
missing and what to set or install. It imports no Qt and takes milliseconds: it reads the
environment, connects to the X server's socket or checks the Wayland socket, and looks for
the xcb cursor library Qt >= 6.5 needs.
"""

from __future__ import annotations

import ctypes.util
import os
import socket
import sys

# Platforms that draw without a window system (tests, screenshots) or on the framebuffer.
HEADLESS_PLATFORMS = ("offscreen", "minimal", "vnc", "eglfs", "linuxfb", "vkkhrdisplay")
HINT = ("run it on the lab computer's desktop, over ssh -X, or under a virtual display "
        "(apt-get install xvfb; xvfb-run -a {command})")


def _x_server_reachable(display: str, *, timeout_s: float = 1.0) -> bool:
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not number.isdigit():
        return False
    if host in ("", "unix") or host.startswith("/"):
        path = host if host.startswith("/") else f"/tmp/.X11-unix/X{number}"
        for address in (path, "\0" + path):  # file socket, or Linux's abstract namespace
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
                s.settimeout(timeout_s)
                try:
                    s.connect(address)
                    return True
                except OSError:
                    continue
        if host == "":
            host = "localhost"
        else:
            return False
    try:
        with socket.create_connection((host, 6000 + int(number)), timeout=timeout_s):
            return True
    except OSError:
        return False


def _wayland_socket(environ) -> str | None:
    name = environ.get("WAYLAND_DISPLAY", "wayland-0")
    if os.path.isabs(name):
        return name if os.path.exists(name) else None
    runtime = environ.get("XDG_RUNTIME_DIR")
    path = os.path.join(runtime, name) if runtime else None
    return path if path and os.path.exists(path) else None


def display_problem(environ=None, *, platform: str | None = None, command: str = "COMMAND") -> str | None:
    """None if Qt can open windows, else one line: what is missing and what to do.

    Parameters
    ----------
    environ : the environment to judge (default ``os.environ``).
    platform : ``sys.platform`` (default: this one); only Linux and other X11/Wayland systems
        can lack a display.
    command : the command line named in the advice (``xvfb-run -a COMMAND``).
    """
    hint = HINT.format(command=command)
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if platform.startswith(("win", "darwin", "cygwin")):
        return None
    chosen = environ.get("QT_QPA_PLATFORM", "").split(":")[0].strip()
    if chosen in HEADLESS_PLATFORMS:
        return None
    wayland = chosen == "wayland" or (not chosen and environ.get("WAYLAND_DISPLAY")
                                      and not environ.get("DISPLAY"))
    if wayland:
        if _wayland_socket(environ):
            return None
        return (f"no display: the Wayland compositor socket {environ.get('WAYLAND_DISPLAY', 'wayland-0')} "
                f"is not there (is XDG_RUNTIME_DIR set?); {hint}")
    display = environ.get("DISPLAY")
    if not display:
        return f"no display: DISPLAY is not set; {hint}"
    if not _x_server_reachable(display):
        return f"no display: cannot connect to the X server at DISPLAY={display}; {hint}"
    if ctypes.util.find_library("xcb-cursor") is None:
        return ("Qt cannot use the X display: the system library libxcb-cursor0 is missing "
                "(sudo apt-get install libxcb-cursor0, or bash .ci/system-deps)")
    return None
