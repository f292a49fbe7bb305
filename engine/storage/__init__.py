"""Bottom layer for files: atomic writes and the hardened JSON reader.

Imports nothing from the rest of ``engine`` except ``engine.errors``, so every package
(rigs, calib, sessions, sweep, demo, bench) can use it without a cycle.
"""
