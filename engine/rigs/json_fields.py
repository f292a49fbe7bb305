"""Small validators for JSON documents: each failure names the field and what was expected."""

from __future__ import annotations

import math
from pathlib import Path

from engine.errors import SacError
from engine.storage.json_reader import read_json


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
                raise SacError(f"field '{self._name(unknown[0])}' is not known "
                               f"(expected one of: {', '.join(sorted(known))})")

    def _name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default=...):
        if key not in self.data:
            if default is ...:
                raise SacError(f"field '{self._name(key)}' is missing")
            return default
        return self.data[key]

    def number(self, key: str, default=..., *, low=None, high=None, positive=False) -> float:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SacError(f"field '{self._name(key)}' must be a number, got {value!r}")
        if not math.isfinite(value):
            raise SacError(f"field '{self._name(key)}' must be a finite number, got {value!r}")
        if positive and not value > 0:
            raise SacError(f"field '{self._name(key)}' must be > 0, got {value!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise SacError(f"field '{self._name(key)}' must be within [{low}, {high}], got {value!r}")
        return float(value)

    def integer(self, key: str, default=..., *, low=None, high=None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SacError(f"field '{self._name(key)}' must be an integer, got {value!r}")
        if (low is not None and value < low) or (high is not None and value > high):
            raise SacError(f"field '{self._name(key)}' must be within [{low}, {high}], got {value!r}")
        return int(value)

    def string(self, key: str, default=..., *, choices=None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise SacError(f"field '{self._name(key)}' must be a string, got {value!r}")
        if choices is not None and value not in choices:
            raise SacError(f"field '{self._name(key)}' must be one of {', '.join(choices)}, got {value!r}")
        return value

    def boolean(self, key: str, default=...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise SacError(f"field '{self._name(key)}' must be true or false, got {value!r}")
        return value

    def vector(self, key: str, length: int, default=..., *, integer=False, positive=False) -> tuple:
        value = self.raw(key, default)
        kind = "integers" if integer else "numbers"
        if (not isinstance(value, (list, tuple)) or len(value) != length
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
                or (integer and any(not isinstance(v, int) for v in value))):
            raise SacError(f"field '{self._name(key)}' must be a list of {length} {kind}, got {value!r}")
        if not all(math.isfinite(v) for v in value):
            raise SacError(f"field '{self._name(key)}' must hold finite numbers, got {value!r}")
        if positive and any(v <= 0 for v in value):
            raise SacError(f"field '{self._name(key)}' must hold values > 0, got {value!r}")
        return tuple(int(v) if integer else float(v) for v in value)

    def sub(self, key: str, *, known: set[str] | None = None, default=...) -> "Fields":
        value = self.raw(key, default)
        return Fields(value, self._name(key), known=known)

    def items(self, key: str) -> list["Fields"]:
        value = self.raw(key)
        if not isinstance(value, list):
            raise SacError(f"field '{self._name(key)}' must be a list")
        return [Fields(v, f"{self._name(key)}[{i}]") for i, v in enumerate(value)]
