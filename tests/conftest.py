import os
from pathlib import Path

import pytest

# GUI tests run offscreen unless a test starts its own Xvfb server.
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

PROJECT_ROOT = Path(__file__).resolve().parent.parent
# SAC_SHARED_DATA points a checkout that does not sit beside shared/ (a worktree) at the data.
SHARED_DATA = Path(os.environ.get("SAC_SHARED_DATA", PROJECT_ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The real test data beside the project (read-only)."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real test data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def bench_module():
    """``bench_module("bench_x")``: the module ``bench/bench_x.py`` (tests measure with the
    same code the benchmarks print from)."""
    import importlib.util

    def load(name: str):
        spec = importlib.util.spec_from_file_location(name, PROJECT_ROOT / "bench" / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture(scope="session")
def demo_reports(tmp_path_factory):
    """``demo_reports(scene)``: ``run_demo(scene)``'s report on the simulator's truth, run once
    per session (the demo tests and the calibration tests compare with the same runs)."""
    from engine.demo.run import run_demo

    cache = {}

    def get(scene: str) -> dict:
        if scene not in cache:
            cache[scene] = run_demo(scene, out=tmp_path_factory.mktemp(f"demo-{scene}"))
        return cache[scene]

    return get
