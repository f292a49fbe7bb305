"""Build a simulated bench from shipped (or user) rig and scene names."""

from __future__ import annotations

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
    return SceneRenderer(geometry, built, seed=seed, options=options)
