"""The in-memory acquisition loop (``sac demo``, tests): show, capture, listen.

The disk path (``engine.acquisition.sequencer``) does the same through a session writer; both
hand every captured frame to the same ``ConfocalListener``.
"""

from __future__ import annotations

from typing import Callable

from engine.base.plan import Plan, Step
from engine.base.ports import Camera, Projector


def run_in_memory(projector: Projector, camera: Camera, plan: Plan,
                  frame_for_step: Callable[[Step], object], listener, *,
                  on_step: Callable[[Step, object], None] | None = None) -> None:
    """Show every step's frame, capture it and give it to ``listener.on_frame``.

    ``on_step(step, captured)`` is called after each step (progress, live view).
    """
    for step in plan.steps():
        projector.show(frame_for_step(step), frame_id=step.frame_id)
        captured = camera.capture()
        listener.on_frame(step, captured.image)
        if on_step is not None:
            on_step(step, captured)
