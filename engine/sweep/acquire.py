"""Acquiring a focal sweep: one session per depth, through the sequencer and session writer of
``sac acquire``, so every frame is on disk as it arrives and an interrupted sweep resumes."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from engine.acquisition.run import run_to_end
from engine.acquisition.sequencer import AcquisitionOptions
from engine.errors import SacError
from engine.sessions import manifest as mf
from engine.sessions.writer import SessionWriter


def session_name(index: int, depth_mm: float) -> str:
    """Folder name of the session of depth ``index``: ``depth_003_-018.000mm``."""
    return f"depth_{index:03d}_{depth_mm:+08.3f}mm"


def acquire_sweep(out, depths_mm: np.ndarray, *, calibration, plan_for_depth: Callable,
                  projector, camera, rig_doc: dict, devices: dict,
                  options: AcquisitionOptions = AcquisitionOptions(), on_depth=None,
                  on_progress=None) -> list[Path]:
    """Acquire (or finish) the session of every depth under ``out``.

    Parameters
    ----------
    out : the sweep folder; depth k's session is ``out / session_name(k, depth)``.
    depths_mm : (K,) focal depths.
    calibration : the rig's calibration (reference plane); each session records it.
    plan_for_depth : ``depth_mm -> (Plan, frame_for_step)`` with the patterns refocused there.
    projector, camera : opened ports, reused for every depth.
    rig_doc, devices : recorded in every manifest (``devices`` lets ``sac acquire --resume``
        finish a single session too).
    on_depth : ``(index, depth_mm, folder, next_step)`` before each session is run.
    on_progress : the sequencer's progress callback.

    Returns
    -------
    The K session folders, all complete. A session already complete is left as it is; one cut
    short is resumed from its first missing step (``SessionWriter.resume``). A device fault that
    outlives the retries raises ``SacError`` naming the depth; what is written stays.
    """
    out = Path(out)
    folders = []
    for index, depth in enumerate(np.asarray(depths_mm, float)):
        folder = out / session_name(index, float(depth))
        plan, frame_for_step = plan_for_depth(float(depth))
        if (folder / mf.MANIFEST_NAME).exists():
            writer = SessionWriter.resume(folder)
            if writer.plan.to_dict() != plan.to_dict():
                writer.close()
                raise SacError(f"session {folder.name} was planned differently from this sweep "
                               "(another depth or pattern); use a new --out")
        else:
            writer = SessionWriter.create(folder, plan, calibration, rig=rig_doc,
                                          acquisition={"options": options.to_dict(),
                                                       "devices": devices})
        folders.append(folder)
        if writer.complete:
            writer.finish()
            writer.close()
            continue
        if on_depth is not None:
            on_depth(index, float(depth), folder, writer.next_index)
        run_to_end(writer, projector=projector, camera=camera, frame_for_step=frame_for_step,
                   options=options, on_progress=on_progress, context=f"depth {float(depth):g} mm",
                   resume_command=f"sac sweep --resume --out {out}", resume_folder=out)
    return folders
