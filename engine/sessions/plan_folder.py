"""Plan folders: the projector frames to show and the names of the frames expected back.

``sac plan`` writes one so that an acquisition can be done with other software (a vendor's
camera tool, a tethering program, a projector driven by hand): show ``projector/<step>.png`` in
order, save each capture as ``frames/<step>.<tiff|png|RAW suffix>``, then ``sac reconstruct``
the folder. See ``docs/session-format.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from engine.base.plan import Plan, Step
from engine.calib.structure import Calibration
from engine.base.frames import check_frame
from engine.sessions import manifest as mf


def projector_file_names(step: Step, count: int) -> list[str]:
    """File names of a step's projector frames: one per physical projector."""
    if count == 1:
        return [f"{step.name}.png"]
    return [f"{step.name}_p{k}.png" for k in range(count)]


def write_plan_folder(out, plan: Plan, calibration: Calibration,
                      frame_for_step: Callable[[Step], np.ndarray], *, rig: dict | None = None) -> Path:
    """Write ``out/manifest.json`` (kind "plan"), ``out/projector/*.png`` and an empty
    ``out/frames/``; frames are written one at a time (memory constant in the plan's length).

    PNG keeps 8- and 16-bit projector frames exactly. ``out`` must not exist or be empty; it
    is built under a hidden name and renamed when whole (``staged_folder``), so a refusal or
    Ctrl-C halfway leaves nothing.
    """
    from engine.imageio import write_png
    from engine.storage.outputs import staged_folder

    out = Path(out)
    fmt = calibration.projector_format
    manifest = mf.build_manifest(plan, calibration, rig=rig, kind="plan")
    manifest["projector_dir"] = mf.PROJECTOR_DIR
    with staged_folder(out, what="plan folder") as stage:
        (stage / mf.PROJECTOR_DIR).mkdir()
        (stage / mf.FRAMES_DIR).mkdir()
        for step in plan.steps():
            frame = np.asarray(frame_for_step(step))
            check_frame(frame, shape=fmt.array_shape, dtype=fmt.dtype,
                        what=f"projector frame of step {step.index}")
            for name, image in zip(projector_file_names(step, fmt.count), frame):
                if image.ndim == 3:  # colour projector: OpenCV writes BGR
                    image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
                write_png(stage / mf.PROJECTOR_DIR / name, image)
        mf.write_manifest(stage, manifest)
    return out
