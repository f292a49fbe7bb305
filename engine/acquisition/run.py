"""Run a sequencer to the end on the caller's thread, as the command line does."""

from __future__ import annotations

from engine.acquisition.sequencer import Outcome, Sequencer
from engine.base.ports import DeviceError
from engine.errors import SacError


def continue_advice(folder, resume_command: str, *, on_disk: str = "") -> str:
    """How to go on after a stopped run, from what is on disk now: the resume command when
    ``folder`` holds what it resumes, else that nothing was kept (a folder removed because
    not one frame was written cannot be resumed; the advice said so before, issue 21)."""
    from pathlib import Path

    from engine.storage.outputs import only_lock_inside

    folder = Path(folder)
    if folder.is_dir() and not only_lock_inside(folder):
        return f"{on_disk + ', ' if on_disk else ''}continue with: {resume_command}"
    return "nothing was written (no folder is left); run the same command again"


def run_to_end(writer, *, projector, camera, frame_for_step, options, on_progress=None,
               resume_command: str, context: str = "", discard_if_empty: bool = False,
               resume_folder=None) -> Outcome:
    """Set up, run and tear down a ``Sequencer`` over ``writer``'s missing steps.

    A run that pauses on a device fault raises ``SacError`` with the fault and how to go on
    (everything written so far stays on disk); any other unfinished run raises with its
    message. ``context`` prefixes the messages (e.g. "depth 12 mm"). ``discard_if_empty``
    removes a session this run created when it stops before its first frame; the advice is
    built after that, from what is on disk (``resume_folder``, default the session's).
    """
    seq = Sequencer(writer, projector=projector, camera=camera, frame_for_step=frame_for_step,
                    options=options, on_progress=on_progress)
    prefix = f"{context}: " if context else ""
    folder = writer.folder if resume_folder is None else resume_folder

    def advice(*, say_on_disk: bool = True) -> str:
        if discard_if_empty:
            writer.discard()
        on_disk = f"{writer.next_index} of {len(writer.plan)} steps are on disk" if say_on_disk else ""
        return continue_advice(folder, resume_command, on_disk=on_disk)

    try:
        seq.setup()
        outcome = seq.run(stop_on_fault=True)
    except DeviceError as exc:  # a device that cannot open (no display, camera unplugged)
        seq.teardown()
        advice()
        raise SacError(f"{prefix}{exc}") from None
    except KeyboardInterrupt:
        seq.teardown()
        raise KeyboardInterrupt(f"{prefix}interrupted after {writer.next_index} of "
                                f"{len(writer.plan)} steps; {advice()}") from None
    except BaseException:
        seq.teardown()
        advice()
        raise
    seq.teardown()
    if outcome.state == "paused":
        # a fault's message already says which frames are safe on disk
        told = advice(say_on_disk=False)
        told = told.replace("continue with:", "fix the device and run:") if "continue" in told else told
        raise SacError(f"{prefix}{outcome.message}; {told}")
    if outcome.state != "done":
        # every refusal of a running acquisition says how to continue: the frames written
        # so far are kept (a full disk, a failed listener, a lost device)
        raise SacError(f"{prefix}{outcome.message}; {advice()}")
    return outcome
