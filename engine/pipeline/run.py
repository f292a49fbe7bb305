"""A run's parts, built once from its plan, and the in-memory acquisition loop.

``build_run(plan, calibration)`` is the one set-up of a run: the projector frames
(``PlanFrames``) and the ``ConfocalListener``, both at the plan's focal plane, for the lab's
acquisitions, ``sac demo``, ``sac acquire`` (and its resume) and the replay of a session.
``run_in_memory`` (``sac demo``, tests) shows, captures and listens; the disk path
(``engine.acquisition.sequencer``) does the same through a session writer, and both hand every
captured frame to the same listener.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from engine.base.plan import Plan, Step
from engine.base.ports import Camera, Projector
from engine.calib.structure import Calibration
from engine.patterns.sequence import PatternSequence, from_params
from engine.pipeline.frames import PlanFrames
from engine.pipeline.listener import ConfocalListener


@dataclass(frozen=True)
class Run:
    """What a run needs besides its devices.

    plan : the plan (its ``focal_plane`` is the run's). patterns : its pattern sequence.
    frames : ``frame_for_step``, the projector frame of each step.
    listener : the ``ConfocalListener`` its captured frames go to, or None (``listen=False``:
        a run written to disk only, ``sac acquire``).
    """

    plan: Plan
    patterns: PatternSequence
    frames: PlanFrames
    listener: ConfocalListener | None


def build_run(plan: Plan, calibration: Calibration, *, patterns: PatternSequence | None = None,
              listen: bool = True, workers: int = 1, probe_camera: int | None = None) -> Run:
    """The projector frames and the listener of ``plan`` on ``calibration``, at the plan's
    focal plane.

    Parameters
    ----------
    plan : the run's plan (``Plan.for_patterns``, a session's or a resumed one's).
    calibration : the rig's calibration (at the reference plane).
    patterns : the plan's pattern sequence when the caller has it built; else rebuilt from the
        plan's recorded parameters.
    listen : whether to build the listener. workers : its rectification threads.
    probe_camera : the camera the plan's coaxial probe measures (default: the central one).
    """
    patterns = from_params(plan.pattern) if patterns is None else patterns
    frames = PlanFrames(calibration, patterns, focal_plane=plan.focal_plane,
                        probe_camera=probe_camera)
    listener = (ConfocalListener(calibration, patterns, focal_plane=plan.focal_plane,
                                 workers=workers, probe_camera=probe_camera) if listen else None)
    return Run(plan, patterns, frames, listener)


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
