"""A view's validity from its homography, per reference row (``valid_spans``), equals mapping
every grid cell through it (the former ``region_validity``), for any homography: mirrored,
negated (its sign is arbitrary), perspective strong enough to put the horizon inside the grid."""

import numpy as np

from engine.geometry.homography import apply_homography
from engine.recon.rectify import region_validity


def _per_cell(H, region_rc, ref_rc):
    rows, cols = ref_rc
    cc, rr = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    w = H[2, 0] * cc + H[2, 1] * rr + H[2, 2]
    w *= np.sign(H[2, 0] * (cols - 1) / 2 + H[2, 1] * (rows - 1) / 2 + H[2, 2]) or 1.0
    pts = apply_homography(H, np.stack([cc, rr], axis=-1))
    return ((w > 0) & (pts[..., 0] >= 0) & (pts[..., 0] <= region_rc[3] - 1)
            & (pts[..., 1] >= 0) & (pts[..., 1] <= region_rc[2] - 1))


def test_spans_equal_the_per_cell_map_for_random_homographies():
    rng = np.random.default_rng(20)
    region, ref = (0, 0, 120, 160), (100, 130)
    horizon_inside = 0
    for i in range(200):
        H = np.eye(3) + rng.normal(0, [[0.3, 0.3, 40], [0.3, 0.3, 40], [0.004, 0.004, 0.3]])
        if i % 3 == 0:
            H = -H
        if i % 5 == 0:
            H = np.diag([-1.0, 1.0, 1.0]) @ H  # a mirrored device
        if i % 7 == 0:  # whole-pixel shifts put samples exactly on the region's edges
            H = np.array([[1, 0, rng.integers(-50, 50)], [0, 1, rng.integers(-50, 50)], [0, 0, 1.0]])
        cc, rr = np.meshgrid(np.arange(ref[1]), np.arange(ref[0]))
        w = H[2, 0] * cc + H[2, 1] * rr + H[2, 2]
        horizon_inside += bool((w > 0).any() and (w < 0).any())
        np.testing.assert_array_equal(region_validity(H, region, ref), _per_cell(H, region, ref))
    assert horizon_inside > 10  # the cases include views whose horizon crosses the grid


def test_streamed_mean_equals_rectify_then_combine(shared_data):
    """The refocus mean (validity from spans, views streamed, outside filled with 0) equals
    rectifying every view and combining over the per-cell validity, on real tilted views."""
    from engine.geometry.plane_induced import FocalPlane
    from engine.recon.posed import posed_calibration
    from engine.recon.rectify import plan_rectification, rectify
    from engine.recon.sap import combine_views, sap_at_plane

    forest = shared_data / "aos-f0-forest"
    calibration, frames = posed_calibration(forest / "poses" / "poses_first30.json", forest / "images_ldr",
                                            fov_deg=50.8, ref_shape_rc=(420, 760))
    frames = frames.astype(np.float32)
    for depth, tilt in ((0.0, 0.0), (9000.0, 20.0)):
        plane = FocalPlane(depth, tilt, 0.0)
        streamed = sap_at_plane(frames, calibration, plane)
        plan = plan_rectification(calibration.at_plane(plane))
        combined = combine_views(rectify(frames, plan), valid=plan.valid)
        np.testing.assert_array_equal(streamed.valid, combined.valid)
        assert 0.2 < plan.valid.mean() < 0.95  # views see the grid in part: the masked rows count
        # float32 sums in another order (rounding): within 2e-5 relative of grey levels up to 255
        np.testing.assert_allclose(streamed.image, combined.image, rtol=0, atol=5e-3)
