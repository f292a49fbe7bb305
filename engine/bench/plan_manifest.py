"""A calibration plan's ``manifest.json`` read back: every field typed and bounded, every
capture a file inside the plan folder, before ``sac calibrate --from`` computes anything.

The manifest comes back from the operator's disk after a day of captures with other software:
it may have been edited by hand, cut short by a copy, or sit in a folder whose ``frames/`` is a
link to another disk. Each field goes through ``engine.storage`` (``read_versioned``,
``Fields``, the limits) and names itself on refusal; every capture path goes through
``engine.storage.paths.inside`` (absolute names, ``..``, links out refused), as a session's
frames do.
"""

from __future__ import annotations

import re
from pathlib import Path

from engine.errors import SacError
from engine.storage.fields import Fields
from engine.storage.limits import MAX_LENGTH_MM, check_image_shape
from engine.storage.paths import inside, regular_file

SCHEMA, VERSION = "sac-calibration-plan", 1
PROJECTOR_DIR, FRAMES_DIR, MANIFEST = "projector", "frames", "manifest.json"
# TIFF/PNG as stored; camera RAW (engine.devices.raw_linear.RAW_SUFFIXES) is accepted too
CAPTURE_SUFFIXES = (".tiff", ".tif", ".png")
MAX_FRAMES = 100_000   # a plan of 16 depths has ~1000; the ids and names are 6 digits
MAX_GROUPS = 1000
FRAME_NAME = re.compile(r"[0-9A-Za-z_-]{1,64}")
SURFACES = ("screen", "board")
KNOWN = {"schema", "schema_version", "rig", "rig_document", "options", "camera",
         "save_captures_as", "frames", "groups", "board", "projector", "checklist"}


def _frame(entry: Fields) -> dict:
    name = entry.string("name")
    if not FRAME_NAME.fullmatch(name):
        raise SacError(f"field '{entry.prefix}.name' must be a plain file name (letters, digits, "
                       f"'_', '-'), got {name!r}")
    return {"name": name, "frame_id": entry.integer("frame_id", low=0, high=2**31 - 1),
            "crc32": entry.integer("crc32", low=0, high=2**32 - 1),
            "exposure_factor": entry.number("exposure_factor", positive=True, high=1e6)}


def _group(group: Fields) -> dict:
    frames = [_frame(f) for f in group.items("frames", low=1, high=MAX_FRAMES,
                                             known={"name", "frame_id", "crc32", "exposure_factor"})]
    return {"surface": group.string("surface", choices=SURFACES),
            "depth_mm": group.number("depth_mm", low=0.0, high=MAX_LENGTH_MM),
            "instruction": group.string("instruction"), "frames": frames}


def check_calibration_plan(data: dict, *, source: str) -> dict:
    """The manifest ``data`` with every field checked (see the module docstring)."""
    from engine.calib.procedure import check_depths

    try:
        f = Fields(data, "", known=KNOWN)
        options = f.sub("options", known={"depths_mm", "board_square_mm", "radiometry"})
        depths = options.raw("depths_mm")
        if not isinstance(depths, list):
            raise SacError("field 'options.depths_mm' must be a list of numbers")
        camera = f.sub("camera", known={"base_exposure_s", "format", "dtype"})
        fmt = camera.raw("format")
        if (not isinstance(fmt, list) or len(fmt) not in (3, 4)
                or any(isinstance(v, bool) or not isinstance(v, int) or v < 1 for v in fmt)):
            raise SacError(f"field 'camera.format' must be a list of 3 or 4 positive integers "
                           f"(count, rows, cols[, channels]), got {fmt!r}")
        check_image_shape(fmt[1:3], name="field 'camera.format'", count=fmt[0])
        groups = [_group(g) for g in f.items("groups", low=1, high=MAX_GROUPS,
                                             known={"surface", "depth_mm", "instruction", "frames"})]
        checked = {
            "rig": f.string("rig"),
            "rig_document": f.sub("rig_document").data,
            "options": {"depths_mm": check_depths(depths, name="field 'options.depths_mm'"),
                        "board_square_mm": options.number("board_square_mm", positive=True,
                                                          high=1000.0),
                        "radiometry": options.boolean("radiometry")},
            "camera": {"base_exposure_s": camera.number("base_exposure_s", positive=True,
                                                        high=3600.0),
                       "format": list(fmt), "dtype": camera.string(
                           "dtype", choices=("uint8", "uint16", "float32"))},
            "frames": f.integer("frames", low=1, high=MAX_FRAMES),
            "groups": groups,
        }
    except SacError as exc:
        raise SacError(f"{source}: {exc}") from None
    counted = sum(len(g["frames"]) for g in groups)
    if counted != checked["frames"]:
        raise SacError(f"{source}: field 'frames' says {checked['frames']} but the groups hold "
                       f"{counted}")
    names = [fr["name"] for g in groups for fr in g["frames"]]
    if len(set(names)) != len(names):
        raise SacError(f"{source}: a frame name appears twice in 'groups'")
    return {**data, **checked}


def read_calibration_plan(folder) -> dict:
    """The checked manifest of the plan folder ``folder`` (a manifest that is a link to a file
    elsewhere is refused: it is not this plan's)."""
    from engine.storage.json_reader import read_versioned

    folder = Path(folder)
    if not folder.is_dir():
        raise SacError(f"plan folder {str(folder)!r} does not exist or is not a folder")
    path = inside(folder, MANIFEST, what="calibration plan", folder="the plan folder")
    data = read_versioned(path, what="calibration plan", schema=SCHEMA, version=VERSION)
    return check_calibration_plan(data, source=f"calibration plan {str(path)!r}")


def capture_path(folder, name: str) -> Path | None:
    """The capture saved for frame ``name`` (TIFF/PNG first, else camera RAW), or None; a
    capture that is a link out of the plan folder, a folder or a FIFO is a ``SacError``."""
    from engine.devices.raw_linear import is_raw_path

    folder = Path(folder)
    frames = inside(folder, FRAMES_DIR, what="calibration plan", folder="the plan folder")
    found = [frames / f"{name}{suffix}" for suffix in CAPTURE_SUFFIXES]
    found = [p for p in found if p.exists() or p.is_symlink()]
    if not found and frames.is_dir():
        found = sorted(p for p in frames.glob(f"{name}.*") if is_raw_path(p))
    if not found:
        return None
    path = inside(folder, f"{FRAMES_DIR}/{found[0].name}", what=f"capture of frame {name}",
                  folder="the plan folder")
    return regular_file(path, what=f"capture of frame {name}")
