"""Run a sequencer to the end on the caller's thread, as the command line does."""

from __future__ import annotations

from engine.acquisition.sequencer import Outcome, Sequencer
from engine.errors import SacError


def run_to_end(writer, *, projector, camera, frame_for_step, options, on_progress=None,
               resume_command: str, context: str = "") -> Outcome:
    """Set up, run and tear down a ``Sequencer`` over ``writer``'s missing steps.

    A run that pauses on a device fault raises ``SacError`` with the fault and the command
    that resumes it (everything written so far stays on disk); any other unfinished run raises
    with its message. ``context`` prefixes the messages (e.g. "depth 12 mm").
    """
    seq = Sequencer(writer, projector=projector, camera=camera, frame_for_step=frame_for_step,
                    options=options, on_progress=on_progress)
    try:
        seq.setup()
        outcome = seq.run(stop_on_fault=True)
    finally:
        seq.teardown()
    prefix = f"{context}: " if context else ""
    if outcome.state == "paused":
        raise SacError(f"{prefix}{outcome.message}; fix the device and run: {resume_command}")
    if outcome.state != "done":
        raise SacError(f"{prefix}{outcome.message}")
    return outcome
