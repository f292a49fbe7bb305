"""The demo bench shared by the GUI benchmarks (built once: it takes seconds)."""

from functools import lru_cache


@lru_cache(maxsize=1)
def demo_bench():
    from engine.lab.model import open_bench

    return open_bench("demo", "soldier", render_process=True)
