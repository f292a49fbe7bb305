"""Rig files: a versioned JSON schema (documented in ``docs/rigs.md``), validated on load.

Two kinds of rig:

- ``mirror-array``: one physical projector and one physical camera made coaxial by a
  beamsplitter, in front of a grid of planar mirrors; every virtual device is the reflection
  of the physical one in a mirror and owns a rectangular region of the physical frame.
- ``device-array``: a grid of separate projectors and a grid of separate cameras on a plane
  parallel to the focal plane, each verged on the focal point; optionally coaxial (camera i at
  projector i's centre through a beamsplitter).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from engine.errors import SacError
from engine.resources import resource_path
from engine.storage.fields import Fields, load_json
from engine.storage.limits import MAX_LENGTH_MM, MAX_SIDE_PX, check_image_shape

RIG_SCHEMA = "sac-rig"
RIG_SCHEMA_VERSION = 1


@dataclass(frozen=True)
class ProjectorSpec:
    """One physical projector (or each projector of an array).

    Light leaving a pixel of value ``v`` (0..max) is
    ``power * (black_level + (1 - black_level) * (v / max) ** gamma)``; ``power`` is the
    irradiance one virtual projector delivers on the focal plane at full white (arbitrary
    radiometric units, before the camera's conversion to electrons).
    """

    size_rc: tuple[int, int]
    fov_deg: float
    dtype: str = "uint8"
    gamma: float = 1.0
    black_level: float = 0.0
    power: float = 1.0
    defocus_px_per_mm: float = 0.0
    base_blur_px: float = 0.0
    crosstalk: float = 0.0
    crosstalk_px: int = 3


@dataclass(frozen=True)
class CameraSpec:
    """One physical camera and its sensor.

    ``electrons_per_s`` is the rate of photo-electrons a white diffuse surface lit with unit
    irradiance produces in one pixel; exposure, full well, noise, black level and bit depth
    follow the usual sensor model (see ``docs/simulator.md``).
    """

    size_rc: tuple[int, int]
    fov_deg: float
    bit_depth: int = 12
    full_well_e: float = 20000.0
    read_noise_e: float = 4.0
    black_level_dn: float = 64.0
    exposure_s: float = 0.05
    electrons_per_s: float = 4.0e5
    response: str = "linear"
    response_gamma: float = 1.0
    bayer: bool = False
    vignetting: float = 0.0
    blur_px: float = 0.0
    shot_noise: bool = True


@dataclass(frozen=True)
class MirrorArraySpec:
    grid_rc: tuple[int, int]
    gap_px: int
    border_px: int
    mirror_distance_mm: float
    focal_distance_mm: float
    return_angle_deg: float
    reflectivity: float = 0.92
    # None: virtual centres on a plane parallel to the focal plane; a radius: on the sphere of
    # that radius through the central one, curving towards the focal point (orthotomic-like)
    aperture_radius_mm: float | None = None


@dataclass(frozen=True)
class DeviceArraySpec:
    projector_grid_rc: tuple[int, int]
    camera_grid_rc: tuple[int, int]
    pitch_mm: float
    camera_offset_mm: tuple[float, float]
    coaxial: bool
    focal_distance_mm: float


@dataclass(frozen=True)
class RigSpec:
    name: str
    description: str
    kind: str
    projector: ProjectorSpec
    camera: CameraSpec
    ref_shape_rc: tuple[int, int]
    ref_px_mm: float
    mirror_array: MirrorArraySpec | None
    device_array: DeviceArraySpec | None
    frame_id_bits: int
    source: dict


_PROJECTOR_FIELDS = {"size_rc", "fov_deg", "dtype", "gamma", "black_level", "power",
                     "defocus_px_per_mm", "base_blur_px", "crosstalk", "crosstalk_px"}
_CAMERA_FIELDS = {"size_rc", "fov_deg", "bit_depth", "full_well_e", "read_noise_e",
                  "black_level_dn", "exposure_s", "electrons_per_s", "response",
                  "response_gamma", "bayer", "vignetting", "blur_px", "shot_noise"}


def _projector(f: Fields) -> ProjectorSpec:
    return ProjectorSpec(
        size_rc=f.vector("size_rc", 2, integer=True, positive=True, high=MAX_SIDE_PX),
        fov_deg=f.number("fov_deg", low=1.0, high=120.0),
        dtype=f.string("dtype", "uint8", choices=("uint8", "uint16")),
        gamma=f.number("gamma", 1.0, low=0.2, high=5.0),
        black_level=f.number("black_level", 0.0, low=0.0, high=0.5),
        power=f.number("power", 1.0, positive=True, high=1e6),
        defocus_px_per_mm=f.number("defocus_px_per_mm", 0.0, low=0.0, high=10.0),
        base_blur_px=f.number("base_blur_px", 0.0, low=0.0, high=100.0),
        crosstalk=f.number("crosstalk", 0.0, low=0.0, high=0.5),
        crosstalk_px=f.integer("crosstalk_px", 3, low=0, high=64))


def _camera(f: Fields) -> CameraSpec:
    return CameraSpec(
        size_rc=f.vector("size_rc", 2, integer=True, positive=True, high=MAX_SIDE_PX),
        fov_deg=f.number("fov_deg", low=1.0, high=120.0),
        bit_depth=f.integer("bit_depth", 12, low=8, high=16),
        full_well_e=f.number("full_well_e", 20000.0, positive=True, high=1e8),
        read_noise_e=f.number("read_noise_e", 4.0, low=0.0, high=1e5),
        black_level_dn=f.number("black_level_dn", 64.0, low=0.0, high=65535.0),
        exposure_s=f.number("exposure_s", 0.05, positive=True, high=3600.0),
        electrons_per_s=f.number("electrons_per_s", 4.0e5, positive=True, high=1e12),
        response=f.string("response", "linear", choices=("linear", "gamma")),
        response_gamma=f.number("response_gamma", 1.0, low=0.2, high=5.0),
        bayer=f.boolean("bayer", False),
        vignetting=f.number("vignetting", 0.0, low=0.0, high=1.0),
        blur_px=f.number("blur_px", 0.0, low=0.0, high=100.0),
        shot_noise=f.boolean("shot_noise", True))


def rig_from_dict(data: dict, *, origin: str = "rig") -> RigSpec:
    """Validate a rig document and build its ``RigSpec`` (raises ``SacError`` naming the field)."""
    top = Fields(data, "", known={"schema", "schema_version", "name", "description", "kind",
                                  "projector", "camera", "reference", "mirror_array",
                                  "device_array", "frame_id_bits", "source"})
    if top.raw("schema", None) != RIG_SCHEMA:
        raise SacError(f"{origin}: field 'schema' must be '{RIG_SCHEMA}'")
    version = top.integer("schema_version")
    if version != RIG_SCHEMA_VERSION:
        raise SacError(f"{origin}: schema_version {version} is not supported (expected {RIG_SCHEMA_VERSION})")
    kind = top.string("kind", choices=("mirror-array", "device-array"))
    ref = top.sub("reference", known={"shape_rc", "px_mm"})
    mirror = device = None
    if kind == "mirror-array":
        m = top.sub("mirror_array", known={"grid_rc", "gap_px", "border_px", "mirror_distance_mm",
                                           "focal_distance_mm", "return_angle_deg", "reflectivity",
                                           "aperture_radius_mm"})
        mirror = MirrorArraySpec(
            grid_rc=m.vector("grid_rc", 2, integer=True, positive=True, high=64),
            gap_px=m.integer("gap_px", 4, low=0, high=MAX_SIDE_PX),
            border_px=m.integer("border_px", 0, low=0, high=MAX_SIDE_PX),
            mirror_distance_mm=m.number("mirror_distance_mm", positive=True, high=MAX_LENGTH_MM),
            focal_distance_mm=m.number("focal_distance_mm", positive=True, high=MAX_LENGTH_MM),
            return_angle_deg=m.number("return_angle_deg", low=0.0, high=80.0),
            reflectivity=m.number("reflectivity", 0.92, low=0.01, high=1.0),
            aperture_radius_mm=(None if m.raw("aperture_radius_mm", None) is None
                                else m.number("aperture_radius_mm", positive=True, high=MAX_LENGTH_MM)))
        if mirror.focal_distance_mm <= mirror.mirror_distance_mm:
            raise SacError(f"{origin}: field 'mirror_array.focal_distance_mm' must exceed mirror_distance_mm")
    else:
        d = top.sub("device_array", known={"projector_grid_rc", "camera_grid_rc", "pitch_mm",
                                           "camera_offset_mm", "coaxial", "focal_distance_mm"})
        device = DeviceArraySpec(
            projector_grid_rc=d.vector("projector_grid_rc", 2, integer=True, positive=True, high=64),
            camera_grid_rc=d.vector("camera_grid_rc", 2, integer=True, positive=True, high=64),
            pitch_mm=d.number("pitch_mm", positive=True, high=MAX_LENGTH_MM),
            camera_offset_mm=d.vector("camera_offset_mm", 2, (0.0, 0.0), low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM),
            coaxial=d.boolean("coaxial", False),
            focal_distance_mm=d.number("focal_distance_mm", positive=True, high=MAX_LENGTH_MM))
        if device.coaxial and device.projector_grid_rc != device.camera_grid_rc:
            raise SacError(f"{origin}: a coaxial device array needs camera_grid_rc equal to projector_grid_rc")
    spec = RigSpec(
        name=top.string("name"), description=top.string("description", ""), kind=kind,
        projector=_projector(top.sub("projector", known=_PROJECTOR_FIELDS)),
        camera=_camera(top.sub("camera", known=_CAMERA_FIELDS)),
        ref_shape_rc=ref.vector("shape_rc", 2, integer=True, positive=True, high=MAX_SIDE_PX),
        ref_px_mm=ref.number("px_mm", positive=True, high=100.0),
        mirror_array=mirror, device_array=device,
        frame_id_bits=top.integer("frame_id_bits", 0, low=0, high=24),
        source=dict(top.sub("source", default={}).data))
    check_image_shape(spec.projector.size_rc, name=f"{origin}: projector.size_rc")
    check_image_shape(spec.camera.size_rc, name=f"{origin}: camera.size_rc")
    check_image_shape(spec.ref_shape_rc, name=f"{origin}: reference.shape_rc")
    return spec


def load_rig(name_or_path: str | Path) -> RigSpec:
    """Load a shipped rig by name (``paper``, ``demo``, ``array``...) or a rig JSON file."""
    path = resource_path("rigs", name_or_path)
    return rig_from_dict(load_json(path, what="rig"), origin=str(path.name))


def load_rig_document(name_or_path: str | Path) -> dict:
    """The raw JSON of a rig, for snapshots in sessions."""
    return load_json(resource_path("rigs", name_or_path), what="rig")
