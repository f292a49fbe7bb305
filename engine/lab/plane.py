"""The focal plane the GUI's controls set, named for ``sacapp`` (which reaches the engine only
through ``engine.lab``): ``FocalPlane`` is the one carrier of a focal plane (depth, tilt) from
the controls' signal to the model, the plan, the products, sessions and live mode."""

from engine.geometry.plane_induced import MAX_TILT_DEG, FocalPlane

__all__ = ["FocalPlane", "MAX_TILT_DEG"]
