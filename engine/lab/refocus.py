"""The floodlit frame behind the products, kept raw so that the depth slider samples it once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.calib.structure import Calibration
from engine.geometry.plane_induced import FocalPlane
from engine.calib.radiometric import camera_linearizer
from engine.recon.estimate import Estimate
from engine.recon.sap import sap_at_plane


@dataclass(frozen=True)
class FloodlitFrame:
    """A floodlit camera frame (count, rows, cols) and the calibration it was taken with.

    ``sap_at`` refocuses it to any (tilted) plane by sampling every view once from the frame
    through that plane's homographies (``engine.recon.sap.sap_at_plane``); shifting views
    rectified on the reference plane would resample twice and be exact only when every camera
    lies on one aperture plane. About 0.1-0.2 s on the demo rig (the rectification plan).
    """

    calibration: Calibration
    frame: np.ndarray

    def sap_at(self, focal_plane: FocalPlane, *, method: str = "mean") -> Estimate:
        """The SAP image of ``focal_plane`` (depth and tilt)."""
        return sap_at_plane(self.frame, self.calibration, focal_plane, method=method,
                            linearize=camera_linearizer(self.calibration))
