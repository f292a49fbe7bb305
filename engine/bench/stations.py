"""Calibration stations on real devices: the operator moves the screen and the board.

``operator_stations(projector, camera, ask)`` is the ``devices_at`` of
``engine.calib.procedure.calibrate`` for hardware: whenever the procedure wants the diffuse
screen or the checker board at another depth, ``ask(surface, depth_mm, instruction)`` is
called and must return once the operator has put it there (``sac calibrate`` asks on the
terminal, the lab's wizard with a dialog). The devices are opened once, here.
"""

from __future__ import annotations

import time

from engine.errors import SacError


def prompt(surface: str, depth_mm: float) -> str:
    """What the operator is asked to do (``sac calibrate``'s terminal prompt)."""
    what = "diffuse screen" if surface == "screen" else "checker board"
    return f"Place the {what} {depth_mm:g} mm in front of the vergence point"


class _Settled:
    """A projector port that waits ``settle_s`` after each frame is presented: the procedure
    captures right after ``show``, and a real projector shows the frame some tens of ms later
    (``sac bench check`` measures how long)."""

    def __init__(self, projector, settle_s: float):
        self.inner, self.settle_s = projector, float(settle_s)
        self.frame_shape, self.frame_dtype = projector.frame_shape, projector.frame_dtype

    def open(self) -> None:
        self.inner.open()

    def show(self, frame, *, frame_id):
        presented = self.inner.show(frame, frame_id=frame_id)
        time.sleep(self.settle_s)
        return presented

    def close(self) -> None:
        self.inner.close()


def operator_stations(projector, camera, ask, *, settle_s: float = 0.0):
    """``devices_at(surface, depth_mm)`` asking the operator at each new station; every frame
    is given ``settle_s`` (the bench's ``timing.settle_s``) before its capture."""
    if settle_s > 0:
        projector = _Settled(projector, settle_s)
    projector.open()
    camera.open()
    where = {}

    def devices_at(surface: str, depth_mm: float):
        if where.get("at") != (surface, float(depth_mm)):
            ask(surface, float(depth_mm), prompt(surface, depth_mm))
            where["at"] = (surface, float(depth_mm))
        return projector, camera

    def close() -> None:
        for device in (camera, projector):
            device.close()

    devices_at.close = close
    return devices_at


def terminal_ask(surface: str, depth_mm: float, text: str) -> None:
    """Ask on the terminal; a closed stdin is one line (nobody can move the screen)."""
    try:
        input(f"{text}, then press Enter ")
    except EOFError:
        what = "diffuse screen" if surface == "screen" else "checker board"
        raise SacError(f"sac calibrate on hardware needs an operator to place the {what} "
                       "(stdin is closed)") from None
