"""Entry point of the ``sacapp`` GUI."""

from __future__ import annotations

import os
import sys


def prefer_x11(environ=os.environ) -> None:
    """On a Wayland desktop, run on X11 (XWayland) unless the user chose a platform.

    Wayland compositors ignore window placement, so a fullscreen projector window could not be
    put on the projector's screen (docs/gui.md, bench practice).
    """
    if environ.get("WAYLAND_DISPLAY") and environ.get("DISPLAY") and "QT_QPA_PLATFORM" not in environ:
        environ["QT_QPA_PLATFORM"] = "xcb"


def main(argv: list[str] | None = None) -> int:
    prefer_x11()
    from PySide6.QtWidgets import QApplication

    from sacapp.main_window import MainWindow

    app = QApplication.instance() or QApplication(sys.argv if argv is None else argv)
    window = MainWindow()
    window.show()
    return app.exec()


if __name__ == "__main__":
    sys.exit(main())
