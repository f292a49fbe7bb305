"""``sac rigs`` and ``sac scenes``: list what ships in ``resources/``."""

from __future__ import annotations

from engine.cli.explain import add_command
from engine.resources import resource_names
from engine.rigs.schema import load_rig
from engine.sim.scene import load_scene_document


def _rigs(args) -> int:
    names = resource_names("rigs")
    width = max(map(len, names))
    for name in names:
        spec = load_rig(name)
        p, c = spec.projector, spec.camera
        print(f"{name:{width}s} {spec.kind:13s} projector {p.size_rc[1]}x{p.size_rc[0]} {p.dtype}, "
              f"camera {c.size_rc[1]}x{c.size_rc[0]} {c.bit_depth}-bit: {spec.description}")
    return 0


def _scenes(args) -> int:
    names = resource_names("scenes")
    width = max(map(len, names))
    for name in names:
        doc = load_scene_document(name)
        print(f"{name:{width}s} {doc.get('description', '')}")
    return 0


def register(subparsers) -> None:
    add_command(subparsers, "rigs", summary="list the shipped rigs (give one to --rig by name)",
                example="sac rigs").set_defaults(func=_rigs)
    add_command(subparsers, "scenes", summary="list the shipped scenes of the simulated bench",
                example="sac scenes").set_defaults(func=_scenes)
