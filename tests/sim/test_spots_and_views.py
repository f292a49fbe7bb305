"""What a projector pixel and a flood frame light, as seen through the mirrors."""

import cv2
import numpy as np

from engine.geometry.homography import apply_homography
from engine.sim.truth import frame_from_ref

from .conftest import flood


def test_one_lit_projector_pixel_lights_one_spot_where_the_geometry_says(ideal_screen_renderer):
    renderer = ideal_screen_renderer
    rig = renderer.rig
    screen = renderer.scene.objects[0]
    for k in (2, 9):
        truth = rig.projectors[k]
        row0, col0, rows, cols = truth.region_rc
        pixel_rc = (row0 + rows // 3, col0 + 2 * cols // 3)
        frame = np.zeros(rig.projector_format.array_shape, np.uint8)
        frame[0, pixel_rc[0], pixel_rc[1]] = 255
        irr = renderer.irradiance(renderer.virtual_sources(renderer.projector_light(frame)))[0]
        lit = (irr > 0.05 * irr.max()).astype(np.uint8)
        count, _, stats, centroids = cv2.connectedComponentsWithStats(lit)
        assert count == 2, f"projector {k}: {count - 1} spots"
        # The spot sits where the projector's ray through that pixel meets the screen.
        ref_cr = apply_homography(np.linalg.inv(frame_from_ref(rig, truth)), np.array(pixel_rc[::-1], float))
        world = rig.reference.world_points(ref_cr)
        expected_tex = ((world - screen.center_mm) @ screen.col_axis + screen.size_mm[1] / 2) / screen.texel_mm - 0.5, \
                       ((world - screen.center_mm) @ screen.row_axis + screen.size_mm[0] / 2) / screen.texel_mm - 0.5
        rows, cols = renderer.texel_windows[0]
        assert np.hypot(centroids[1][0] + cols.start - expected_tex[0],
                        centroids[1][1] + rows.start - expected_tex[1]) < 1.0
        # About one projector pixel wide: a ~0.6 mm footprint on a 0.27 mm texel grid.
        assert stats[1, cv2.CC_STAT_AREA] < 60


def test_flood_lit_screen_gives_one_sub_view_per_region(ideal_screen_renderer):
    renderer = ideal_screen_renderer
    rig = renderer.rig
    image = renderer.render(flood(rig))[0]
    black = rig.spec.camera.black_level_dn
    lit = (image > black + 0.2 * (image.max() - black)).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(lit)
    card_r0, card_c0, card_h, card_w = rig.frame_id["camera_rc"]
    blobs = [i for i in range(1, count) if stats[i, cv2.CC_STAT_AREA] > 50]
    in_card = [i for i in blobs if stats[i, cv2.CC_STAT_TOP] >= card_r0 and
               stats[i, cv2.CC_STAT_TOP] + stats[i, cv2.CC_STAT_HEIGHT] <= card_r0 + card_h]
    views = [i for i in blobs if i not in in_card]
    assert len(in_card) == 1 and len(views) == len(rig.cameras) == 16
    for truth in rig.cameras:
        row0, col0, rows, cols = truth.region_rc
        inside = labels[row0:row0 + rows, col0:col0 + cols]
        ids = set(np.unique(inside)) - {0}
        assert len(ids) == 1, truth.device.name
        label = ids.pop()
        assert np.count_nonzero(labels == label) == np.count_nonzero(inside == label)  # nothing outside
        assert np.count_nonzero(inside == label) > 0.6 * rows * cols
