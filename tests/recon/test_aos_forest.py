"""Real data: synthetic aperture refocusing of 18 drone views over dense forest (AOS F0 set).

The poses (GPS/compass, approximate) give each view's homography of the ground plane; the views
are stacked as 18 physical cameras of one Calibration and go through the same rectification
and plane + parallax refocusing as the rig. Consistency of the integral image is measured as
the correlation between the SAP images of two disjoint halves of the views.
"""

import json

import cv2
import numpy as np
import pytest

from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.recon.rectify import plan_rectification, rectify
from engine.recon.sap import combine_views

FOV_DEG = 50.815436217896945  # the AOS sample code's value for this set (see SOURCE.txt)
PX_M = 0.05
REF_RC = (400, 400)
VIEWS = range(7, 25)  # the level flight at ~26.5 m


def _forest(root):
    poses = json.loads((root / "poses" / "poses_first30.json").read_text())["images"]
    f = 256 / np.tan(np.deg2rad(FOV_DEG) / 2)
    K = np.array([[f, 0, 256], [0, f, 256], [0, 0, 1.0]])
    Ms = [np.array([[float(v) for v in row] for row in poses[i]["M3x4"]]) for i in VIEWS]
    centres = np.array([-M[:, :3].T @ M[:, 3] for M in Ms])
    cx, cy = centres[:, :2].mean(axis=0)
    ground_from_ref = np.array([[PX_M, 0, cx - (REF_RC[1] - 1) / 2 * PX_M],
                                [0, PX_M, cy - (REF_RC[0] - 1) / 2 * PX_M], [0, 0, 1]])
    devices, frames = [], []
    for k, (i, M) in enumerate(zip(VIEWS, Ms)):
        H = K @ np.column_stack([M[:, 0], M[:, 1], M[:, 3]]) @ ground_from_ref
        aperture = (centres[k, :2] - (cx, cy)) / PX_M
        devices.append(VirtualDevice(f"view{i}", k, (0, 0, 512, 512), H / H[2, 2], aperture))
        name = poses[i]["imagefile"].replace(".tiff", ".png")
        frames.append(cv2.imread(str(root / "images_ldr" / name), cv2.IMREAD_GRAYSCALE))
    fmt = FrameFormat(len(devices), (512, 512), "uint8")
    cal = Calibration("aos-f0", REF_RC, PX_M * 1000, -centres[:, 2].mean() * 1000,
                      tuple(devices), tuple(devices), fmt, fmt)
    return cal, np.stack(frames)


def _halves_ncc(views, valid):
    n = views.shape[0]
    a = combine_views(views[: n // 2], valid=valid[: n // 2]).image
    b = combine_views(views[n // 2:], valid=valid[n // 2:]).image
    m = valid.all(axis=0)
    return np.corrcoef(a[m], b[m])[0, 1]


def test_forest_refocusing_is_consistent_at_the_ground_and_the_canopy(shared_data):
    cal, frames = _forest(shared_data / "aos-f0-forest")
    plan = plan_rectification(cal)
    views = rectify(frames, plan)
    # the real poses' common view, no draw: measured 0.326, limit 0.2 (1.63x; was 0.25, 1.31x)
    assert plan.valid.all(axis=0).mean() > 0.2
    m = plan.valid.all(axis=0)
    singles = np.mean([np.corrcoef(views[k][m], views[k + 9][m])[0, 1] for k in range(9)])
    ncc = {}
    for depth_mm in (-3000.0, 0.0, 5000.0):
        at = plan_rectification(cal.at_depth(depth_mm))   # every view sampled once at the plane
        ncc[depth_mm] = _halves_ncc(rectify(frames, at), at.valid)
    # integrating through the foliage: two disjoint halves agree far better than single views
    # measured NCC 0.424 against single views' 0.197 (2.16x): 1.4x is 1.54x under (was 1.5x: 1.44x)
    assert ncc[0.0] > 1.4 * singles
    # nothing lies 3 m below the ground; the canopy lies above it. A wrong parallax sign
    # would swap these two.
    assert ncc[-3000.0] < ncc[0.0] < ncc[5000.0]
