"""The simulated bench as a live source: the scene (moving or not) at each trial's time."""

from __future__ import annotations

from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.renderer import SimOptions
from engine.sim.motion import MovingSceneRenderer
from engine.sim.scene import load_scene_document
from engine.sim.truth import calibration_from_truth


class SimulatedLiveSource:
    """``capture(projector_frame, trial=, time_s=)`` renders the rig's camera frames.

    The noise of trial t depends only on (seed, t); ``renderer`` is the :class:`MovingSceneRenderer`
    (its ``truth_at(time_s)`` is the ground truth of what a trial saw).
    """

    def __init__(self, rig: str = "demo", scene: str = "soldier", *, seed: int = 0,
                 options: SimOptions = SimOptions(), quantum_mm: float | None = None):
        geometry = build_rig(load_rig(rig))
        self.renderer = MovingSceneRenderer(geometry, load_scene_document(scene), seed=seed, options=options,
                                 quantum_mm=quantum_mm)
        self.calibration = calibration_from_truth(geometry)

    def __call__(self, projector_frame, *, trial: int, time_s: float):
        return self.renderer.render(projector_frame, time_s=time_s, noise_key=trial)
