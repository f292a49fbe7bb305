"""Region finding on synthetic captures with blur, noise and vignetting; probes."""

import cv2
import numpy as np
import pytest

from engine.calib.regions import (assign_probes, find_regions, probe_frames, probe_response,
                                  region_iou, region_through_homography)
from engine.errors import SacError

SHAPE = (480, 640)


def _truth(rng):
    """A 3 x 4 mirror array with uneven sizes and gaps of 7-14 px."""
    regions = []
    row = 12
    for i in range(3):
        h = int(rng.integers(120, 140))
        col = 10
        for j in range(4):
            w = int(rng.integers(130, 142))
            regions.append((row, col, h, w))
            col += w + int(rng.integers(7, 15))
        row += h + int(rng.integers(7, 15))
    return regions


def _capture(regions, rng, *, blur_px, noise, vignette, level=200.0, black_level=12.0):
    """uint8 flood and black captures of lit rectangles through an imperfect lens."""
    light = np.zeros(SHAPE, np.float32)
    for r0, c0, h, w in regions:
        light[r0:r0 + h, c0:c0 + w] = 1.0
    if blur_px > 0:
        light = cv2.GaussianBlur(light, (0, 0), blur_px)
    rr, cc = np.mgrid[:SHAPE[0], :SHAPE[1]]
    rad2 = ((rr - 240) ** 2 + (cc - 320) ** 2) / (400.0 ** 2)
    fall = 1.0 / (1.0 + vignette * rad2) ** 2  # cos^4-like falloff
    flood = black_level + level * light * fall + rng.normal(0, noise, SHAPE)
    black = black_level + rng.normal(0, noise, SHAPE)
    return (np.clip(flood, 0, 255).astype(np.uint8), np.clip(black, 0, 255).astype(np.uint8),
            float(fall.min()))


@pytest.mark.parametrize("blur_px,noise,vignette", [(0.0, 0.0, 0.0), (1.5, 3.0, 0.8), (2.5, 5.0, 1.5)])
def test_regions_recovered_through_blur_noise_vignetting(blur_px, noise, vignette):
    rng = np.random.default_rng(11)
    truth = _truth(rng)
    flood, black, darkest = _capture(truth, rng, blur_px=blur_px, noise=noise, vignette=vignette)
    if vignette > 1:
        assert darkest < 0.3  # the corner regions at a third of the centre's: measured 0.16
    found = find_regions(flood, black, expected=len(truth), name="cam0")
    ious = [region_iou(f, t) for f, t in zip(found, truth)]
    # one edge one pixel off costs ~0.0075 of IoU on these ~135 px regions (measured 0.9924 at
    # the worst parametrisation): 0.985 allows two such edges, 1.97x over it (was 0.99, 1.3x);
    # the edges' own limit (1 px) follows
    assert min(ious) >= 0.985, (found, truth)
    edge_err = np.abs(np.array(found) - np.array(truth))
    assert edge_err.max() <= 1  # each edge within one pixel


def test_global_threshold_would_fail_where_refinement_does_not():
    # the reason for per-edge refinement: a global half-max threshold shrinks dim regions
    rng = np.random.default_rng(12)
    truth = _truth(rng)
    flood, black, _ = _capture(truth, rng, blur_px=2.5, noise=2.0, vignette=1.5)
    diff = flood.astype(float) - black
    mask = diff > 0.5 * np.percentile(diff, 99.9)
    r0, c0, h, w = truth[0]  # a corner region
    assert mask[r0:r0 + h, c0:c0 + w].mean() < 0.9  # measured 0.0012: the global threshold fails
    assert region_iou(find_regions(flood, black)[0], truth[0]) >= 0.99  # measured 1.0: edge-exact


def test_wrong_count_and_dark_flood_are_refused():
    rng = np.random.default_rng(13)
    truth = _truth(rng)
    flood, black, _ = _capture(truth, rng, blur_px=1.0, noise=1.0, vignette=0.2)
    with pytest.raises(SacError, match="cam1: found 12 lit regions, expected 16"):
        find_regions(flood, black, expected=16, name="cam1")
    with pytest.raises(SacError, match="no brighter"):
        find_regions(black, black, name="cam1")


def test_probes_associate_projector_regions_with_camera_regions():
    rng = np.random.default_rng(14)
    cam_regions = _truth(rng)
    proj_regions = [(r // 2, c // 2, h // 2, w // 2) for r, c, h, w in cam_regions]
    frames = probe_frames(proj_regions, shape_rc=(240, 320))
    assert frames.shape == (12, 240, 320)
    assert [int(f.sum() // 255) for f in frames] == [h * w for _, _, h, w in proj_regions]
    perm = rng.permutation(12)  # mirrors put each projector region in some camera region
    black = np.full(SHAPE, 10, np.uint8)
    caps = []
    for k in range(12):
        cap, _, _ = _capture([cam_regions[perm[k]]], rng, blur_px=1.0, noise=2.0, vignette=0.5)
        caps.append(np.clip(cap.astype(int) + 15, 0, 255).astype(np.uint8))  # stray light
    assigned = assign_probes(probe_response(np.stack(caps), black, cam_regions))
    np.testing.assert_array_equal(assigned, perm)
    with pytest.raises(SacError, match="probe 0 lights no region clearly"):
        assign_probes(np.ones((3, 3)))


def test_region_through_homography():
    H = np.array([[2.0, 0, 10], [0, 2.0, 4], [0, 0, 1]])
    # rows 10..39 span [9.5, 39.5] -> [23, 83]: pixels 24..83; cols 19.5..59.5 -> [49, 129]
    assert region_through_homography((10, 20, 30, 40), H, shape_rc=(480, 640)) == (24, 50, 60, 80)
    mirror = np.array([[-1.0, 0, 639], [0, 1.0, 0], [0, 0, 1]])  # left-right flip of a frame
    assert region_through_homography((10, 20, 30, 40), mirror, shape_rc=(480, 640)) == (10, 580, 30, 40)
    assert region_through_homography((10, 20, 30, 40), np.eye(3), shape_rc=(30, 40)) == (10, 20, 20, 20)


def test_dim_margins_and_frame_id_card():
    """As on the simulated demo rig: parts of each mirror see the screen lit by only a few
    projectors (a dim margin around a bright, tilted core), and the frame-id card, which a
    flood lights too, touches a region."""
    rng = np.random.default_rng(21)
    truth = [(40, 30, 180, 200), (40, 250, 180, 200), (240, 30, 180, 200), (240, 250, 180, 200)]
    light = np.zeros(SHAPE, np.float32)
    for r0, c0, h, w in truth:
        light[r0:r0 + h, c0:c0 + w] = 0.1  # the dim margin reaches the mirror's edge
        core = np.array([[c0 + 30, r0 + 20], [c0 + w - 10, r0 + 35], [c0 + w - 35, r0 + h - 15],
                         [c0 + 15, r0 + h - 30]], np.int32)
        mask = np.zeros(SHAPE, np.uint8)
        cv2.fillConvexPoly(mask, core, 1)
        light[mask.astype(bool)] = 1.0
    light = cv2.GaussianBlur(light, (0, 0), 4.0) * (light > 0)  # soft core, sharp mirror edge
    card = (10, 200, 30, 120)  # rows 10..39, just above the top regions (row 40)
    light[card[0]:card[0] + card[2], card[1]:card[1] + card[3]] = 1.0
    flood = np.clip(10 + 220 * light + rng.normal(0, 2.0, SHAPE), 0, 255).astype(np.uint8)
    black = np.clip(10 + rng.normal(0, 2.0, SHAPE), 0, 255).astype(np.uint8)
    with pytest.raises(SacError, match="found 5 lit regions, expected 4"):
        find_regions(flood, black, expected=4)
    found = find_regions(flood, black, expected=4, exclude_rc=[card])
    assert min(region_iou(f, t) for f, t in zip(found, truth)) >= 0.99, found  # measured 1.0


@pytest.mark.parametrize("rig", ["demo", "paper"])
def test_camera_regions_on_the_simulated_bench(rig):
    """Flood and black frames rendered by the simulated bench (engine.sim) of a shipped rig:
    every virtual camera's region is found with IoU >= 0.99 against the simulator's truth."""
    from engine.sim.load import make_renderer
    from engine.sim.truth import calibration_from_truth

    renderer = make_renderer(rig, "screen", seed=0)
    truth = calibration_from_truth(renderer.rig)
    fmt = truth.projector_format
    flood = renderer.render(np.full(fmt.array_shape, fmt.max_value, fmt.dtype))
    black = renderer.render(np.zeros(fmt.array_shape, fmt.dtype))
    exclude = [truth.frame_id["camera_rc"]] if truth.frame_id else []
    found = find_regions(flood[0], black[0], expected=len(truth.cameras), exclude_rc=exclude,
                         name=f"{rig} camera")
    ious = [max(region_iou(f, cam.region_rc) for f in found) for cam in truth.cameras]
    assert min(ious) >= 0.99, ious  # measured 1.0 (the rigs' regions are whole pixels)


def test_region_cover_mode():
    H = np.array([[0.5, 0, -0.1], [0, 0.5, -0.1], [0, 0, 1]])  # camera 2x the projector
    # outline [36.5, 299.5] -> [18.15, 149.65]: centres inside 19..149; cells overlapping it
    # by more than 0.25 px 18..149 (pixel 18 by 0.35, pixel 150 by only 0.15)
    assert region_through_homography((37, 37, 263, 263), H, shape_rc=(576, 576)) == (19, 19, 131, 131)
    assert region_through_homography((37, 37, 263, 263), H, shape_rc=(576, 576),
                                     min_overlap_px=0.25) == (18, 18, 132, 132)
