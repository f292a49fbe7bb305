"""Where the shipped rigs and scenes live."""

from __future__ import annotations

from pathlib import Path

from engine.errors import SacError

RESOURCES_DIR = Path(__file__).resolve().parent.parent / "resources"


def resource_names(kind: str) -> list[str]:
    """Names of the shipped JSON resources of one kind (``"rigs"`` or ``"scenes"``)."""
    folder = RESOURCES_DIR / kind
    return sorted(p.stem for p in folder.glob("*.json"))


def resource_path(kind: str, name_or_path: str | Path) -> Path:
    """Resolve a shipped resource name, or an explicit path to a JSON file."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".json" or candidate.exists():
        if not candidate.is_file():
            raise SacError(f"{kind[:-1]} file not found: {candidate}")
        return candidate
    path = RESOURCES_DIR / kind / f"{name_or_path}.json"
    if not path.is_file():
        known = ", ".join(resource_names(kind)) or "none"
        raise SacError(f"unknown {kind[:-1]} '{name_or_path}' (known: {known})")
    return path
