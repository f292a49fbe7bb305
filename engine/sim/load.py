"""Build a simulated bench from shipped (or user) rig and scene names."""

from __future__ import annotations

import hashlib
import pickle
from collections import OrderedDict
from pathlib import Path

from engine.rigs.build import RigGeometry, build_rig
from engine.rigs.schema import load_rig
from engine.sim.renderer import SceneRenderer, SimOptions
from engine.sim.scene import build_scene, load_scene_document


def texel_mm_for(rig: RigGeometry) -> float:
    """Texel size fine enough for every camera and for the reference grid."""
    camera_px_mm = rig.focal_distance_mm / rig.cameras[0].device.K[0, 0]
    return 0.9 * min(rig.reference.px_mm, camera_px_mm * 1.5)


def make_renderer(rig: str | Path | RigGeometry, scene: str | Path | dict, *, seed: int = 0,
               options: SimOptions = SimOptions()) -> SceneRenderer:
    """A ``SceneRenderer`` for a rig (name, path or geometry) and a scene (name, path or document)."""
    geometry = rig if isinstance(rig, RigGeometry) else build_rig(load_rig(rig))
    document = scene if isinstance(scene, dict) else load_scene_document(scene)
    built = build_scene(document, geometry.reference, texel_mm=texel_mm_for(geometry))
    try:
        key = hashlib.sha1(pickle.dumps((geometry, built, options), protocol=5)).digest()
    except (pickle.PicklingError, TypeError, AttributeError):
        return SceneRenderer(geometry, built, seed=seed, options=options)
    kept = _KEPT.pop(key, None) or SceneRenderer(geometry, built, seed=seed, options=options)
    _KEPT[key] = kept  # the most recent last
    while len(_KEPT) > KEPT_RENDERERS:
        _KEPT.popitem(last=False)
    return kept.sharing_transport(seed=seed, rig=geometry, scene=built)


# A renderer's precomputed light transport (0.5-2.3 s of CPU on the demo rig, 19-81 MB of
# maps) is a function of the geometry, the built scene and the options alone (the seed seeds
# only the sensor noise). The calibration procedure builds the same stations again (the screen
# and the board at 0 mm for the radiometry; every calibration in one process), and one scene
# is run on several calibrations: the last few are kept, keyed by their content, and every
# caller gets a renderer of its own (its own noise generator) on the shared read-only transport.
KEPT_RENDERERS = 4
_KEPT: OrderedDict[bytes, SceneRenderer] = OrderedDict()
