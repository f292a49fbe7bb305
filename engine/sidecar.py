"""The JSON sidecar of an output folder: what made it, and what each file holds.

Every output folder (``sac demo``, ``reconstruct``, ``sweep``, ``refocus``, ``simulate``) gets a
``made-by.json``: the program version, the command line, the parameters, the time, and per
file its size and, for TIFFs, the axes, shape, dtype, pixel size (mm on the reference plane),
z-spacing and bit depth read back from the file itself (so the sidecar cannot disagree with
the files it describes).
"""

from __future__ import annotations

import datetime as dt
import platform
from pathlib import Path

from engine.errors import SacError
from engine.storage.atomic import write_json
from engine.tiffio import read_tiff_info

SIDECAR_NAME = "made-by.json"
SIDECAR_SCHEMA = "sac-output"
SIDECAR_VERSION = 1
TIFF_SUFFIXES = (".tif", ".tiff")


def describe_files(folder: Path) -> dict:
    """{file name: {"bytes", and for TIFFs the ``TiffInfo`` fields}} of ``folder``'s own files."""
    files = {}
    for path in sorted(Path(folder).iterdir()):
        if path.is_dir() and path.name.endswith(".ome.zarr"):  # a volume store: its total size
            files[path.name] = {"bytes": sum(p.stat().st_size for p in path.rglob("*") if p.is_file()),
                                "format": "OME-Zarr"}
            continue
        # hidden files (the folder lock, gone when the command ends) and leftovers are not outputs
        if (not path.is_file() or path.name == SIDECAR_NAME or path.name.startswith(".")
                or path.name.endswith(".tmp")):
            continue
        entry = {"bytes": path.stat().st_size}
        if path.suffix.lower() in TIFF_SUFFIXES:
            entry.update(read_tiff_info(path).to_dict())
        files[path.name] = entry
    return files


def write_sidecar(folder, *, command: str, parameters: dict) -> Path:
    """Write ``folder/made-by.json`` describing the folder's files as they are now."""
    from engine import __version__

    folder = Path(folder)
    if not folder.is_dir():
        raise SacError(f"output folder {str(folder)!r} does not exist")
    doc = {"schema": SIDECAR_SCHEMA, "schema_version": SIDECAR_VERSION,
           "made_by": {"program": "sac", "version": __version__, "command": command,
                       "python": platform.python_version(),
                       "utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")},
           "parameters": {k: _plain(v) for k, v in parameters.items()},
           "files": describe_files(folder)}
    path = folder / SIDECAR_NAME
    write_json(path, doc, indent=1, what="sidecar")
    return path


def _plain(value):
    if isinstance(value, float) and value != value or value in (float("inf"), float("-inf")):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    return str(value)
