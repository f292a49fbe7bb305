"""The calibration procedure's stations on the simulated bench.

``engine.calib.procedure.calibrate`` asks ``devices_at(surface, depth_mm)`` for the ports with
the diffuse screen or the checker board moved to a depth; on hardware the operator moves them,
here a new simulated bench is built with the moved scene. It lives beside the simulated
devices, so the calibration procedure imports nothing of the simulator.
"""

from __future__ import annotations

import copy

from engine.calib.procedure import SURFACES
from engine.devices.simulated import SimulatedBench
from engine.errors import SacError
from engine.rigs.build import build_rig
from engine.rigs.schema import RigSpec, load_rig, rig_from_dict
from engine.sim.renderer import SimOptions
from engine.sim.load import make_renderer
from engine.sim.scene import load_scene_document


def simulated_stations(rig="demo", *, seed: int = 0, board_square_mm: float = 5.0, options=None):
    """``devices_at(surface, depth_mm)`` for the simulated bench: the screen or the board
    moved to ``depth_mm`` (a new bench, as an operator moves the screen). ``rig`` is a name,
    path, ``RigSpec`` or rig document (dict)."""
    spec = rig_from_dict(rig) if isinstance(rig, dict) else rig if isinstance(rig, RigSpec) else load_rig(rig)
    geometry = build_rig(spec)
    cache = {}

    def devices_at(surface: str, depth_mm: float):
        if surface not in SURFACES:
            raise SacError(f"surface={surface!r}: expected one of {', '.join(SURFACES)}")
        key = (surface, float(depth_mm))
        if key not in cache:
            doc = copy.deepcopy(load_scene_document("screen" if surface == "screen" else "target"))
            doc["objects"][0]["center_mm"][2] = float(depth_mm)
            if surface == "board":
                doc["objects"][0]["texture"]["square_mm"] = float(board_square_mm)
            renderer = make_renderer(geometry, doc, seed=seed, options=options or SimOptions())
            sim = SimulatedBench(renderer=renderer)
            sim.camera.open()
            cache.clear()  # one station at a time, as on the bench
            cache[key] = sim
        sim = cache[key]
        return sim.projector, sim.camera

    devices_at.geometry = geometry  # for comparisons in tests only, never read by the procedure
    return devices_at
