"""Scene files (``resources/scenes/*.json``): objects placed relative to the focal plane.

Positions are ``center_mm = [col_mm, row_mm, depth_mm]`` in the focal-plane frame of the rig:
``col``/``row`` along the reference grid's axes from the focal point, ``depth`` towards the
devices (positive = in front of the focal plane). The same scene therefore fits any rig.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.geometry.reference_plane import ReferencePlane
from engine.resources import resource_path
from engine.storage.fields import Fields, load_json
from engine.storage.limits import MAX_LENGTH_MM
from engine.sim.objects import Plane, Sphere
from engine.sim.textures import make_texture

SCENE_SCHEMA = "sac-scene"
SCENE_SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Medium:
    """Homogeneous participating medium filling a box (a tank) in the focal-plane frame.

    Attributes
    ----------
    sigma_s_per_mm, sigma_a_per_mm : scattering and absorption coefficients.
    g : Henyey-Greenstein asymmetry of the phase function.
    depth_range_mm : (back, front) depths of the tank walls (front nearer the devices).
    half_width_mm : lateral half-size of the tank.
    multiple_scattering : strength of the multiple-scattering glow approximation (0 = off).
    """

    sigma_s_per_mm: float
    sigma_a_per_mm: float
    g: float
    depth_range_mm: tuple[float, float]
    half_width_mm: float
    multiple_scattering: float = 1.0

    @property
    def sigma_t_per_mm(self) -> float:
        return self.sigma_s_per_mm + self.sigma_a_per_mm


@dataclass
class Scene:
    name: str
    description: str
    objects: list
    medium: Medium | None
    target: str | None
    spec: dict = field(default_factory=dict)

    def object_named(self, name: str):
        for obj in self.objects:
            if obj.name == name:
                return obj
        raise SacError(f"scene {self.name!r} has no object named {name!r}")


MAX_OBJECT_MM = 10_000.0  # 10 m: a bench scene object (its texture is drawn at texel_mm)


def load_scene_document(name_or_path: str | Path) -> dict:
    path = resource_path("scenes", name_or_path)
    data = load_json(path, what="scene")
    data.setdefault("_origin", path.name)
    return data


def _rotation(tilt_deg):
    yaw, pitch = np.deg2rad(tilt_deg)
    r_yaw = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    r_pitch = np.array([[1, 0, 0], [0, np.cos(pitch), -np.sin(pitch)], [0, np.sin(pitch), np.cos(pitch)]])
    return r_pitch @ r_yaw


def build_scene(data: dict, reference: ReferencePlane, *, texel_mm: float) -> Scene:
    """Validate a scene document and place its objects around ``reference``'s focal point."""
    origin = data.get("_origin", "scene")
    top = Fields({k: v for k, v in data.items() if k != "_origin"}, "",
                 known={"schema", "schema_version", "name", "description", "objects", "medium", "target"})
    if top.raw("schema", None) != SCENE_SCHEMA:
        raise SacError(f"{origin}: field 'schema' must be '{SCENE_SCHEMA}'")
    version = top.integer("schema_version")
    if version != SCENE_SCHEMA_VERSION:
        raise SacError(f"{origin}: schema_version {version} is not supported (expected {SCENE_SCHEMA_VERSION})")
    # Focal-plane frame: columns 0, rows 1, depth 2 (towards the devices = -normal).
    frame = np.column_stack([reference.col_axis, reference.row_axis, -reference.normal])
    objects = []
    for item in top.items("objects", low=1, high=256):
        kind = item.string("type", choices=("plane", "sphere"))
        name = item.string("name")
        centre_local = np.array(item.vector("center_mm", 3, low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM))
        centre = np.asarray(reference.center_mm, float) + frame @ centre_local
        texture = item.raw("texture", {"kind": "constant", "albedo": 0.8})
        where = f"{item.prefix}.texture"
        role = item.string("role", "")
        if kind == "plane":
            size = item.vector("size_mm", 2, positive=True, high=MAX_OBJECT_MM)
            rot = frame @ _rotation(item.vector("tilt_deg", 2, (0.0, 0.0), low=-89.0, high=89.0)) @ frame.T
            albedo, alpha = make_texture(texture, size, texel_mm, where=where)
            objects.append(Plane(name, centre, rot @ reference.col_axis, rot @ reference.row_axis,
                                 size, texel_mm, albedo, alpha, role))
        else:
            radius = item.number("radius_mm", positive=True, high=MAX_OBJECT_MM / 2)
            circumference = 2 * np.pi * radius
            albedo, alpha = make_texture(texture, (circumference / 2, circumference), texel_mm,
                                         where=where)
            objects.append(Sphere(name, centre, radius, -reference.normal, reference.col_axis,
                                  texel_mm, albedo, alpha, role))
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        raise SacError(f"{origin}: object names must be unique, got {names}")
    medium = None
    if top.raw("medium", None) is not None:
        m = top.sub("medium", known={"sigma_s_per_mm", "sigma_a_per_mm", "g", "depth_range_mm",
                                     "half_width_mm", "multiple_scattering"})
        back, front = m.vector("depth_range_mm", 2, low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM)
        if front <= back:
            raise SacError(f"{origin}: field 'medium.depth_range_mm' must be [back, front] with front > back")
        medium = Medium(m.number("sigma_s_per_mm", low=0.0, high=100.0),
                        m.number("sigma_a_per_mm", 0.0, low=0.0, high=100.0),
                        m.number("g", 0.0, low=-0.99, high=0.99), (back, front),
                        m.number("half_width_mm", positive=True, high=MAX_OBJECT_MM),
                        m.number("multiple_scattering", 1.0, low=0.0, high=100.0))
    target = top.raw("target", None)
    if target is not None and target not in names:
        raise SacError(f"{origin}: field 'target' names {target!r}, which is not an object")
    return Scene(top.string("name"), top.string("description", ""), objects, medium, target, data)
