"""Typed access to a loaded JSON document: each failure names the field and what was expected.

Every number is checked finite (a document built in memory, e.g. a manifest's calibration,
never went through the JSON reader's NaN check) and, where the schema gives them, within
bounds, so no NaN, infinity or absurd size reaches the numeric code.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.storage.json_reader import read_json
from engine.storage.limits import check_number


def load_json(path: Path, *, what: str) -> dict:
    """A JSON object from ``path`` through the hardened reader (``engine.storage``)."""
    return read_json(path, what=what)


class Fields:
    """Typed access to one JSON object, with errors naming ``prefix.field``."""

    def __init__(self, data: dict, prefix: str, *, known: set[str] | None = None):
        if not isinstance(data, dict):
            raise SacError(f"field '{prefix}' must be an object")
        self.data = data
        self.prefix = prefix
        if known is not None:
            unknown = sorted(set(data) - known)
            if unknown:
                raise SacError(f"field '{self.name_of(unknown[0])}' is not known "
                               f"(expected one of: {', '.join(sorted(known))})")

    def name_of(self, key: str) -> str:
        """The field's full name as messages print it (``prefix.key``)."""
        return f"{self.prefix}.{key}" if self.prefix else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default=...):
        if key not in self.data:
            if default is ...:
                raise SacError(f"field '{self.name_of(key)}' is missing")
            return default
        return self.data[key]

    def number(self, key: str, default=..., *, low=None, high=None, positive=False) -> float:
        return float(check_number(self.raw(key, default), name=f"field '{self.name_of(key)}'",
                                  low=low, high=high, positive=positive))

    def integer(self, key: str, default=..., *, low=None, high=None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SacError(f"field '{self.name_of(key)}' must be an integer, got {value!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise SacError(f"field '{self.name_of(key)}' must be within [{low}, {high}], got {value!r}")
        return int(value)

    def string(self, key: str, default=..., *, choices=None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise SacError(f"field '{self.name_of(key)}' must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise SacError(f"field '{self.name_of(key)}' must be one of {', '.join(choices)}, got {value!r}")
        return value

    def boolean(self, key: str, default=...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise SacError(f"field '{self.name_of(key)}' must be true or false, got {value!r}")
        return value

    def vector(self, key: str, length: int, default=..., *, integer=False, positive=False,
               low=None, high=None) -> tuple:
        value = self.raw(key, default)
        kind = "integers" if integer else "numbers"
        if (not isinstance(value, (list, tuple)) or len(value) != length
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
                or (integer and any(not isinstance(v, int) for v in value))):
            raise SacError(f"field '{self.name_of(key)}' must be a list of {length} {kind}, got {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise SacError(f"field '{self.name_of(key)}' must hold finite numbers, got {value!r}")
        if positive and any(v <= 0 for v in value):
            raise SacError(f"field '{self.name_of(key)}' must hold values > 0, got {value!r}")
        if (low is not None and min(value) < low) or (high is not None and max(value) > high):
            raise SacError(f"field '{self.name_of(key)}' must hold values within [{low}, {high}], "
                           f"got {value!r}")
        return tuple(int(v) if integer else float(v) for v in value)

    def matrix(self, key: str, shape: tuple[int, int]) -> np.ndarray:
        """A finite float matrix of ``shape`` (a list of row lists)."""
        value = self.raw(key)
        rows, cols = shape
        if (not isinstance(value, list) or len(value) != rows
                or any(not isinstance(r, list) or len(r) != cols for r in value)
                or any(isinstance(v, bool) or not isinstance(v, (int, float))
                       or not math.isfinite(v) for r in value for v in r)):
            raise SacError(f"field '{self.name_of(key)}' must be a {rows}x{cols} matrix of "
                           f"finite numbers")
        return np.array(value, float)

    def optional(self, key: str, read: str, **kwargs):
        """``None`` when ``key`` is absent or null, else ``getattr(self, read)(key, **kwargs)``."""
        if self.data.get(key) is None:
            return None
        return getattr(self, read)(key, **kwargs)

    def sub(self, key: str, *, known: set[str] | None = None, default=...) -> "Fields":
        value = self.raw(key, default)
        return Fields(value, self.name_of(key), known=known)

    def items(self, key: str, *, known: set[str] | None = None, low: int = 0,
              high: int | None = None) -> list["Fields"]:
        value = self.raw(key)
        if not isinstance(value, list):
            raise SacError(f"field '{self.name_of(key)}' must be a list")
        if len(value) < low or (high is not None and len(value) > high):
            raise SacError(f"field '{self.name_of(key)}' must hold {low} to {high} items, "
                           f"got {len(value)}")
        return [Fields(v, f"{self.name_of(key)}[{i}]", known=known) for i, v in enumerate(value)]
