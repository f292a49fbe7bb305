"""Patterns through the simulated bench with the paper rig's true homographies.

The bench ray-traces the projector frame through the mirrors onto the scene and into the
camera; composition only knows the calibration (filled from the rig's truth). Views are
dark-subtracted and divided by the floodlit view, so the on-plane value is the fraction of
the projectors' light that reaches each point.
"""

import cv2
import numpy as np
import pytest

from engine.patterns import generate
from engine.projection import compose_projector_frame
from engine.recon.rectify import plan_rectification, rectify
from engine.sim.renderer import SimOptions
from engine.sim.load import make_renderer
from engine.sim.truth import calibration_from_truth

DEPTH_MM = 30.0


def screen_at(depth_mm):
    return {"schema": "sac-scene", "schema_version": 1, "name": f"screen-{depth_mm:g}",
            "objects": [{"type": "plane", "name": "screen", "center_mm": [0, 0, depth_mm],
                         "size_mm": [130, 130], "texture": {"kind": "constant", "albedo": 0.85},
                         "role": "target"}], "target": "screen"}


class Viewer:
    """Renders a reference image through the bench; returns (fraction of flood, valid)."""

    def __init__(self, depth_mm):
        self.renderer = make_renderer("paper", screen_at(depth_mm), options=SimOptions(frame_id=False))
        self.cal = calibration_from_truth(self.renderer.rig)
        # Cameras look at the screen where it is: their views are sampled on its plane.
        self.plan = plan_rectification(self.cal.at_depth(depth_mm))
        self.depth_mm = depth_mm
        self.dark, _ = self.views(np.zeros(self.cal.ref_shape_rc, bool), raw=True)
        self.flood, _ = self.views(np.ones(self.cal.ref_shape_rc, bool), raw=True)

    def views(self, ref_image, *, depth_mm=0.0, raw=False):
        frame = compose_projector_frame(ref_image, self.cal.at_depth(depth_mm))
        views, valid = rectify(self.renderer.render(frame), self.plan), self.plan.valid
        if raw:
            return views, valid
        return (views - self.dark) / np.maximum(self.flood - self.dark, 1e-6), valid


@pytest.fixture(scope="module")
def on_plane():
    return Viewer(0.0)


@pytest.fixture(scope="module")
def near():
    return Viewer(DEPTH_MM)


@pytest.mark.parametrize("family", ["pseudo-random", "sinuous"])
def test_screen_under_a_pattern_shows_the_reference_pattern(on_plane, family):
    # Projector and camera blur round the pattern's corners: the IoU loss is an edge band of
    # fixed width, about 2% for 16 px tiles and 1.3% for 24 px ones (measured; registration
    # itself is within a few hundredths of a pixel, checked below).
    kw = {"grid_offsets": "fixed"} if family == "pseudo-random" else {}  # the pattern measured
    lit, _ = generate(family, shape_rc=on_plane.cal.ref_shape_rc, tile_px=24, seed=4, **kw).trial(0)
    fraction, valid = on_plane.views(lit)
    for k in range(len(on_plane.cal.cameras)):
        seen = fraction[k] > 0.5
        inter = (seen & lit & valid[k]).sum()
        union = ((seen | lit) & valid[k]).sum()
        assert inter / union >= 0.98, f"camera {k}: IoU {inter / union:.4f}"
        shift = cv2.phaseCorrelate(lit.astype(np.float32), fraction[k].astype(np.float32))[0]
        assert np.abs(shift).max() < 0.1, f"camera {k}: pattern seen shifted by {shift}"


def tile_at_centre(cal, size=8):
    rows, cols = cal.ref_shape_rc
    tile = np.zeros(cal.ref_shape_rc, bool)
    r0, c0 = rows // 2 - size // 2, cols // 2 - size // 2
    tile[r0:r0 + size, c0:c0 + size] = True
    return tile, np.array([c0 + (size - 1) / 2, r0 + (size - 1) / 2])


def spots(fraction, valid, level):
    n, _, stats, centroids = cv2.connectedComponentsWithStats((valid & (fraction > level)).astype(np.uint8))
    return centroids[1:], stats[1:, cv2.CC_STAT_AREA]


def test_a_tile_on_the_plane_is_one_spot_lit_by_all_projectors(on_plane):
    tile, centre = tile_at_centre(on_plane.cal)
    fraction, valid = on_plane.views(tile)
    M = len(on_plane.cal.projectors)
    for k in (0, 5, 10):
        found, area = spots(fraction[k], valid[k], 0.5)
        assert len(found) == 1 and np.abs(found[0] - centre).max() < 0.5
        # All M projectors' light arrives there: the spot peaks near the floodlit level, far
        # above what one projector (1/M of it) could give.
        assert fraction[k].max() > 8.0 / M


def test_off_the_plane_a_tile_splits_into_m_spots_and_refocusing_converges(near):
    cal = near.cal
    tile, centre = tile_at_centre(cal)
    M = len(cal.projectors)
    # Plane + parallax: projector k's copy meets the plane DEPTH_MM nearer where the
    # reference viewpoint sees x - shift_k.
    predicted = centre - np.array([cal.parallax_shift_px(p, DEPTH_MM) for p in cal.projectors])
    fraction, valid = near.views(tile)
    for k in (0, 5, 10):
        # Each spot carries one projector's share (about 1/M of the flood): threshold at half.
        found, _ = spots(fraction[k], valid[k], 0.5 / M)
        assert len(found) == M
        error = np.linalg.norm(predicted[:, None] - found[None], axis=2).min(axis=1)
        assert error.max() < 0.75
    spacing = np.linalg.norm(predicted[:, None] - predicted[None], axis=2)
    assert spacing[~np.eye(M, dtype=bool)].min() > 10  # really M separate spots
    fraction, valid = near.views(tile, depth_mm=DEPTH_MM)
    for k in (0, 5, 10):
        found, _ = spots(fraction[k], valid[k], 0.5)
        assert len(found) == 1 and np.abs(found[0] - centre).max() < 0.5
        assert fraction[k].max() > 8.0 / M
