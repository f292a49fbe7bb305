"""The rig's design as the calibration procedure knows it before measuring anything
(``engine.calib.procedure``): frame formats, mirrors, the reference grid, the frame-id card."""

from __future__ import annotations

from dataclasses import dataclass

from engine.base.frames import FrameFormat
from engine.errors import SacError


@dataclass(frozen=True)
class Layout:
    """What the rig's design says before anything is measured.

    Attributes
    ----------
    rig_name : the rig file's name (the calibration belongs to it).
    views : number of mirrors (virtual projector / camera pairs).
    projector_format, camera_format : physical frame formats.
    ref_shape_rc, ref_px_mm : the reference grid the rig file asks for.
    frame_id : ``{"projector_rc", "camera_rc", "bits"}`` of the frame-id card.
    mirrored : every view is seen through one reflection (det < 0 to the reference).
    """

    rig_name: str
    views: int
    projector_format: FrameFormat
    camera_format: FrameFormat
    ref_shape_rc: tuple[int, int]
    ref_px_mm: float
    frame_id: dict
    mirrored: bool = True
    projector_regions: tuple = ()  # the design's, where a plan made ahead puts its Gray codes


def layout_of_rig(rig) -> Layout:
    """The :class:`Layout` of a rig name, path, or ``RigSpec`` (design fields only)."""
    from engine.rigs.build import build_rig
    from engine.rigs.schema import RigSpec, load_rig

    spec = rig if isinstance(rig, RigSpec) else load_rig(rig)
    if spec.kind != "mirror-array":
        raise SacError(f"rig {spec.name!r}: the calibration procedure handles mirror-array rigs "
                       f"with a coaxial camera; kind {spec.kind!r} is not supported yet")
    design = build_rig(spec)  # formats and the card's rectangles follow from the design
    if not design.frame_id:
        raise SacError(f"rig {spec.name!r} has no frame-id card (frame_id_bits, border_px >= 4): "
                       f"the coaxial map is measured on it")
    return Layout(spec.name, len(design.projectors), design.projector_format,
                  design.camera_format, tuple(spec.ref_shape_rc), float(spec.ref_px_mm),
                  dict(design.frame_id), True,
                  tuple(tuple(int(v) for v in p.region_rc) for p in design.projectors))
