"""Moving scenes: objects with a velocity, rendered at each trial's time, with truth per trial.

A scene object may carry ``"velocity_mm_s": [col, row, depth]`` (focal-plane frame, as its
``center_mm``). At time ``t`` it sits at ``center_mm + t * velocity_mm_s``. The simulator's
renderer precomputes its geometry (visibility, occlusion, shadows) for fixed objects, so a
moving scene is a sequence of renderers: positions are quantised to ``quantum_mm`` (default one
reference pixel) and a renderer is built once per quantised position (a few seconds each on the
demo rig), kept while the scene stays there. The truth of a trial is the truth of the renderer
that rendered it, so it is exact for what the camera saw.
"""

from __future__ import annotations

import copy

import numpy as np

from engine.errors import SacError
from engine.rigs.build import RigGeometry
from engine.sim.renderer import SceneRenderer, SimOptions
from engine.sim.load import texel_mm_for
from engine.sim.scene import build_scene
from engine.sim.truth import GroundTruth, ground_truth

MAX_SPEED_MM_S = 10_000.0


def velocities(document: dict) -> dict[str, np.ndarray]:
    """Object name -> (3,) velocity in mm/s, for the objects of ``document`` that move."""
    out = {}
    for i, item in enumerate(document.get("objects", [])):
        if isinstance(item, dict) and "velocity_mm_s" in item:
            v = item["velocity_mm_s"]
            ok = isinstance(v, list) and len(v) == 3 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) <= MAX_SPEED_MM_S
                for x in v)
            if not ok:
                raise SacError(f"scene object {i} ({item.get('name')!r}): field 'velocity_mm_s' must "
                               f"be [col, row, depth] in mm/s, each within +-{MAX_SPEED_MM_S:g}")
            out[str(item.get("name"))] = np.asarray(v, float)
    return out


def scene_at(document: dict, offsets_mm: dict[str, np.ndarray]) -> dict:
    """A static scene document with each named object moved by its offset (mm)."""
    moved = copy.deepcopy(document)
    for item in moved["objects"]:
        offset = offsets_mm.get(item.get("name"))
        item.pop("velocity_mm_s", None)
        if offset is not None:
            item["center_mm"] = [float(c) + float(d) for c, d in zip(item["center_mm"], offset)]
    return moved


class MovingSceneRenderer:
    """Renders a (possibly moving) scene at given times.

    Parameters
    ----------
    rig : the rig's true geometry; document : the scene document (with velocities).
    quantum_mm : position step (default the reference pixel); options, seed : of the renderers.
    """

    def __init__(self, rig: RigGeometry, document: dict, *, quantum_mm: float | None = None,
                 options: SimOptions = SimOptions(), seed: int = 0):
        self.rig, self.document, self.options, self.seed = rig, document, options, seed
        self.velocities = velocities(document)
        self.quantum_mm = float(rig.reference.px_mm if quantum_mm is None else quantum_mm)
        if not self.quantum_mm > 0:
            raise SacError(f"quantum_mm={quantum_mm} must be positive")
        self._key = None
        self._renderer: SceneRenderer | None = None
        self.renderers_built = 0

    @property
    def moving(self) -> bool:
        return bool(self.velocities)

    def offsets_at(self, time_s: float) -> dict[str, np.ndarray]:
        """Quantised offset (mm) of every moving object at ``time_s``."""
        q = self.quantum_mm
        return {name: np.round(v * float(time_s) / q) * q for name, v in self.velocities.items()}

    def renderer_at(self, time_s: float) -> SceneRenderer:
        offsets = self.offsets_at(time_s)
        key = tuple(tuple(np.round(o / self.quantum_mm).astype(int)) for o in offsets.values())
        if self._renderer is None or key != self._key:
            scene = build_scene(scene_at(self.document, offsets), self.rig.reference,
                                texel_mm=texel_mm_for(self.rig))
            self._renderer = SceneRenderer(self.rig, scene, seed=self.seed, options=self.options)
            self._key = key
            self.renderers_built += 1
        return self._renderer

    def render(self, frame: np.ndarray, *, time_s: float, noise_key: int | None = None) -> np.ndarray:
        """The camera frame for projector ``frame`` with the scene as it is at ``time_s``."""
        return self.renderer_at(time_s).render(frame, noise_key=noise_key)

    def truth_at(self, time_s: float, **kwargs) -> GroundTruth:
        """Ground truth (``engine.sim.truth.ground_truth``) of the scene at ``time_s``."""
        return ground_truth(self.renderer_at(time_s), **kwargs)
