"""The demo bench shared by the GUI benches (built once: it takes seconds)."""

from functools import lru_cache


@lru_cache(maxsize=1)
def rig():
    from engine.lab.model import open_bench

    return open_bench("demo", "soldier", render_process=True)
