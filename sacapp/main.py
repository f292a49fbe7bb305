"""Entry point of the ``sacapp`` GUI."""

from __future__ import annotations

import argparse
import os
import sys


def prefer_x11(environ=os.environ) -> None:
    """On a Wayland desktop, run on X11 (XWayland) unless the user chose a platform.

    Wayland compositors ignore window placement, so a fullscreen projector window could not be
    put on the projector's screen (docs/gui.md, bench practice).
    """
    if environ.get("WAYLAND_DISPLAY") and environ.get("DISPLAY") and "QT_QPA_PLATFORM" not in environ:
        environ["QT_QPA_PLATFORM"] = "xcb"


def build_parser() -> argparse.ArgumentParser:
    """``sacapp`` options; parsed before Qt starts, so --help and --version need no display."""
    from engine import __version__

    parser = argparse.ArgumentParser(
        prog="sacapp", description="The sac lab application: calibrate, acquire, reconstruct and "
        "relight on the simulated bench or on a real projector and camera (docs/gui.md).",
        epilog="Qt options (e.g. -platform offscreen, -style fusion) are passed on to Qt. "
               "Without a display, run it under xvfb-run -a sacapp.")
    parser.add_argument("--version", action="version", version=f"sacapp {__version__}")
    parser.add_argument("--bench", default=None, metavar="FILE",
                        help="open this bench file (sac bench new); default: the last one used, "
                             "else the simulated bench")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Start the GUI; without a usable display, one line on stderr and exit code 2."""
    words = sys.argv[1:] if argv is None else list(argv)
    args, qt_args = build_parser().parse_known_args(words)  # exits for --help / --version
    if args.bench:
        from engine.lab.bench import load_bench
        from engine.errors import SacError

        try:
            load_bench(args.bench)  # a wrong field: one line before any window opens
        except SacError as exc:
            print(f"sacapp: error: {exc}", file=sys.stderr)
            return 2
    prefer_x11()
    if "-platform" not in qt_args:
        from engine.lab.bench import display_problem

        problem = display_problem(command="sacapp")
        if problem:
            print(f"sacapp: error: {problem}", file=sys.stderr)
            return 2
    from PySide6.QtWidgets import QApplication

    from sacapp.main_window import MainWindow

    app = QApplication.instance() or QApplication(["sacapp", *qt_args])
    window = MainWindow(bench_file=args.bench)
    window.show()
    return app.exec()


if __name__ == "__main__":
    sys.exit(main())
