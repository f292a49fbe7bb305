"""Rig geometry: mirrored virtual devices, regions, and the plane + parallax layout."""

import numpy as np
import pytest

from engine.geometry.plane_induced import FocalPlane
from engine.geometry.homography import apply_homography, orientation_sign
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.truth import calibration_from_truth, frame_from_ref


@pytest.mark.parametrize("name", ["demo", "paper", "array", "curved"])
def test_reference_plane_lands_inside_every_region(name):
    rig = build_rig(load_rig(name))
    rows, cols = rig.reference.shape_rc
    corners = np.array([[0, 0], [cols - 1, 0], [0, rows - 1], [cols - 1, rows - 1]], float)
    for truth in rig.projectors + rig.cameras:
        pts = apply_homography(frame_from_ref(rig, truth), corners)
        row0, col0, h, w = truth.region_rc
        # pixel centres at integers, so a region's edges at -0.5 (the pixel convention, by definition)
        assert np.all(pts[:, 0] >= col0 - 0.5) and np.all(pts[:, 0] <= col0 + w - 0.5), truth.device.name
        assert np.all(pts[:, 1] >= row0 - 0.5) and np.all(pts[:, 1] <= row0 + h - 0.5), truth.device.name


def test_mirror_array_devices_are_reflections_with_flipped_homographies():
    rig = build_rig(load_rig("demo"))
    centre = np.array(rig.reference.shape_rc[::-1], float) / 2
    for truth in rig.projectors + rig.cameras:
        assert truth.device.is_mirrored
        assert orientation_sign(frame_from_ref(rig, truth), centre) == -1
    array = build_rig(load_rig("array"))
    assert all(orientation_sign(frame_from_ref(array, t), centre) == 1 for t in array.projectors)


def test_virtual_devices_lie_on_a_plane_parallel_to_the_focal_plane():
    rig = build_rig(load_rig("paper"))
    centres = np.array([p.device.center_mm for p in rig.projectors])
    _, distance = rig.reference.plane_coords(centres)
    # exact by construction (the rig builder puts them there): float64 rounding only
    assert np.allclose(distance, rig.focal_distance_mm, atol=1e-6)
    # Each mirror is the perpendicular bisector of the real projector and its virtual image.
    for (point, normal), centre in zip(rig.mirrors, centres):
        assert np.isclose(np.dot(point - 0.0, normal), np.dot(centre, normal) / 2)


def test_coaxial_cameras_share_their_projector_centre():
    rig = build_rig(load_rig("demo"))
    for camera in rig.cameras:
        projector = rig.projectors[camera.coaxial_with]
        assert np.allclose(camera.device.center_mm, projector.device.center_mm)


def test_parallax_shift_matches_projection_at_another_depth():
    """calibration.parallax_shift_px predicts where each device sees a plane at depth d."""
    rig = build_rig(load_rig("demo"))
    calib = calibration_from_truth(rig)
    depth = 20.0
    ref_point = np.array([128.0, 128.0])
    world = rig.reference.shifted(depth).world_points(ref_point)
    # Where the reference viewpoint sees that world point on the focal plane:
    ref_view = _foot_on_focal_plane(rig, rig.aperture_center_mm, world)
    for truth, dev in zip(rig.projectors, calib.projectors):
        seen = _foot_on_focal_plane(rig, truth.device.center_mm, world)
        predicted = ref_view + calib.parallax_shift_px(dev, depth)
        # plane + parallax is exact for devices on a plane parallel to the focal plane (the design note): float64 rounding only
        assert np.allclose(seen, predicted, atol=1e-6)


def _foot_on_focal_plane(rig, origin, world):
    ref = rig.reference
    direction = world - origin
    t = np.dot(ref.center_mm - origin, ref.normal) / np.dot(direction, ref.normal)
    coords, _ = ref.plane_coords(origin + t * direction)
    return coords


def test_curved_rig_refocuses_exactly_where_translation_is_wrong(bench_module):
    """Devices on a sphere about the focal point: the exact plane-induced homographies of
    ``Calibration.at_depth`` match the true projection of the (tilted) focal plane to well under
    0.1 reference px; dropping the heights (translation only) is pixels off."""
    bench = bench_module("bench_geometry")
    rig = build_rig(load_rig("curved"))
    cal = calibration_from_truth(rig)
    heights = [cal.center_px(d)[2] * cal.ref_px_mm for d in cal.projectors]
    assert max(heights) - min(heights) > 50.0
    for depth in (-80.0, -40.0, 40.0, 80.0):
        assert bench.max_error_ref_px(rig, cal, depth_mm=depth, step=32) < 1e-3
        assert bench.max_error_ref_px(rig, bench.flattened(cal), depth_mm=depth, step=32) > 2.0
    assert bench.max_error_ref_px(rig, cal, depth_mm=30.0, tilt_rows_deg=12.0, tilt_cols_deg=-7.0,
                                  step=32) < 1e-3


def test_flat_rig_at_depth_is_the_plane_parallax_translation():
    cal = calibration_from_truth(build_rig(load_rig("demo")))
    for dev, moved in zip(cal.cameras, cal.at_depth(60.0).cameras):
        H = np.linalg.inv(dev.frame_from_ref) @ moved.frame_from_ref
        # exact by construction (a pure translation for these rigs): float64 rounding only
        np.testing.assert_allclose(H[:2, 2], cal.parallax_shift_px(dev, 60.0), atol=1e-6)
        np.testing.assert_allclose(H[:2, :2], np.eye(2), atol=1e-9)
        np.testing.assert_allclose(H[2], [0, 0, 1], atol=1e-12)


def test_a_tilt_beyond_what_the_rig_can_focus_is_refused():
    from engine.errors import SacError
    cal = calibration_from_truth(build_rig(load_rig("demo")))
    with pytest.raises(SacError, match="tilt"):
        cal.at_plane(FocalPlane(0.0, 85.0))
    with pytest.raises(SacError, match="reaches the devices|behind"):
        cal.at_plane(FocalPlane(0.0, 79.0))
