"""Calibration: the structure every other part reads, and the procedures that fill it."""
