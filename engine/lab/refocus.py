"""Floodlit views kept on the reference plane, so the depth slider only shifts them."""

from __future__ import annotations

import numpy as np

from engine.calib.structure import Calibration
from engine.pipeline.listener import camera_linearizer
from engine.recon.estimate import Estimate
from engine.recon.rectify import plan_rectification, rectify


def reference_views(calibration: Calibration, frame: np.ndarray) -> Estimate:
    """A camera frame (count, rows, cols) rectified on the reference plane.

    Returns an ``Estimate`` of (V, rows, cols) float32 linear views with their validity
    (nothing flagged saturated). ``engine.recon.sap.refocused_aperture`` refocuses them to any
    depth exactly (plane + parallax is a shift of reference-plane views), in milliseconds;
    the rectification plan costs ~0.2 s, so this runs on a worker thread.
    """
    plan = plan_rectification(calibration)
    views = rectify(frame, plan, linearize=camera_linearizer(calibration))
    return Estimate(views, plan.valid, np.zeros_like(plan.valid))
