"""Reprocess a session from disk through the same listener the acquisition used."""

from __future__ import annotations

from engine.patterns.sequence import from_params
from engine.pipeline.listener import ConfocalListener
from engine.sessions.reader import iter_frames, open_session


def patterns_of(plan_pattern: dict):
    """The pattern sequence and focal depth recorded in a plan's pattern parameters."""
    params = dict(plan_pattern)
    depth_mm = float(params.pop("depth_mm", 0.0))
    return from_params(params), depth_mm


def replay_session(folder, *, on_step=None) -> ConfocalListener:
    """A ``ConfocalListener`` fed with every frame of the session at ``folder`` (read-only).

    ``on_step(step, frame)`` is called after each step (progress in the GUI).
    """
    session = open_session(folder)
    patterns, depth_mm = patterns_of(session.plan.pattern)
    listener = ConfocalListener(session.calibration, patterns, depth_mm=depth_mm)
    try:
        for step, frame in iter_frames(session):
            listener.on_frame(step, frame)
            if on_step is not None:
                on_step(step, frame)
    finally:
        listener.close()
    return listener
