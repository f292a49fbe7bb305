"""The tile options every command that builds patterns takes (``sac acquire``, ``sac plan``,
``sac sweep``, ``sac live``, ``sac patterns``), with one wording and one set of limits."""

from __future__ import annotations

import argparse

from engine.cli.numbers import integer, number
from engine.storage.limits import MAX_LENGTH_MM


def add_tile_arguments(p, *, tile_px: int, margin_px: int) -> None:
    """``--tile-px``, ``--margin-px`` and ``--fill`` with the command's defaults."""
    p.add_argument("--tile-px", type=integer(low=1, high=4096), default=tile_px,
                   help="tile side, reference-grid px")
    p.add_argument("--margin-px", type=integer(low=0, high=4096), default=margin_px,
                   help="lit margin around each extracted tile, reference-grid px")
    p.add_argument("--fill", type=number(low=0.0, high=1.0), default=0.5,
                   help="fraction of tiles lit per trial")


def add_grid_offsets_argument(p) -> None:
    """``--grid-offsets random|fixed`` (default: the family's own)."""
    p.add_argument("--grid-offsets", default=None, choices=("random", "fixed"),
                   help="tiled families: shift the tile grid per trial (pseudo-random) or per "
                        "balanced set of trials (permuted) so every pixel is extracted (random), "
                        "or keep it fixed (default: random for pseudo-random and permuted, "
                        "fixed for scan, multispot, hadamard)")


def grid_offsets_option(args) -> dict:
    """``{"grid_offsets": ...}`` for ``generate`` when given and the family is tiled."""
    from engine.patterns.sequence import TILED

    family = getattr(args, "pattern", None) or getattr(args, "family", None)
    choice = getattr(args, "grid_offsets", None)
    return {"grid_offsets": choice} if choice is not None and family in TILED else {}


def depth_range(text: str) -> tuple[float, float]:
    """A ``type=`` for ``LO:HI`` in mm (each finite and within the length limit, LO < HI);
    write ``--depth-range=-40:40`` so that argparse does not take -40 for an option."""
    parts = str(text).split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"must be LO:HI in mm (e.g. -40:40), got {text!r}")
    one = number(low=-MAX_LENGTH_MM, high=MAX_LENGTH_MM, unit="mm")
    lo, hi = (one(v) for v in parts)
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"LO must be less than HI, got {text!r}")
    return lo, hi
