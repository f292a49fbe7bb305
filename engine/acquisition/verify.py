"""Checking that a captured frame shows the step that was projected.

``frame-id`` decodes the code stamped by ``engine.acquisition.frame_id`` and compares it with
the id shown: a previous id means a stale frame, no id a mixed or dark one. A rig without a
frame-id patch falls back to ``brightness``: the floodlit frame must be brighter than the dark
frame by a clear margin (a stale dark frame captured for the floodlit step fails); trials are not
checked, because their brightness is not predictable without the scene. ``none`` accepts every
frame of the right size.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from engine.acquisition.frame_id import FrameIdSpec, decode_frame_id, spec_from_calibration
from engine.base.plan import Step
from engine.errors import SacError

MODES = ("auto", "frame-id", "brightness", "none")


@dataclass(frozen=True)
class Verdict:
    """``ok``; ``seen_id`` the decoded id (or None); ``reason`` a few words when not ok."""

    ok: bool
    seen_id: int | None = None
    reason: str = ""


class NoCheck:
    mode = "none"

    def check(self, step: Step, stack: np.ndarray) -> Verdict:
        return Verdict(True)


@dataclass
class FrameIdCheck:
    """Decode the id in camera frame 0 and compare it with the step's."""

    spec: FrameIdSpec
    min_contrast: float | None = None
    mode: str = "frame-id"

    def check(self, step: Step, stack: np.ndarray) -> Verdict:
        seen = decode_frame_id(stack[0], self.spec, min_contrast=self.min_contrast)
        if seen is None:
            return Verdict(False, None, "frame-id code unreadable (mixed or dark frame; a camera "
                                        "that does not see the frame-id card needs captures "
                                        "checked by brightness: --verify brightness)")
        if seen != step.frame_id % self.spec.modulus:
            return Verdict(False, seen, f"stale frame (shows id {seen}, expected {step.frame_id})")
        return Verdict(True, seen)


@dataclass
class BrightnessCheck:
    """Floodlit must exceed dark by ``min_contrast`` (fraction of the dtype's full scale)."""

    min_contrast: float = 0.02
    mode: str = "brightness"
    _means: dict = field(default_factory=dict)

    def check(self, step: Step, stack: np.ndarray) -> Verdict:
        full = np.iinfo(stack.dtype).max if stack.dtype.kind in "ui" else 1.0
        mean = float(stack.mean()) / full
        if step.kind == "floodlit" and "dark" in self._means:
            if mean < self._means["dark"] + self.min_contrast:
                return Verdict(False, None, f"floodlit frame is not brighter than the dark frame "
                                            f"(mean {mean:.3f} vs {self._means['dark']:.3f})")
        if step.kind in ("dark", "floodlit"):
            self._means[step.kind] = mean
        return Verdict(True)


def make_check(calibration, mode: str = "auto", *, min_contrast: float | None = None):
    """The check for ``mode``: "auto" is "frame-id" when the rig has a patch, else "brightness"."""
    if mode not in MODES:
        raise SacError(f"verify must be one of {', '.join(MODES)}, got {mode!r}")
    spec = spec_from_calibration(calibration) if mode in ("auto", "frame-id") else None
    if mode == "frame-id" and spec is None:
        raise SacError("verify='frame-id' needs a frame-id patch in the calibration (frame_id)")
    if spec is not None:
        return FrameIdCheck(spec, min_contrast)
    if mode == "none":
        return NoCheck()
    return BrightnessCheck()
