"""Rig geometry: mirrored virtual devices, regions, and the plane + parallax layout."""

import numpy as np
import pytest

from engine.geometry.homography import apply_homography, orientation_sign
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.truth import calibration_from_truth, frame_from_ref


@pytest.mark.parametrize("name", ["demo", "paper", "array"])
def test_reference_plane_lands_inside_every_region(name):
    rig = build_rig(load_rig(name))
    rows, cols = rig.reference.shape_rc
    corners = np.array([[0, 0], [cols - 1, 0], [0, rows - 1], [cols - 1, rows - 1]], float)
    for truth in rig.projectors + rig.cameras:
        pts = apply_homography(frame_from_ref(rig, truth), corners)
        row0, col0, h, w = truth.region_rc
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
        assert np.allclose(seen, predicted, atol=1e-6)


def _foot_on_focal_plane(rig, origin, world):
    ref = rig.reference
    direction = world - origin
    t = np.dot(ref.center_mm - origin, ref.normal) / np.dot(direction, ref.normal)
    coords, _ = ref.plane_coords(origin + t * direction)
    return coords
