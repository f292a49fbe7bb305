"""The one reader for every JSON input (rig, scene, calibration, manifest, journal line,
sweep record, bench file).

A JSON file is data from outside: it may be huge, not UTF-8, nested a hundred thousand
levels deep, hold ``NaN``/``Infinity`` (which Python's ``json`` accepts by default) or a
number so large it becomes infinite, repeat a key, or not be a regular file at all (a FIFO
would block ``open`` forever). Each of these is refused here with one ``SacError`` naming
the file (and the line or field), before any schema code sees the data.
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any, Callable

from engine.errors import SacError

MAX_BYTES = 64 * 2**20   # a calibration of a 64-view rig is ~1 MB; a manifest embeds one
MAX_DEPTH = 32           # the deepest sac document (a calibration) nests 6 levels
MAX_INT_DIGITS = 40      # far beyond any count or size sac stores


class _Refused(Exception):
    """Raised inside the json hooks; turned into a SacError with the source named."""


def _constant(name: str):
    raise _Refused(f"{name} is not allowed (numbers must be finite)")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"number {text[:30]} is too large (numbers must be finite)")
    return value


def _int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise _Refused(f"integer with {len(text)} digits is too large")
    return int(text)


def _pairs(pairs: list) -> dict:
    data = dict(pairs)
    if len(data) != len(pairs):
        seen = set()
        for key, _ in pairs:
            if key in seen:
                raise _Refused(f"field {key!r} appears twice in one object")
            seen.add(key)
    return data


def _depth(value, limit: int) -> int:
    """Nesting depth of a parsed document, without recursion (stops once past ``limit``)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, level = stack.pop()
        if isinstance(item, (dict, list)):
            deepest = max(deepest, level)
            if deepest > limit:
                return deepest
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, level + 1) for child in children)
    return deepest


def parse_json(raw: bytes | str, *, source: str, max_depth: int = MAX_DEPTH) -> Any:
    """Parse JSON text from ``source`` (a file name or "journal line 3"), refusing with one
    ``SacError``: invalid UTF-8, invalid JSON, NaN/Infinity/overflowing numbers, duplicate
    keys, nesting deeper than ``max_depth``."""
    if isinstance(raw, (bytes, bytearray, memoryview)):
        try:
            text = bytes(raw).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise SacError(f"{source}: not UTF-8 text (byte {exc.start} is 0x{bytes(raw)[exc.start]:02x}); "
                           f"save it as UTF-8") from None
    else:
        text = raw
    if text.startswith("\ufeff"):
        text = text[1:]  # a byte-order mark some Windows editors add
    try:
        data = json.loads(text, parse_constant=_constant, parse_float=_float, parse_int=_int,
                          object_pairs_hook=_pairs)
    except json.JSONDecodeError as exc:
        raise SacError(f"{source}: not valid JSON (line {exc.lineno} column {exc.colno}: "
                       f"{exc.msg})") from None
    except _Refused as exc:
        raise SacError(f"{source}: {exc}") from None
    except RecursionError:
        # The C parser recurses once per level and stops cleanly at the interpreter's limit.
        raise SacError(f"{source}: nested deeper than {max_depth} levels; not a sac document") from None
    except ValueError as exc:
        raise SacError(f"{source}: not a usable JSON document ({type(exc).__name__})") from None
    if _depth(data, max_depth) > max_depth:
        raise SacError(f"{source}: nested deeper than {max_depth} levels; not a sac document")
    return data


def human_bytes(n: float) -> str:
    """``n`` bytes as "12.3 MiB" (for messages that give an estimate)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"


def read_bytes(path, *, what: str, max_bytes: int = MAX_BYTES) -> bytes:
    """The bytes of a regular file, refusing folders, FIFOs, devices and files over
    ``max_bytes`` with one line naming ``what`` and the path."""
    path = Path(path)
    label = f"{what} file {str(path)!r}"
    try:
        # O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer forever.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise SacError(f"{what} file not found: {str(path)!r}") from None
    except IsADirectoryError:
        raise SacError(f"{label} is a folder, not a file") from None
    except OSError as exc:
        raise SacError(f"cannot read {label}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise SacError(f"{label} is a folder, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise SacError(f"{label} is not a regular file")
        if info.st_size > max_bytes:
            raise SacError(f"{label} is {human_bytes(info.st_size)}, more than the "
                           f"{human_bytes(max_bytes)} a {what} file may have")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise SacError(f"cannot read {label}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise SacError(f"{label} is larger than the {human_bytes(max_bytes)} a {what} file may have")
    return data


def read_json(path, *, what: str, max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH) -> dict:
    """Read a JSON object from ``path`` (see ``parse_json``); a non-object is refused."""
    data = parse_json(read_bytes(path, what=what, max_bytes=max_bytes),
                      source=f"{what} file {str(path)!r}", max_depth=max_depth)
    if not isinstance(data, dict):
        raise SacError(f"{what} file {str(path)!r} must hold a JSON object, "
                       f"not a {type(data).__name__}")
    return data


def check_version(data: dict, *, schema: str, version: int, source: str,
                  migrations: dict[int, Callable[[dict], dict]] | None = None,
                  advice: str = "update sac") -> dict:
    """Check ``schema``/``schema_version`` of a loaded document and upgrade older versions.

    Parameters
    ----------
    data : the document (a dict from ``read_json``).
    schema : the expected value of field ``schema``.
    version : the newest version this sac writes.
    source : names the document in errors.
    migrations : version -> function(dict) -> dict of the next version.
    advice : what to do about an older version that cannot be migrated.
    """
    if data.get("schema") != schema:
        raise SacError(f"{source}: field 'schema' must be {schema!r}, got {data.get('schema')!r}")
    found = data.get("schema_version")
    if isinstance(found, bool) or not isinstance(found, int):
        raise SacError(f"{source}: field 'schema_version' must be an integer, got {found!r}")
    if found > version:
        raise SacError(f"{source}: schema_version {found} is newer than this sac understands "
                       f"({version}); update sac")
    migrations = migrations or {}
    while found < version:
        if found not in migrations:
            raise SacError(f"{source}: schema_version {found} is older than {version} and "
                           f"cannot be migrated; {advice}")
        data = migrations[found](dict(data))
        found = data["schema_version"]
    return data


def read_versioned(path, *, what: str, schema: str, version: int,
                   migrations: dict[int, Callable[[dict], dict]] | None = None,
                   advice: str = "update sac", max_bytes: int = MAX_BYTES) -> dict:
    """``read_json`` then ``check_version``: the loader of a versioned sac document."""
    data = read_json(path, what=what, max_bytes=max_bytes)
    return check_version(data, schema=schema, version=version, migrations=migrations,
                         advice=advice, source=f"{what} file {str(path)!r}")
