"""The in-memory loop for a DLP in pattern-sequence mode: 24 steps per shown frame.

Steps are packed 24 at a time (step i is bit-plane ``i mod 24`` of frame ``i // 24``, see
``engine.projection.dlp``); the frame is shown once, then the camera is triggered per
bit-plane. Every captured frame goes to the same listener as in ``run_in_memory``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from engine.base.plan import Plan, Step
from engine.errors import SacError
from engine.projection.dlp import PLANES_PER_FRAME, pack_bitplanes


def packed_frame(steps: list[Step], frame_for_step: Callable[[Step], np.ndarray], *,
                 order: str) -> np.ndarray:
    """(count, rows, cols, 3) uint8: the steps' binary projector frames as bit-planes."""
    frames = np.stack([np.asarray(frame_for_step(s)) for s in steps])   # (n, count, rows, cols)
    if frames.dtype.kind in "ui":
        top = np.iinfo(frames.dtype).max
        if not np.isin(frames, (0, top)).all():
            raise SacError("DLP pattern mode shows binary patterns only: a step's projector "
                           "frame has grey levels (mattes and grey patterns need video mode)")
        frames = frames == top
    return np.stack([pack_bitplanes(frames[:, i], order=order) for i in range(frames.shape[1])])


def run_dlp_in_memory(dlp, camera, plan: Plan, frame_for_step: Callable[[Step], np.ndarray],
                      listener, *, on_step: Callable | None = None) -> list[str]:
    """Show the plan 24 steps per frame on ``dlp``, capture one frame per bit-plane with the
    triggered ``camera``; returns the bit-plane name of every step (as recorded)."""
    names = []
    steps = list(plan.steps())
    for start in range(0, len(steps), PLANES_PER_FRAME):
        chunk = steps[start:start + PLANES_PER_FRAME]
        dlp.show(packed_frame(chunk, frame_for_step, order=dlp.order), frame_id=chunk[0].frame_id,
                 plane_ids=[s.frame_id for s in chunk])
        for step in chunk:
            captured = camera.capture()
            names.append(captured.meta["bitplane"])
            listener.on_frame(step, captured.image)
            if on_step is not None:
                on_step(step, captured)
    return names
