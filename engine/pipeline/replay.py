"""Reprocess a session from disk through the same listener the acquisition used."""

from __future__ import annotations

from engine.errors import SacError
from engine.patterns.sequence import from_params
from engine.pipeline.listener import ConfocalListener
from engine.pipeline.run import build_run
from engine.sessions.reader import Session, iter_frames, open_session


def patterns_of(session: Session):
    """The pattern sequence a session's trials were lit with (its plan's recorded parameters)."""
    if not session.plan.pattern:
        raise SacError(f"session {session.folder.name} records no pattern parameters, so its "
                       "trials cannot be reconstructed")
    return from_params(session.plan.pattern)


def replay(session: Session, *, on_step=None, trials: range | None = None) -> ConfocalListener:
    """A ``ConfocalListener`` fed with every frame of an opened session (read-only), for the
    plan's patterns and focal plane.

    ``on_step(step, frame)`` is called after each step (progress, floodlit capture).
    ``trials`` : the trial indices to use (default all); the other trials' frames are still
    read and checked (their CRC), but not accumulated.
    """
    listener = build_run(session.plan, session.calibration, patterns=patterns_of(session)).listener
    try:
        for step, frame in iter_frames(session):
            if trials is None or step.kind != "trial" or step.trial in trials:
                listener.on_frame(step, frame)
            if on_step is not None:
                on_step(step, frame)
    finally:
        listener.close()
    return listener


def replay_session(folder, *, on_step=None, trials: range | None = None) -> ConfocalListener:
    """``replay`` of the session folder ``folder`` (validated by ``open_session``)."""
    return replay(open_session(folder), on_step=on_step, trials=trials)
