"""Run a sequencer to the end on the caller's thread, as the command line does."""

from __future__ import annotations

from engine.acquisition.sequencer import Outcome, Sequencer
from engine.base.ports import DeviceError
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
    prefix = f"{context}: " if context else ""
    try:
        seq.setup()
        outcome = seq.run(stop_on_fault=True)
    except DeviceError as exc:  # a device that cannot open (no display, camera unplugged)
        raise SacError(f"{prefix}{exc}") from None
    except KeyboardInterrupt:
        raise KeyboardInterrupt(f"{prefix}interrupted after {writer.next_index} of "
                                f"{len(writer.plan)} steps; continue with: {resume_command}") from None
    finally:
        seq.teardown()
    if outcome.state == "paused":
        raise SacError(f"{prefix}{outcome.message}; fix the device and run: {resume_command}")
    if outcome.state != "done":
        # every refusal of a running acquisition says how to continue: the frames written
        # so far are kept (a full disk, a failed listener, a lost device)
        hint = (f"; {writer.next_index} of {len(writer.plan)} steps are on disk, continue with: "
                f"{resume_command}" if writer.next_index else "")
        raise SacError(f"{prefix}{outcome.message}{hint}")
    return outcome
