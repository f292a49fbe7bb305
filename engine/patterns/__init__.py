"""Illumination patterns on the reference plane and their quality metrics."""

from engine.patterns.grid import TileGrid
from engine.patterns.sequence import FAMILIES, TILED, PatternSequence, from_params, generate

__all__ = ["FAMILIES", "TILED", "PatternSequence", "TileGrid", "from_params", "generate"]
