"""The session manifest: what was acquired, with what rig, calibration and plan.

``manifest.json`` is written once when the session opens (temporary file, then
``os.replace``) and rewritten the same way when the last frame is in, to add
``completed_utc``. Readers refuse unknown fields and newer schema versions rather than guess.
See ``docs/session-format.md``.
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

from engine.base.plan import Plan
from engine.calib.structure import Calibration
from engine.errors import SacError
from engine.storage.paths import inside, regular_file  # noqa: F401 (re-exported)
from engine.storage import atomic
from engine.storage.json_reader import read_json

SESSION_SCHEMA = "sac-session"
SESSION_VERSION = 1
MANIFEST_NAME = "manifest.json"
JOURNAL_NAME = "journal.jsonl"
FRAMES_DIR = "frames"
PROJECTOR_DIR = "projector"

REQUIRED = ("schema", "schema_version", "software", "created_utc", "rig", "calibration", "plan")
OPTIONAL = ("completed_utc", "acquisition", "frames_dir", "journal", "projector_dir", "kind")


def utc_now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def build_manifest(plan: Plan, calibration: Calibration, *, rig: dict | None = None,
                   acquisition: dict | None = None, kind: str = "session") -> dict:
    """A new manifest (JSON-ready dict) for ``plan`` on a rig with ``calibration``.

    ``rig`` is the rig's JSON snapshot (its ``name`` is used, else the calibration's rig name);
    ``acquisition`` holds the sequencer settings (settle time, verification, ...). ``kind`` is
    ``"session"`` for captured frames or ``"plan"`` for a folder written by ``sac plan``.
    """
    import engine

    rig = dict(rig or {})
    return {"schema": SESSION_SCHEMA, "schema_version": SESSION_VERSION, "kind": kind,
            "software": {"name": "sac", "version": engine.__version__},
            "created_utc": utc_now(), "completed_utc": None,
            "rig": {"name": str(rig.get("name", calibration.rig_name)), "snapshot": rig},
            "calibration": calibration.to_dict(), "plan": plan.to_dict(),
            "acquisition": dict(acquisition or {}),
            "frames_dir": FRAMES_DIR, "journal": JOURNAL_NAME}


def write_manifest(folder: Path, manifest: dict) -> None:
    """Write ``folder``'s manifest atomically (temporary file, fsync, ``os.replace``)."""
    atomic.write_json(Path(folder) / MANIFEST_NAME, manifest, what="manifest")


def check_manifest(data) -> dict:
    """Validate a manifest dict; raise ``SacError`` naming the first problem."""
    if not isinstance(data, dict) or data.get("schema") != SESSION_SCHEMA:
        raise SacError(f"manifest: field 'schema' must be {SESSION_SCHEMA!r}")
    version = data.get("schema_version")
    if not isinstance(version, int):
        raise SacError(f"manifest: schema_version must be an integer, got {version!r}")
    if version > SESSION_VERSION:
        raise SacError(f"manifest: schema_version {version} is newer than this sac supports "
                       f"({SESSION_VERSION}); update sac")
    if version < 1:
        raise SacError(f"manifest: schema_version {version} is not valid")
    unknown = sorted(set(data) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise SacError(f"manifest has unknown field(s) {', '.join(map(repr, unknown))}")
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise SacError(f"manifest is missing field {missing[0]!r}")
    if data.get("kind", "session") not in ("session", "plan"):
        raise SacError(f"manifest: kind must be 'session' or 'plan', got {data['kind']!r}")
    if not isinstance(data["rig"], dict) or "name" not in data["rig"]:
        raise SacError("manifest: field 'rig' must be an object with a 'name'")
    return data


def read_manifest(folder: Path) -> dict:
    """Read and validate ``folder/manifest.json`` (read-only)."""
    path = folder / MANIFEST_NAME
    if not folder.is_dir():
        raise SacError(f"session folder {str(folder)!r} does not exist")
    if not path.is_file():
        raise SacError(f"{str(folder)!r} is not a session: it has no {MANIFEST_NAME}")
    inside(folder, MANIFEST_NAME, what="manifest")  # a link to a file elsewhere is not this session's
    return check_manifest(read_json(path, what="manifest"))


def manifest_plan(data: dict) -> Plan:
    plan = data["plan"]
    legacy = (data.get("acquisition") or {}).get("depth_mm") if isinstance(plan, dict) else None
    if legacy is not None and "focal_plane" not in plan and "depth_mm" not in (plan.get("pattern") or {}):
        # early GUI sessions kept the focal depth only in the manifest's acquisition block
        plan = {**plan, "focal_plane": {"depth_mm": legacy}}
    return Plan.from_dict(plan)


def manifest_calibration(data: dict) -> Calibration:
    """The manifest's calibration, validated like a calibration file."""
    from engine.calib.io import validate_calibration

    try:
        calibration = Calibration.from_dict(data["calibration"])
        validate_calibration(calibration, source="calibration")
    except SacError as exc:
        raise SacError(f"manifest field 'calibration': {exc}") from None
    return calibration


def manifest_paths(folder: Path, data: dict) -> tuple[Path, Path]:
    """(frames folder, journal path), both checked to lie inside ``folder``."""
    frames = inside(folder, data.get("frames_dir", FRAMES_DIR), what="manifest frames_dir")
    journal = inside(folder, data.get("journal", JOURNAL_NAME), what="manifest journal")
    return frames, journal
