"""The predicted depth response q(d) against the note's closed form and the estimators."""

import numpy as np
import pytest

from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.depth_of_field import band_half_maximum_mm, depth_response
from engine.recon.handmade import grid_calibration


def test_dense_square_aperture_matches_the_note_closed_form():
    """Continuous square aperture: q = (1 - s/4w)^2 for s <= w, FWHM about 2.3 w Z / A."""
    n, pitch, tile = 41, 10.0, 12.0
    cal = grid_calibration(grid_rc=(n, n), camera_region_rc=(8, 8), projector_region_rc=(8, 8),
                           ref_shape_rc=(16, 16), aperture_pitch_px=pitch, mirrored_every=0)
    centre = (n * n) // 2
    A, Z = n * pitch, cal.focal_distance_mm
    for s_over_w in (0.2, 0.5, 0.9):
        mu = s_over_w * tile / A
        d = mu * Z / (1 + mu)
        q = depth_response(cal, d, tile_px=tile, camera=centre)
        # the design note's closed form, for the discrete 41 x 41 aperture: measured within 0.035 %
        assert q == pytest.approx((1 - s_over_w / 4) ** 2, rel=0.01)
    behind, front = band_half_maximum_mm(cal, tile_px=tile, camera=centre)
    assert behind < 0 < front
    assert front - behind == pytest.approx(2.34 * tile * Z / A, rel=0.03)  # measured 0.31 % (9.7x)
    assert float(depth_response(cal, 0.0, tile_px=tile, camera=centre)) == 1.0


@pytest.mark.parametrize("coaxial", [False, True])
def test_estimators_fall_off_with_depth_as_predicted(coaxial):
    """Idealised bench with real geometry: points at depth d, tiles on a 2-D grid.

    Coaxial: camera 5 shares projector 5's centre, whose ray always lands in the point's own
    tile; the estimators remove that share and the prediction leaves it out.
    """
    cal = grid_calibration(grid_rc=(4, 4), aperture_pitch_px=120.0, coaxial=coaxial)
    camera, tile, grid, N, f = 5, 8.0, 24, 64, 0.5
    rng = np.random.default_rng(11)
    patterns = rng.random((N, grid * grid)) < f
    c_cam = cal.cameras[camera].aperture_ref_px
    c_proj = np.array([p.aperture_ref_px for p in cal.projectors])
    pts = rng.uniform(0, grid * tile, (2, 120, 150))                  # (col, row) per point

    def tile_of(col, row):
        return (np.floor(row / tile) % grid) * grid + np.floor(col / tile) % grid

    for target in (0.8, 0.5, 0.25):
        # depth where the prediction equals target
        ds = np.linspace(0, 80, 801)
        d = ds[np.argmin(np.abs(depth_response(cal, ds, tile_px=tile, camera=camera) - target))]
        mu = cal.relative_depth(d)
        own = tile_of(*pts).astype(int)
        lit = patterns[:, own]
        views = np.zeros((N, 1, *own.shape), np.float32)
        for c in c_proj:
            delta = -mu * (c - c_cam)
            views[:, 0] += patterns[:, tile_of(pts[0] + delta[0], pts[1] + delta[1]).astype(int)]
        acc = ConfocalAccumulator(views.shape[1:], projector_count=16, coaxial=[coaxial])
        for t in range(N):
            acc.add_trial(views[t], lit=lit[t], extract=lit[t])
        acc.add_floodlit(np.full(views.shape[1:], 16.0, np.float32))
        q = float(depth_response(cal, d, tile_px=tile, camera=camera))
        normalized = acc.normalized().image.mean() / ((1 - acc.fill_fraction) * 16)
        differential = acc.differential().image.mean() / 16
        assert normalized == pytest.approx(q, abs=0.02)
        assert differential == pytest.approx(q, abs=0.02)


def test_multispot_spacing_keeps_spots_apart_and_is_the_smallest():
    """The rays of a point anywhere in the depth range stay within (s - 1) tiles of its spot
    for the chosen s, not for s - 1; blocks (0..55 mm) needs 7 on the demo rig's central
    camera, where spacing 4 read on/off 7.7 and 7 reads 13.5 of M = 16 (sac demo)."""
    from engine.recon.depth_of_field import _exact_offsets, multispot_spacing_tiles
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    cal = calibration_from_truth(build_rig(load_rig("demo")))
    cam = cal.central_camera()
    s = multispot_spacing_tiles(cal, tile_px=16, depth_range_mm=(0.0, 55.0), cameras=[cam])
    assert s == 7
    projectors = [p for j, p in enumerate(cal.projectors) if j != cal.cameras[cam].coaxial_with]
    reach = np.abs(_exact_offsets(cal, cal.cameras[cam], projectors, np.linspace(0.5, 55, 60), 0.0)).max()
    assert (s - 2) * 16 <= reach < (s - 1) * 16  # by definition of the spacing, not a figure
    # every camera, a wider range: wider spacing
    assert multispot_spacing_tiles(cal, tile_px=16, depth_range_mm=(-55.0, 55.0)) > s
