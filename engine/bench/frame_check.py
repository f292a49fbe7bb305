"""Every calibration capture checked to show the frame just shown, on every path.

A late frame (the camera exposed while the projector still showed the previous frame) is the
commonest structured-light failure, and in calibration it is silent: a Gray-code bit read
from the wrong frame only moves some correspondences, and the fits absorb them. So the
stations handed to ``engine.calib.procedure.calibrate`` (simulated, real devices, a plan dry
run, an offline replay) are wrapped here:

- a frame whose card area is free (flat frames, Gray codes on the mirror regions) gets its
  id stamped on the frame-id card (``engine.acquisition.frame_id``) and the capture must show
  that id;
- the card's own Gray code (the coaxial map needs the card, so no id fits there), with its
  white and black frames, is checked by change: each of those frames differs from the one
  before on the card, so its capture must differ from the capture before it. The capture's
  card view counts as changed where it moved by more than a quarter of the card's contrast
  (and 5 sigma of its noise); a capture changed over less than ``MIN_CHANGE`` of the
  fraction of card pixels the projector changed is the previous frame again. On the
  simulated demo bench every step changes 1.0-1.2 times the projector's fraction; a repeated
  capture, about 0.

Live, a capture that fails is taken again (up to ``retakes`` times); offline (a plan folder,
nothing to take again) it is one line naming the capture file.
"""

from __future__ import annotations

import numpy as np

from engine.bench.camera_passthrough import CameraPassThrough
from engine.errors import SacError

MIN_CHANGE = 0.4
UNREADABLE = "the frame-id card could not be read"


class CheckedPorts(CameraPassThrough):
    """A station's ``(projector, camera)`` as one object that checks each capture against
    the frame shown (see the module docstring); ``retaken`` counts the captures taken again."""

    def __init__(self, projector, camera, spec, *, retakes: int = 5, offline: bool = False):
        self.projector, self.camera, self.spec = projector, camera, spec
        self.retakes, self.offline = retakes, offline
        self.frame_shape, self.frame_dtype = projector.frame_shape, getattr(projector, "frame_dtype", None)
        self.expected = None  # the id the capture must show, if the frame carries one
        self.retaken = 0
        self._in_card_code = False
        self._card_now = self._card_before = None  # the card area of the frames shown
        self._seen_before = None  # the card as the last accepted capture saw it

    # the stations open and close the devices
    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def new_station(self) -> None:
        """The scene changed: the next capture has nothing before it to compare with."""
        self._seen_before = self._card_now = None
        self._in_card_code = False

    # projector side
    def show(self, frame, *, frame_id):
        from engine.acquisition.frame_id import stamp_frame_id

        frame = np.asarray(frame)
        r0, c0, h, w = self.spec.projector_rc
        card = frame[0, r0:r0 + h, c0:c0 + w]
        lit_outside = np.count_nonzero(frame[0]) > np.count_nonzero(card)
        # the card's Gray code, then its white and black frames (lit on the card only)
        self._in_card_code = card.min() != card.max() or (self._in_card_code and not lit_outside)
        self.expected = None
        if not self._in_card_code:
            frame = stamp_frame_id(np.array(frame, copy=True), frame_id, self.spec)
            self.expected = int(frame_id) % self.spec.modulus
            card = frame[0, r0:r0 + h, c0:c0 + w]
        self._card_before, self._card_now = self._card_now, np.array(card, copy=True)
        self.frame_id = int(frame_id)
        return self.projector.show(frame, frame_id=frame_id)

    # camera side
    def capture(self, *, timeout_s: float = 5.0):
        for _ in range(self.retakes + 1):
            captured = self.camera.capture(timeout_s=timeout_s)
            image = np.asarray(captured.image)
            image = image[0] if image.ndim == 3 else image
            wrong = self._wrong(image)
            # a card that stays unreadable (a very short exposure of the bracket) is accepted
            # in the end: nothing says it is late
            if wrong is None or (wrong == UNREADABLE and self.offline):
                return self._accept(captured, image)
            if self.offline:
                name = getattr(captured, "source_path", None) or f"frame {self.frame_id}"
                raise SacError(f"capture {name}: {wrong}, a late capture of an earlier frame? "
                               "capture that frame again")
            self.retaken += 1
        if wrong == UNREADABLE:
            return self._accept(captured, image)
        raise SacError(f"calibration frame {self.frame_id}: {wrong} after {self.retakes + 1} "
                       "captures; raise the bench's timing.settle_s (sac bench check recommends one)")

    def _accept(self, captured, image):
        r0, c0, h, w = self.spec.camera_rc
        self._seen_before = np.array(image[r0:r0 + h, c0:c0 + w], np.float32)
        return captured

    def _wrong(self, image) -> str | None:
        """Why ``image`` is not a capture of the frame just shown, or None."""
        from engine.acquisition.frame_id import decode_frame_id

        if self.expected is not None:
            seen = decode_frame_id(image, self.spec)
            if seen is None:
                return UNREADABLE
            return None if seen == self.expected else f"the camera showed frame id {seen}, not {self.expected}"
        if self._seen_before is None or self._card_before is None:
            return None
        shown = float(np.mean(self._card_now != self._card_before))
        if shown == 0:
            return None
        r0, c0, h, w = self.spec.camera_rc
        now, before = np.asarray(image[r0:r0 + h, c0:c0 + w], np.float32), self._seen_before
        span = max(float(np.subtract(*np.percentile(v, (99, 1)))) for v in (now, before))
        # noise from adjacent pixels, along the stripes (across them the code itself differs)
        sigma = min(float(np.median(np.abs(np.diff(now, axis=a)))) for a in (0, 1)) / 0.954
        changed = float(np.mean(np.abs(now - before) > max(0.25 * span, 5.0 * sigma)))
        if changed < MIN_CHANGE * shown:
            return (f"the card's Gray code changed on {100 * shown:.0f} % of the card but the "
                    f"capture on {100 * changed:.0f} %")
        return None


def checked_stations(devices_at, frame_id: dict, *, retakes: int = 5, offline: bool = False):
    """``devices_at`` whose ports check every capture (:class:`CheckedPorts`); its other
    attributes (``review``, ``close``, ``finished``, ``geometry``) are kept, and
    ``retaken()`` counts the captures taken again."""
    from engine.acquisition.frame_id import FrameIdSpec

    spec = FrameIdSpec.from_dict(frame_id)
    state = {"at": None, "ports": None, "retaken": 0}

    def checked(surface: str, depth_mm: float):
        projector, camera = devices_at(surface, depth_mm)
        ports = state["ports"]
        if ports is None or ports.projector is not projector or ports.camera is not camera:
            if ports is not None:
                state["retaken"] += ports.retaken
            ports = state["ports"] = CheckedPorts(projector, camera, spec, retakes=retakes,
                                                  offline=offline)
        if state["at"] != (surface, float(depth_mm)):
            state["at"] = (surface, float(depth_mm))
            ports.new_station()
        return ports, ports

    for name in ("review", "close", "finished", "geometry"):
        if hasattr(devices_at, name):
            setattr(checked, name, getattr(devices_at, name))
    checked.retaken = lambda: state["retaken"] + (state["ports"].retaken if state["ports"] else 0)
    return checked
