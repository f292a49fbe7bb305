"""The calibration file: JSON, versioned, written atomically, validated on load.

Never pickle: the file is plain JSON (``Calibration.to_dict``) that a person can read and
diff. It is written to a temporary file beside the target, flushed to disk and moved into
place with ``os.replace``, so a crash leaves either the old file or the new one. Loading
checks the schema, the rig it belongs to and that the geometry is usable, and refuses with
one line otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.calib.radiometric import Response
from engine.calib.structure import SCHEMA_VERSION, Calibration
from engine.errors import SacError
from engine.storage.atomic import write_json
from engine.storage.json_reader import check_version, read_json

# Older schema versions that can be upgraded: version -> function(dict) -> dict of the next
# version. There is none yet (version 1 is the first); a future change of the format adds
# its upgrade here rather than refusing the files already on disk.
MIGRATIONS: dict = {}


def save_calibration(path, calibration: Calibration) -> Path:
    """Write ``calibration`` as JSON to ``path`` atomically; returns the path."""
    path = Path(path)
    if not path.parent.is_dir():
        raise SacError(f"cannot save the calibration: folder {path.parent} does not exist")
    write_json(path, calibration.to_dict(), what="calibration")
    return path


def validate_calibration(calibration: Calibration, *, source: str = "calibration") -> None:
    """Refuse a calibration whose geometry or radiometry cannot be used."""
    c = calibration
    if not c.projectors:
        raise SacError(f"{source}: has no projectors")
    if not (c.focal_distance_mm > 0 and c.ref_px_mm > 0):
        raise SacError(f"{source}: focal_distance_mm and ref_px_mm must be positive")
    if min(c.ref_shape_rc) < 1:
        raise SacError(f"{source}: ref_shape_rc {c.ref_shape_rc} must be positive")
    for kind, devices, fmt in (("projector", c.projectors, c.projector_format),
                               ("camera", c.cameras, c.camera_format)):
        if fmt.dtype not in ("uint8", "uint16"):
            raise SacError(f"{source}: {kind}_format dtype {fmt.dtype!r} must be uint8 or uint16")
        for d in devices:
            if not 0 <= d.physical_index < fmt.count:
                raise SacError(f"{source}: {kind} {d.name!r} physical_index {d.physical_index} "
                               f"outside 0..{fmt.count - 1}")
            r0, c0, h, w = d.region_rc
            if h < 1 or w < 1 or r0 < 0 or c0 < 0 or r0 + h > fmt.shape_rc[0] or c0 + w > fmt.shape_rc[1]:
                raise SacError(f"{source}: {kind} {d.name!r} region_rc {d.region_rc} is not inside "
                               f"its {fmt.shape_rc[0]}x{fmt.shape_rc[1]} frame")
            H = np.asarray(d.frame_from_ref, float)
            if abs(np.linalg.det(H / np.abs(H).max())) < 1e-12:
                raise SacError(f"{source}: {kind} {d.name!r} frame_from_ref is singular")
            if np.asarray(d.aperture_ref_px).shape != (2,):
                raise SacError(f"{source}: {kind} {d.name!r} aperture_ref_px must be (col, row)")
    for key in ("camera", "projector"):
        entry = c.radiometry.get(key)
        if entry is None:
            continue
        for resp in entry if isinstance(entry, list) else [entry]:
            Response.from_json(resp)


def load_calibration(path, *, rig_name: str | None = None) -> Calibration:
    """Read and validate a calibration file.

    Parameters
    ----------
    path : the JSON file.
    rig_name : if given, the calibration must belong to this rig.
    """
    path = Path(path)
    source = f"calibration file {str(path)!r}"
    data = read_json(path, what="calibration")
    if data.get("schema") != "sac-calibration":
        raise SacError(f"{source}: not a sac calibration file (field 'schema' must be 'sac-calibration')")
    data = check_version(data, schema="sac-calibration", version=SCHEMA_VERSION, source=source,
                         migrations=MIGRATIONS, advice="recalibrate")
    try:
        calibration = Calibration.from_dict(data)
    except SacError as exc:
        raise SacError(f"{source}: {exc}") from None
    if rig_name is not None and calibration.rig_name != rig_name:
        raise SacError(f"{path}: this calibration is for rig {calibration.rig_name!r}, not "
                       f"{rig_name!r}; calibrate rig {rig_name!r} or pick its file")
    validate_calibration(calibration, source=str(path))
    return calibration
