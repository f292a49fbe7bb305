import numpy as np
import pytest

from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig
from engine.sim.renderer import SimOptions
from engine.sim.load import make_renderer


def scene_doc(*objects, medium=None, target=None):
    doc = {"schema": "sac-scene", "schema_version": 1, "name": "test", "objects": list(objects)}
    if medium is not None:
        doc["medium"] = medium
    if target is not None:
        doc["target"] = target
    return doc


def screen(depth_mm=0.0, albedo=0.85, size=130):
    return {"type": "plane", "name": f"screen{depth_mm}", "center_mm": [0, 0, depth_mm],
            "size_mm": [size, size], "texture": {"kind": "constant", "albedo": albedo}}


@pytest.fixture(scope="session")
def demo_rig_geometry():
    """The demo rig's true geometry (``build_rig``'s RigGeometry; no scene, no devices)."""
    return build_rig(load_rig("demo"))


@pytest.fixture(scope="session")
def ideal_screen_renderer(demo_rig_geometry):
    return make_renderer(demo_rig_geometry, scene_doc(screen()), options=SimOptions.idealised())


def region_only_frame(rig, k, value=255):
    fmt = rig.projector_format
    frame = np.zeros(fmt.array_shape, fmt.dtype)
    row0, col0, rows, cols = rig.projectors[k].region_rc
    frame[rig.projectors[k].physical_index, row0:row0 + rows, col0:col0 + cols] = value
    return frame


def flood(rig):
    fmt = rig.projector_format
    return np.full(fmt.array_shape, fmt.max_value, fmt.dtype)
