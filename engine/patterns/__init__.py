"""Illumination patterns on the reference plane and their quality metrics."""

from engine.patterns.grid import TileGrid
from engine.patterns.metrics import PatternMetrics, metrics
from engine.patterns.sequence import FAMILIES, TILED, PatternSequence, from_params, generate

__all__ = ["FAMILIES", "TILED", "PatternMetrics", "PatternSequence", "TileGrid", "from_params",
           "generate", "metrics"]
