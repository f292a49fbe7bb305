"""argparse types for numeric options: finite, within bounds, the option named on refusal.

``float("nan")`` and ``float("inf")`` parse, so ``type=float`` lets ``--settle-s inf`` through
to fail later (after a session folder exists). These types refuse at parse time with
argparse's one line ``argument --settle-s: ...`` and exit 2.
"""

from __future__ import annotations

import argparse

from engine.errors import SacError
from engine.storage.limits import check_number


def number(*, low: float | None = None, high: float | None = None, positive: bool = False,
           unit: str = ""):
    """A ``type=`` for a finite float option within [low, high] (``positive``: > 0)."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number{' of ' + unit if unit else ''}, "
                                             f"got {text!r}") from None
        try:
            return float(check_number(value, name="value", unit=unit, low=low, high=high,
                                      positive=positive))
        except SacError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value ")) from None
    parse.__name__ = "number"
    return parse


def integer(*, low: int | None = None, high: int | None = None):
    """A ``type=`` for an integer option within [low, high]."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        try:
            return int(check_number(value, name="value", low=low, high=high, integer=True))
        except SacError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value ")) from None
    parse.__name__ = "integer"
    return parse


def number_list(*, low: float | None = None, high: float | None = None, positive: bool = False,
                unit: str = "", min_count: int = 1, max_count: int = 1000, distinct: bool = False):
    """A ``type=`` for a comma-separated list of finite numbers (``40,80``), each checked as
    :func:`number` and the count bounded, so a list is refused before any work."""
    from engine.storage.limits import check_numbers

    def parse(text: str) -> list[float]:
        parts = [p.strip() for p in str(text).split(",")]
        try:
            values = [float(p) for p in parts if p] if any(parts) else []
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be numbers{' in ' + unit if unit else ''} separated by commas "
                f"(e.g. 40,80), got {text!r}") from None
        try:
            return check_numbers(values, name="value", unit=unit, low=low, high=high,
                                 positive=positive, min_count=min_count, max_count=max_count,
                                 distinct=distinct)
        except SacError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix("value ")) from None
    parse.__name__ = "number_list"
    return parse
