"""The lab model's relighting (a part of ``LabModel``): the holdout matte of the products and
the scene lit through it (paper figure 10).

Uses the model's ``products``, ``_need_calibration`` and ``lease`` (``model_devices``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.base.frames import as_stack
from engine.base.ports import DeviceError
from engine.calib.radiometric import camera_linearizer
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.pipeline.products import matte_frame, view_matte
from engine.recon.estimate import Estimate
from engine.recon.sap import combine_views, views_at_plane


@dataclass(frozen=True)
class LitResult:
    """The scene lit through a matte.

    frame : (count, rows, cols) the projector frame shown.
    captured : (count, rows, cols) the camera frame.
    views : (V, rows, cols) float32, the capture sampled on the products' focal plane.
    sap : (rows, cols) float32, the views combined (what the operator judges).
    """

    frame: np.ndarray
    captured: np.ndarray
    views: np.ndarray
    sap: Estimate


class RelightJobs:
    def matte(self, *, lo: float, hi: float | None = None, inverse: bool = False) -> np.ndarray:
        """Holdout matte (or its inverse) of the current products, float32 (rows, cols)."""
        if self.products is None:
            raise SacError("no confocal image yet: run an acquisition or open a session")
        if hi is not None and not hi > lo:
            raise SacError(f"matte hi={hi} must be greater than lo={lo}")
        return view_matte(self.products, lo=lo, hi=hi, inverse=inverse)

    def light_with_matte(self, alpha: np.ndarray, *, camera=None) -> LitResult:
        """Show the matte's projector frame, capture the scene it lights, rectify it.

        The frame is composed for the plane the products were acquired at, tilt included
        (``products.focal_plane``; paper figure 10), and the capture is sampled on that plane.
        Runs the devices directly, so it is refused while an acquisition runs.
        """
        calibration = self._need_calibration()
        plane = self.products.focal_plane if self.products is not None else FocalPlane()
        frame = matte_frame(alpha, calibration, focal_plane=plane)
        with self.lease("light the scene", job="lighting through the matte",
                        camera=camera) as lease:
            projector, camera = lease.projector, lease.camera
            projector.open()
            camera.open()
            try:
                projector.show(frame, frame_id=0)
                captured = camera.capture()
            except DeviceError as exc:
                raise SacError(f"lighting through the matte failed: {exc}") from None
            finally:
                camera.close()
                projector.close()
        stack = as_stack(captured.image, calibration.camera_format, what="the matte's capture")
        views, valid = views_at_plane(stack, calibration, plane,
                                      linearize=camera_linearizer(calibration))
        return LitResult(frame, stack, views, combine_views(views, valid=valid))
