"""Which camera is "the central one" must not depend on the last bits of the calibration.

The demo rig's 4 x 4 mirrors put two cameras at the same distance from the aperture centre;
their computed distances differ by ~1e-12 px, and which one came out nearer depended on the
BLAS kernel that did the arithmetic (OpenBLAS's Haswell kernels on AMD EPYC picked camera 9,
the SkylakeX ones on AVX-512 Xeons camera 10). Every single-view figure (the sweep's depth map,
the murky legibility, the live images) is of that camera, so the choice flipped every figure.
"""

from dataclasses import replace

import numpy as np
import pytest

from engine.calib.structure import TIE_PX, first_extreme
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.truth import calibration_from_truth


@pytest.fixture(scope="module")
def demo_calibration():
    return calibration_from_truth(build_rig(load_rig("demo")))


def _distances(calibration):
    centre = calibration.reference_aperture_px
    return np.array([np.hypot(*(np.asarray(c.aperture_ref_px, float) - centre))
                     for c in calibration.cameras])


def _nudged(calibration, camera, d_col_px):
    cameras = list(calibration.cameras)
    device = cameras[camera]
    cameras[camera] = replace(device, aperture_ref_px=np.asarray(device.aperture_ref_px, float)
                              + np.array([d_col_px, 0.0]))
    return replace(calibration, cameras=tuple(cameras))


def test_the_demo_rig_has_two_equally_central_cameras(demo_calibration):
    d = _distances(demo_calibration)
    order = np.argsort(d)
    assert sorted(order[:2].tolist()) == [9, 10]
    assert abs(d[9] - d[10]) < 1e-9           # a tie up to rounding ...
    assert d[order[2]] - d[order[1]] > 100.0  # ... and the next camera is far from it


@pytest.mark.parametrize("camera", [9, 10])
@pytest.mark.parametrize("nudge_px", [-1e-9, 1e-9])
def test_rounding_does_not_move_the_central_camera(demo_calibration, camera, nudge_px):
    # 1e-9 px is 1000x the spread seen between BLAS kernels and 1000x below TIE_PX
    assert demo_calibration.central_camera() == 9
    assert _nudged(demo_calibration, camera, nudge_px).central_camera() == 9


def test_a_real_difference_still_decides(demo_calibration):
    # camera 10 moved 10 TIE_PX towards the centre is the nearer one
    centre_col = demo_calibration.reference_aperture_px[0]
    col = demo_calibration.cameras[10].aperture_ref_px[0]
    toward = -np.sign(col - centre_col) * 10 * TIE_PX
    assert _nudged(demo_calibration, 10, toward).central_camera() == 10


def test_first_extreme_takes_the_first_of_equals():
    assert first_extreme([3.0, 1.0, 1.0 + 1e-12, 2.0]) == 1
    assert first_extreme([3.0, 1.0 + 1e-12, 1.0, 2.0]) == 1
    assert first_extreme([3.0, 1.0, 3.0 - 1e-12], largest=True) == 0
    assert first_extreme([1.0, 1.0 + 1e-3]) == 0 and first_extreme([1.0 + 1e-3, 1.0]) == 1
