"""Reprocess a session from disk through the same listener the acquisition used."""

from __future__ import annotations

from engine.errors import SacError
from engine.geometry.plane_induced import pop_focal_plane
from engine.patterns.sequence import from_params
from engine.pipeline.listener import ConfocalListener
from engine.sessions.reader import Session, iter_frames, open_session


def patterns_of(session: Session):
    """The pattern sequence, focal depth (mm) and tilt (rows, cols degrees) a session's trials
    were lit with.

    The depth travels in the plan's pattern parameters (``sac acquire``, the GUI); sessions
    that kept it in the manifest's ``acquisition`` block are read too.
    """
    params = dict(session.plan.pattern)
    acquisition = session.manifest.get("acquisition") or {}
    params.setdefault("depth_mm", acquisition.get("depth_mm", 0.0))
    depth_mm, tilt_deg = pop_focal_plane(params, what=f"session {session.folder.name}")
    if not params:
        raise SacError(f"session {session.folder.name} records no pattern parameters, so its "
                       "trials cannot be reconstructed")
    return from_params(params), depth_mm, tilt_deg


def replay(session: Session, *, on_step=None) -> ConfocalListener:
    """A ``ConfocalListener`` fed with every frame of an opened session (read-only).

    ``on_step(step, frame)`` is called after each step (progress, floodlit capture).
    """
    patterns, depth_mm, tilt_deg = patterns_of(session)
    listener = ConfocalListener(session.calibration, patterns, depth_mm=depth_mm, tilt_deg=tilt_deg)
    try:
        for step, frame in iter_frames(session):
            listener.on_frame(step, frame)
            if on_step is not None:
                on_step(step, frame)
    finally:
        listener.close()
    return listener


def replay_session(folder, *, on_step=None) -> ConfocalListener:
    """``replay`` of the session folder ``folder`` (validated by ``open_session``)."""
    return replay(open_session(folder), on_step=on_step)
