"""Moved to ``engine.base.plan`` (the bottom layer, shared with the sessions); kept as an alias."""

from engine.base.plan import KINDS, PLAN_SCHEMA, Plan, Step  # noqa: F401
