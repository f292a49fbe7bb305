"""Where the shipped rigs and scenes live.

An installed sac (wheel or sdist) carries them as the package data of ``engine.shipped``
(``setup.py`` maps the top-level ``resources/`` folder there) and finds them through the import
system, wherever it is installed and whatever the working directory. A source tree (run with
``PYTHONPATH`` or installed editable) reads its own ``resources/`` beside ``engine/``; an
installation is never pointed at a checkout.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from engine.errors import SacError

PACKAGE = "engine.shipped"
KINDS = ("rigs", "scenes")
_SOURCE_TREE = Path(__file__).resolve().parent.parent


def resources_dir() -> Path:
    """The folder holding ``rigs/`` and ``scenes/``: the installed package, else the source tree."""
    spec = importlib.util.find_spec(PACKAGE)
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        if Path(location, "rigs").is_dir():
            return Path(location)
    if (_SOURCE_TREE / "pyproject.toml").is_file() and (_SOURCE_TREE / "resources" / "rigs").is_dir():
        return _SOURCE_TREE / "resources"
    raise SacError(f"this sac installation has no shipped rigs and scenes (package {PACKAGE} "
                   "is missing); reinstall it (pip install sac_confocal-*.whl, or pip install . in the source tree)")


def resource_names(kind: str) -> list[str]:
    """Names of the shipped JSON resources of one kind (``"rigs"`` or ``"scenes"``).

    An installation that ships none is broken, not empty: that is a SacError.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}, got {kind!r}")
    folder = resources_dir() / kind
    names = sorted(p.stem for p in folder.glob("*.json"))
    if not names:
        raise SacError(f"this sac installation ships no {kind} ({folder} is empty); reinstall it")
    return names


def resource_path(kind: str, name_or_path: str | Path) -> Path:
    """Resolve a shipped resource name, or an explicit path to a JSON file.

    A path is a name ending in ``.json``, one with a folder part, or an existing file; a folder
    in the working directory that happens to be called ``demo`` (say, an output folder) does
    not hide the shipped rig of that name.
    """
    candidate = Path(name_or_path)
    if candidate.suffix == ".json" or len(candidate.parts) > 1 or candidate.is_file():
        if not candidate.is_file():
            raise SacError(f"{kind[:-1]} file not found: {candidate}")
        return candidate
    path = resources_dir() / kind / f"{name_or_path}.json"
    if not path.is_file():
        known = ", ".join(resource_names(kind))
        raise SacError(f"unknown {kind[:-1]} '{name_or_path}' (known: {known})")
    return path
