"""``make_renderer`` keeps the last renderers' precomputed transport: a renderer made again
renders exactly what one built afresh renders, with its own noise."""

import numpy as np

from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.renderer import SceneRenderer
from engine.sim.load import make_renderer, texel_mm_for
from engine.sim.scene import build_scene, load_scene_document


def test_a_renderer_made_again_renders_what_a_fresh_one_does_with_its_own_noise():
    geometry = build_rig(load_rig("demo"))
    fresh = SceneRenderer(geometry, build_scene(load_scene_document("screen"), geometry.reference,
                                                 texel_mm=texel_mm_for(geometry)), seed=2)
    fmt = geometry.projector_format
    frame = np.full(fmt.array_shape, fmt.max_value // 2, fmt.dtype)
    first = make_renderer("demo", "screen", seed=2)
    first.render(frame)  # advances the first renderer's own noise stream only
    again = make_renderer("demo", "screen", seed=2)
    # the running stream (no noise key) starts afresh: the fresh renderer's first two frames
    np.testing.assert_array_equal(again.render(frame), fresh.render(frame))
    np.testing.assert_array_equal(again.render(frame), fresh.render(frame))
    np.testing.assert_array_equal(first.render(frame, noise_key=5), fresh.render(frame, noise_key=5))
    other_seed = make_renderer("demo", "screen", seed=3)
    assert not np.array_equal(other_seed.render(frame, noise_key=5), fresh.render(frame, noise_key=5))
    # another scene (the board, moved) is another transport, not the screen's
    board = make_renderer(geometry, "target", seed=2)
    assert not np.array_equal(board.render(frame, noise_key=5), fresh.render(frame, noise_key=5))
