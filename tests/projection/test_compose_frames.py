"""Projector-frame composition with hand-made calibrations: spots land where the homographies
say, frames stay black outside regions and binary when asked, refocusing converges."""

from dataclasses import replace

import cv2
import numpy as np
import pytest

from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError
from engine.geometry.homography import (apply_homography, device_from_plane, orientation_sign,
                                        translation)
from engine.geometry.pinhole import PinholeDevice, intrinsics_from_fov, look_at
from engine.geometry.reference_plane import ReferencePlane
from engine.patterns import generate
from engine.projection import compose_projector_frame, region_masks, warp_to_region
from engine.recon.handmade import grid_calibration, mild_homography

REF = (128, 160)


def projector_array(calibration, count):
    """The calibration's projectors repeated on ``count`` physical projectors (a device
    array), each copy with its own homography jitter and aperture position."""
    rng = np.random.default_rng(9)
    devices = list(calibration.projectors)
    for p in range(1, count):
        for d in calibration.projectors:
            jitter = translation(*rng.uniform(-3.0, 3.0, 2))
            devices.append(replace(d, name=f"{d.name}@{p}", physical_index=p,
                                   frame_from_ref=jitter @ d.frame_from_ref,
                                   aperture_ref_px=d.aperture_ref_px + [7.0 * p, 3.0 * p]))
    fmt = replace(calibration.projector_format, count=count)
    return replace(calibration, projectors=tuple(devices), projector_format=fmt)


@pytest.fixture(scope="module")
def rig():
    # Two physical projectors of 2 x 3 regions each; device 4 (and its copy 10) is seen in a
    # mirror.
    one = grid_calibration(grid_rc=(2, 3), projector_region_rc=(150, 160), ref_shape_rc=REF,
                           aperture_pitch_px=300.0, mirrored_every=5, margin=0.1, seed=2)
    return projector_array(one, 2)


def tile_image(row0, col0, size=8, shape=REF):
    img = np.zeros(shape, bool)
    img[row0:row0 + size, col0:col0 + size] = True
    return img


def spot_centroids(frame, calibration):
    """(col, row) centroid, in full-frame pixels, of the lit pixels of each region."""
    out = []
    for d in calibration.projectors:
        r0, c0, h, w = d.region_rc
        rr, cc = np.nonzero(frame[d.physical_index, r0:r0 + h, c0:c0 + w])
        out.append((cc.mean() + c0, rr.mean() + r0) if rr.size else (np.nan, np.nan))
    return np.array(out)


MIRRORED = [4, 10]


def test_a_lit_tile_lands_where_each_homography_says(rig):
    signs = [orientation_sign(d.frame_from_ref) for d in rig.projectors]
    assert [k for k, s in enumerate(signs) if s < 0] == MIRRORED
    spots = {}
    for name, col0 in (("left", 30), ("right", 110)):
        frame = compose_projector_frame(tile_image(60, col0), rig)
        assert frame.shape == (2, 300, 480) and frame.dtype == np.uint8
        centre = np.array([col0 + 3.5, 63.5])
        predicted = np.array([apply_homography(d.frame_from_ref, centre) for d in rig.projectors])
        spots[name] = spot_centroids(frame, rig)
        # measured 0.40 / 0.41 px (no draw; scripts/threshold-figures): 1.84x
        assert np.abs(spots[name] - predicted).max() < 0.75
    # Mirrored devices show the right tile to the left of the left one; the others do not.
    order = spots["right"][:, 0] > spots["left"][:, 0]
    assert not order[MIRRORED].any() and np.all(np.delete(order, MIRRORED))


def test_outside_the_regions_stays_black_and_footprints_are_exact():
    shape = (60, 90)
    regions = [(10, 20, 80, 100), (100, 150, 90, 120)]
    devices = []
    for k, region in enumerate(regions):
        local = mild_homography(np.random.default_rng(k), src_shape_rc=shape,
                                dst_shape_rc=region[2:], margin=0.15, mirrored=k == 1)
        shift = np.array([[1, 0, region[1]], [0, 1, region[0]], [0, 0, 1.0]])
        devices.append(VirtualDevice(f"d{k}", 0, region, shift @ local, np.zeros(2)))
    fmt = FrameFormat(1, (200, 300), "uint16")
    cal = Calibration("two", shape, 1.0, 1000.0, tuple(devices), tuple(devices), fmt, fmt)
    frame = compose_projector_frame(np.ones(shape, bool), cal)[0]
    inside = np.zeros(frame.shape, bool)
    for d in devices:
        r0, c0, h, w = d.region_rc
        inside[r0:r0 + h, c0:c0 + w] = True
        rr, cc = np.mgrid[r0:r0 + h, c0:c0 + w]
        ref = apply_homography(d.ref_from_frame, np.stack([cc, rr], -1).astype(float))
        # Nearest sampling: lit iff the preimage rounds into the reference grid.
        edge = np.minimum.reduce([ref[..., 0] + 0.5, shape[1] - 0.5 - ref[..., 0],
                                  ref[..., 1] + 0.5, shape[0] - 0.5 - ref[..., 1]])
        lit = frame[r0:r0 + h, c0:c0 + w] > 0
        wrong = lit != (edge > 0)
        assert np.all(np.abs(edge[wrong]) < 0.02)
        # measured 4302 of 10 800 and 4319 of 8000 lit (no draw): 0.25 is 1.59x under the first
        # (was 0.3, 1.33x)
        assert lit.sum() > 0.25 * h * w
    assert not frame[~inside].any()
    assert set(np.unique(frame)) == {0, 65535}


@pytest.mark.parametrize("dtype", ["uint8", "uint16"])
def test_binary_stays_binary_unless_asked(rig, dtype):
    cal = replace(rig, projector_format=replace(rig.projector_format, dtype=dtype))
    lit, _ = generate("pseudo-random", shape_rc=REF, tile_px=8, seed=4).trial(0)
    top = np.iinfo(dtype).max
    for image in (lit, lit.astype(np.float32)):
        frame = compose_projector_frame(image, cal)
        assert frame.dtype == np.dtype(dtype) and set(np.unique(frame)) == {0, top}
    smooth = compose_projector_frame(lit, cal, sampling="linear")
    assert np.any((smooth > 0) & (smooth < top))


def test_values_map_zero_one_to_the_dtype_range(rig):
    cal16 = replace(rig, projector_format=replace(rig.projector_format, dtype="uint16"))
    for cal, value in ((rig, 0.5), (cal16, 0.25)):
        frame = compose_projector_frame(np.full(REF, value, np.float32), cal)
        footprint = np.zeros(frame.shape, bool)
        for d, mask in zip(cal.projectors, region_masks(cal)):
            r0, c0, h, w = d.region_rc
            footprint[d.physical_index, r0:r0 + h, c0:c0 + w] = mask
        expected = round(value * np.iinfo(cal.projector_format.dtype).max)
        inner = footprint & np.roll(footprint, 2, axis=1) & np.roll(footprint, -2, axis=1) \
            & np.roll(footprint, 2, axis=2) & np.roll(footprint, -2, axis=2)
        assert np.all(frame[inner] == expected)
        # Linear sampling blends edge pixels with black up to one pixel beyond the
        # nearest-sampling footprint; nothing further out is lit.
        near = np.stack([cv2.dilate(f.view(np.uint8), np.ones((3, 3), np.uint8)) for f in footprint])
        assert not frame[~near.astype(bool)].any()


def test_depth_moves_each_copy_by_its_parallax_shift(rig):
    depth = 120.0
    centre = np.array([73.5, 63.5])
    frame = compose_projector_frame(tile_image(60, 70), rig.at_depth(depth))
    mu = depth / (rig.focal_distance_mm - depth)
    c_ref = np.mean([d.aperture_ref_px for d in rig.projectors], axis=0)
    predicted = np.array([apply_homography(d.frame_from_ref, centre - mu * (d.aperture_ref_px - c_ref))
                          for d in rig.projectors])
    spots = spot_centroids(frame, rig)
    # measured 0.474 px (1.58x); the unrefocused copies 35.5 px away (7x the 5 below)
    assert np.abs(spots - predicted).max() < 0.75
    at_plane = spot_centroids(compose_projector_frame(tile_image(60, 70), rig), rig)
    assert np.abs(spots - at_plane).max() > 5  # the shift is not negligible


def test_warp_to_region_and_masks_match_the_frame(rig):
    lit, _ = generate("sinuous", shape_rc=REF, tile_px=8, seed=1).trial(0)
    at30 = rig.at_depth(30.0)
    frame = compose_projector_frame(lit, at30)
    flood = compose_projector_frame(np.ones(REF, bool), rig)
    for d, moved, mask in zip(rig.projectors, at30.projectors, region_masks(rig)):
        r0, c0, h, w = d.region_rc
        assert np.array_equal(warp_to_region(lit, at30, moved),
                              frame[d.physical_index, r0:r0 + h, c0:c0 + w])
        assert np.array_equal(mask, flood[d.physical_index, r0:r0 + h, c0:c0 + w] > 0)


def test_area_sampling_averages_fine_detail():
    cal = grid_calibration(grid_rc=(2, 2), projector_region_rc=(192, 256),
                           ref_shape_rc=(512, 512), seed=3)
    checker = (np.add.outer(np.arange(512), np.arange(512)) % 2).astype(bool)
    masks = region_masks(cal)
    for sampling, spread in (("area", 12.0), ("nearest", 100.0)):
        frame = compose_projector_frame(checker, cal, sampling=sampling)
        d, mask = cal.projectors[0], masks[0]
        r0, c0, h, w = d.region_rc
        values = frame[0, r0 + 20:r0 + h - 20, c0 + 20:c0 + w - 20][mask[20:-20, 20:-20]]
        # measured within 0.18 of 127.5 (28x)
        assert abs(values.mean() - 127.5) < 5  # half the light either way
        assert (values.std() < spread) == (sampling == "area")


def test_projector_array_and_refocus_converge_on_the_new_plane():
    # Four pinhole projectors on the aperture plane z = 0, each its own physical device,
    # verging on a reference plane at Z = 1000 mm: a real plane + parallax geometry.
    Z, depth = 1000.0, 200.0
    ref = ReferencePlane(np.array([0.0, 0.0, Z]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                         (161, 161), 1.0)
    K = intrinsics_from_fov(size_rc=(240, 320), fov_deg=25)
    devices, pins = [], []
    for k, (x, y) in enumerate([(-150, -100), (150, -100), (-150, 100), (150, 100)]):
        centre = np.array([x, y, 0.0])
        pin = PinholeDevice.at(K=K, R=look_at(eye=centre, target=ref.center_mm), center_mm=centre,
                               size_rc=(240, 320))
        H = device_from_plane(pin, origin_mm=ref.origin_mm, col_axis_mm=ref.col_axis * ref.px_mm,
                              row_axis_mm=ref.row_axis * ref.px_mm)
        foot = ref.plane_coords(centre)[0]
        devices.append(VirtualDevice(f"p{k}", k, (0, 0, 240, 320), H, foot))
        pins.append(pin)
    fmt = FrameFormat(4, (240, 320), "uint8")
    cal = Calibration("array", ref.shape_rc, ref.px_mm, Z, tuple(devices), tuple(devices), fmt, fmt)
    tile = np.zeros(ref.shape_rc, bool)
    tile[96:101, 56:61] = True  # centre (58, 98)

    def hits(frame, plane):
        """Where each projector's spot ray meets ``plane`` (in-plane mm, (col, row))."""
        out = []
        for d, pin in zip(devices, pins):
            rr, cc = np.nonzero(frame[d.physical_index])
            ray = pin.rays(np.array([cc.mean(), rr.mean()]))
            s = (plane.center_mm[2] - pin.center_mm[2]) / ray[2]
            out.append(plane.plane_coords(pin.center_mm + s * ray)[0] * plane.px_mm)
        return np.array(out)

    near = ref.shifted(depth)
    split = hits(compose_projector_frame(tile, cal), near)
    # Unrefocused: rays meet on the reference plane, so at the near plane they split into M
    # spots spaced like the devices, scaled by depth / Z (similar triangles).
    spacing = np.linalg.norm(split[1] - split[0])
    # similar triangles (physics of the pinhole): measured within 0.113 (4.4x)
    assert abs(spacing - 300.0 * depth / Z) < 0.5
    refocused = hits(compose_projector_frame(tile, cal.at_depth(depth)), near)
    # the copies converge at the new depth: measured 0.484 (no draw), limit 0.75 (1.55x; was 0.5,
    # 1.03x), against unrefocused copies spaced 300 depth / Z apart
    assert np.ptp(refocused, axis=0).max() < 0.75
    # ... on the point the reference viewpoint sees at the tile's reference location.
    c_ref = np.mean([ref.plane_coords(p.center_mm)[0] for p in pins], axis=0) * ref.px_mm
    expected = c_ref + (np.array([58.0, 98.0]) - c_ref) * (Z - depth) / Z
    assert np.abs(refocused.mean(axis=0) - expected).max() < 0.5


@pytest.mark.parametrize("change, word", [
    (dict(image=np.zeros((10, 10), bool)), "shape"),
    (dict(image=np.full(REF, 2.0)), r"\[0, 1\]"),
    (dict(image=np.where(np.eye(*REF, dtype=bool), np.nan, 0.5)), r"\[0, 1\]"),
    (dict(image=np.full(REF, -np.inf)), r"\[0, 1\]"),
    (dict(image=np.zeros(REF, np.uint8)), "dtype"),
    (dict(sampling="cubic"), "sampling"),
    (dict(region=(250, 0, 100, 100)), "region_rc"),
    (dict(physical=5), "physical_index"),
    (dict(depth_mm=5000.0), "depth_mm"),
])
def test_bad_input_raises_sac_error(rig, change, word):
    cal = rig
    if "region" in change or "physical" in change:
        d = cal.projectors[0]
        d = replace(d, region_rc=change.get("region", d.region_rc),
                    physical_index=change.get("physical", d.physical_index))
        cal = replace(cal, projectors=(d,) + cal.projectors[1:])
    with pytest.raises(SacError, match=word):
        # composition takes the plane's homographies: a depth is refused where it becomes them
        cal = cal.at_depth(change["depth_mm"]) if "depth_mm" in change else cal
        compose_projector_frame(change.get("image", np.zeros(REF, bool)), cal,
                                sampling=change.get("sampling"))


def test_refocus_is_the_calibrations_parallax_rule(rig):
    from engine.geometry.homography import translation
    for d, moved in zip(rig.projectors, rig.at_depth(75.0).projectors):
        shifted = d.region_from_ref() @ translation(*rig.parallax_shift_px(d, 75.0))
        assert np.allclose(shifted, moved.region_from_ref())


def test_a_matte_loads_with_its_values_where_the_homographies_say(rig):
    # A smooth matte (a ramp along columns) sampled linearly: the frame pixel p shows the
    # matte at H^-1(p), rounded to the dtype.
    matte = np.tile(np.linspace(0.0, 1.0, REF[1], dtype=np.float32), (REF[0], 1))
    seq = generate("mask", shape_rc=REF, mask=matte)
    frame = compose_projector_frame(seq.image(0), rig)
    for d, mask in zip(rig.projectors, region_masks(rig)):
        r0, c0, h, w = d.region_rc
        inner = cv2.erode(mask.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        rr, cc = np.nonzero(inner)
        ref = apply_homography(d.ref_from_frame, np.stack([cc + c0, rr + r0], -1).astype(float))
        expected = ref[:, 0] / (REF[1] - 1) * 255
        got = frame[d.physical_index, r0:r0 + h, c0:c0 + w][inner].astype(float)
        assert np.abs(got - expected).max() <= 1.0


def test_colour_projectors_get_the_grey_frame_in_every_channel(rig):
    colour = replace(rig, projector_format=replace(rig.projector_format, channels=3))
    lit, _ = generate("sinuous", shape_rc=REF, tile_px=8, seed=2).trial(0)
    frame = compose_projector_frame(lit, colour)
    assert frame.shape == colour.projector_format.array_shape == (2, 300, 480, 3)
    grey = compose_projector_frame(lit, rig)
    assert all(np.array_equal(frame[..., c], grey) for c in range(3))


def test_a_changed_calibration_is_never_served_stale_homographies(rig):
    tile = tile_image(60, 70)
    before = spot_centroids(compose_projector_frame(tile, rig), rig)
    moved = replace(rig, projectors=tuple(replace(d, frame_from_ref=translation(5.0, -3.0) @ d.frame_from_ref)
                                          for d in rig.projectors))
    after = spot_centroids(compose_projector_frame(tile, moved), moved)
    assert np.allclose(after - before, [5.0, -3.0], atol=0.75)
    again = spot_centroids(compose_projector_frame(tile, rig), rig)
    assert np.array_equal(again, before)
