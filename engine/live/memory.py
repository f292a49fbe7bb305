"""What a live session will hold in memory, planned before anything is allocated.

``sac live --frames 8 --window 4096 --trials 4096`` asked numpy for 5 GiB (the camera-space
masks of 4096 patterns) and ``--ring 100000`` grew 2.6 MB a trial until the machine swapped.
The arrays a :class:`~engine.live.session.LiveSession` keeps all scale with the plan's
pattern count P, the window W or the ring R (``engine.live.camera_space``,
``engine.live.window``), so their total is known from the calibration's formats before the
first one exists, and refused with the estimate when it does not fit.
"""

from __future__ import annotations

import numpy as np

from engine.calib.structure import Calibration
from engine.storage.limits import check_memory


def live_memory_bytes(calibration: Calibration, *, patterns: int, window: int, ring: int = 0,
                      bin_factor: int = 1, sums: str = "pattern") -> int:
    """Bytes a live session of ``patterns`` patterns, a window of ``window`` trials and a ring
    of ``ring`` frames keeps (the larger arrays; the rest is small against them).

    - per pattern: its projector frame; two uint8 camera-space masks (extract, dark) on the
      binned camera grid and two boolean reference masks; with ``sums="pattern"`` one float32
      sum on the binned grid (uint16 when it fits: counted as float32, the larger);
    - per trial of the window: the camera frame it keeps until the trial leaves;
    - per ring frame: a copy of the camera frames.
    """
    cam, proj = calibration.camera_format, calibration.projector_format
    camera_frame = int(np.prod(cam.array_shape)) * np.dtype(cam.dtype).itemsize
    binned_px = int(np.prod(cam.array_shape[:3])) // (int(bin_factor) ** 2)
    ref_px = int(np.prod(calibration.ref_shape_rc))
    projector_frame = int(np.prod(proj.array_shape)) * np.dtype(proj.dtype).itemsize
    per_pattern = projector_frame + 2 * binned_px + 2 * ref_px + (4 * binned_px if sums == "pattern" else 0)
    fixed = 3 * 4 * binned_px * len(calibration.cameras)  # the estimator sums and their warps
    return int(patterns) * per_pattern + (int(window) + int(ring)) * camera_frame + fixed


def check_live_memory(calibration: Calibration, **plan) -> int:
    """``live_memory_bytes`` refused with the estimate when it exceeds the free memory."""
    need = live_memory_bytes(calibration, **plan)
    check_memory(need, what=(f"a live session of {plan['patterns']} patterns, a window of "
                             f"{plan['window']} trials and a ring of {plan.get('ring', 0)} frames"))
    return need
