"""Rigs: physical and virtual devices, described in versioned JSON and built into geometry."""
