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


def operator_stations(projector, camera, ask, *, settle_s: float = 0.0, frame_id: dict | None = None,
                      review=None):
    """``devices_at(surface, depth_mm)`` asking the operator at each new station; every frame
    is given ``settle_s`` (the bench's ``timing.settle_s``) before its capture, and with the
    rig's ``frame_id`` card every capture is checked to show the frame just shown, and taken
    again if not (``engine.bench.frame_check``).
    ``review(detections) -> bool`` is shown what each station's captures showed and accepts
    them or has the station taken again (``engine.calib.detections``; e.g. :func:`terminal_review`)."""
    if settle_s > 0:
        projector = _Settled(projector, settle_s)
    projector.open()
    camera.open()
    devices = (projector, camera)
    where = {}

    def devices_at(surface: str, depth_mm: float):
        if where.get("at") != (surface, float(depth_mm)):
            ask(surface, float(depth_mm), prompt(surface, depth_mm))
            where["at"] = (surface, float(depth_mm))
        return projector, camera

    def close() -> None:
        for device in reversed(devices):
            device.close()

    devices_at.close = close
    if review is not None:
        devices_at.review = review
    if frame_id:
        from engine.bench.frame_check import checked_stations

        return checked_stations(devices_at, frame_id)
    devices_at.retaken = lambda: 0
    return devices_at


def terminal_ask(surface: str, depth_mm: float, text: str) -> None:
    """Ask on the terminal; a closed stdin is one line (nobody can move the screen)."""
    try:
        input(f"{text}, then press Enter ")
    except EOFError:
        what = "diffuse screen" if surface == "screen" else "checker board"
        raise SacError(f"sac calibrate on hardware needs an operator to place the {what} "
                       "(stdin is closed)") from None


REVIEW_CHOICES = "[Enter] accept, r retake, q quit"


def terminal_review(detections) -> bool:
    """``sac calibrate``'s review of a station: print what was detected, then accept (Enter),
    retake (r) or quit (q: one line, nothing written)."""
    print("\n".join(detections.lines()), flush=True)
    while True:
        try:
            answer = input(f"{REVIEW_CHOICES} ").strip().lower()
        except EOFError:
            raise SacError(f"sac calibrate: the {detections.station} needs the operator's review "
                           "(stdin is closed)") from None
        if answer in ("", "a"):
            return True
        if answer == "r":
            print(f"retaking the {detections.station}", flush=True)
            return False
        if answer == "q":
            raise SacError(f"calibration stopped by the operator at the {detections.station}; "
                           "nothing was written")
        print(f"{answer!r}: answer {REVIEW_CHOICES}", flush=True)

