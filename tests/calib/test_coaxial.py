"""Projector regions of a coaxial mirror-array bench, through the frame-id card."""

import numpy as np
import pytest

from engine.calib.coaxial import coaxial_map, patch_frames, projector_regions
from engine.calib.regions import find_regions, region_iou
from engine.errors import SacError
from engine.geometry.homography import apply_homography


def test_patch_frames_carry_the_code_only_in_the_patch():
    frames = patch_frames((5, 7, 16, 40), frame_shape_rc=(64, 80))
    assert frames.shape == (2 * (6 + 4) + 2, 64, 80)
    outside = np.ones((64, 80), bool)
    outside[5:21, 7:47] = False
    assert not frames[:, outside].any() and frames[-2, 5:21, 7:47].min() == 255
    with pytest.raises(SacError, match="not inside"):
        patch_frames((60, 0, 16, 40), frame_shape_rc=(64, 80))


def test_demo_bench_projector_regions_from_the_card():
    from engine.sim.load import make_renderer
    from engine.sim.truth import calibration_from_truth

    renderer = make_renderer("demo", "screen", seed=0)
    truth = calibration_from_truth(renderer.rig)
    fmt = truth.projector_format
    patch, card = truth.frame_id["projector_rc"], truth.frame_id["camera_rc"]
    caps = np.stack([renderer.render(f[None])[0] for f in patch_frames(patch, frame_shape_rc=fmt.shape_rc,
                                                                    dtype=fmt.dtype)])
    H, figures = coaxial_map(caps, patch_rc=patch, camera_rc=card, name="demo card")
    # measured (the simulated bench, scripts/threshold-figures): every point an inlier, mean
    # 0.062 px (3.2x); the map's corners within 0.057 px of the truth (8.7x); IoU 1.0
    assert figures["inliers"] > 0.95 * figures["points"] and figures["mean_px"] < 0.2
    # the true coaxial map, from any mirror: camera frame_from_ref o inverse projector's
    p, c = truth.projectors[5], truth.cameras[5]
    true_H = c.frame_from_ref @ np.linalg.inv(p.frame_from_ref)
    corners = np.array([[0, 0], [fmt.shape_rc[1] - 1, 0], [0, fmt.shape_rc[0] - 1],
                        [fmt.shape_rc[1] - 1, fmt.shape_rc[0] - 1]], float)
    assert np.abs(apply_homography(H, corners) - apply_homography(true_H, corners)).max() < 0.5  # measured 0.057
    flood = renderer.render(np.full(fmt.array_shape, fmt.max_value, fmt.dtype))
    black = renderer.render(np.zeros(fmt.array_shape, fmt.dtype))
    cams = find_regions(flood[0], black[0], expected=16, exclude_rc=[card])
    projs = projector_regions(cams, H, proj_shape_rc=fmt.shape_rc)
    ious = [max(region_iou(r, dev.region_rc) for r in projs) for dev in truth.projectors]
    assert min(ious) >= 0.99, ious  # measured 1.0
