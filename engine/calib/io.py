"""The calibration file: JSON, versioned, written atomically, validated on load.

Never pickle: the file is plain JSON (``Calibration.to_dict``) that a person can read and
diff. It is written to a temporary file beside the target, flushed to disk and moved into
place with ``os.replace``, so a crash leaves either the old file or the new one. Loading
checks the schema, the rig it belongs to and that the geometry is usable, and refuses with
one line otherwise.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from engine.calib.radiometric import Response
from engine.calib.structure import SCHEMA_VERSION, Calibration
from engine.errors import SacError

# Older schema versions that can be upgraded: version -> function(dict) -> dict of the next
# version. There is none yet (version 1 is the first); a future change of the format adds
# its upgrade here rather than refusing the files already on disk.
MIGRATIONS: dict = {}


def save_calibration(path, calibration: Calibration) -> Path:
    """Write ``calibration`` as JSON to ``path`` atomically; returns the path."""
    path = Path(path)
    try:
        text = json.dumps(calibration.to_dict(), indent=1, allow_nan=False)
    except ValueError:
        raise SacError("calibration has non-finite numbers (NaN or inf); refusing to save it") from None
    except TypeError as exc:
        raise SacError(f"calibration holds something that is not JSON ({exc}); errors and "
                       f"radiometry must be plain numbers, strings, lists and dicts") from None
    if not path.parent.is_dir():
        raise SacError(f"cannot save the calibration: folder {path.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _migrate(data: dict, path: Path) -> dict:
    version = data.get("schema_version")
    if not isinstance(version, int):
        raise SacError(f"{path}: field 'schema_version' must be an integer, got {version!r}")
    if version > SCHEMA_VERSION:
        raise SacError(f"{path}: calibration schema_version {version} is newer than this sac "
                       f"understands ({SCHEMA_VERSION}); update sac or recalibrate")
    while version < SCHEMA_VERSION:
        if version not in MIGRATIONS:
            raise SacError(f"{path}: calibration schema_version {version} is older than "
                           f"{SCHEMA_VERSION} and cannot be migrated; recalibrate")
        data = MIGRATIONS[version](dict(data))
        version = data["schema_version"]
    return data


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
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SacError(f"calibration file not found: {path}") from None
    except OSError as exc:
        raise SacError(f"cannot read calibration file {path}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SacError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(data, dict) or data.get("schema") != "sac-calibration":
        raise SacError(f"{path}: not a sac calibration file (field 'schema' must be 'sac-calibration')")
    calibration = Calibration.from_dict(_migrate(data, path))
    if rig_name is not None and calibration.rig_name != rig_name:
        raise SacError(f"{path}: this calibration is for rig {calibration.rig_name!r}, not "
                       f"{rig_name!r}; calibrate rig {rig_name!r} or pick its file")
    validate_calibration(calibration, source=str(path))
    return calibration
