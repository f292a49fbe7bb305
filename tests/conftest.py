import atexit
import os
import shutil
import tempfile
from pathlib import Path

import pytest

# GUI tests run offscreen unless a test starts its own Xvfb server.
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
# A window made without its own QSettings writes $XDG_CONFIG_HOME/sac/sacapp.conf: one folder
# per test process, so two xdist workers never share it and no run reads the user's settings.
_CONFIG_HOME = tempfile.mkdtemp(prefix="sac-tests-config-")
atexit.register(shutil.rmtree, _CONFIG_HOME, ignore_errors=True)
os.environ["XDG_CONFIG_HOME"] = _CONFIG_HOME

# Property tests draw the same examples on every run and machine (a CI landing must not hang on
# the draw: a latent sinuous fill-count mismatch was found by one run's draw, not by the next);
# SAC_HYPOTHESIS_EXPLORE=1 draws afresh (pytest --hypothesis-seed=N replays a draw), as
# SAC_FUZZ_SEED does for the fuzzer.
from hypothesis import settings as _hypothesis_settings  # noqa: E402

_hypothesis_settings.register_profile(
    "sac", database=None, derandomize="SAC_HYPOTHESIS_EXPLORE" not in os.environ)
_hypothesis_settings.load_profile("sac")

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
    per session (the demo tests and the calibration tests compare with the same runs);
    ``demo_reports.folder(scene)``: the folder that run wrote (what ``sac demo --out`` writes)."""
    from engine.demo.run import run_demo

    cache, folders = {}, {}

    def get(scene: str) -> dict:
        if scene not in cache:
            folders[scene] = tmp_path_factory.mktemp(f"demo-{scene}")
            cache[scene] = run_demo(scene, out=folders[scene])
        return cache[scene]

    def folder(scene: str) -> Path:
        get(scene)
        return folders[scene]

    get.folder = folder
    return get


# pytest-xdist (the README's test command runs ``-n 2``; ``pytest_configure`` below makes that
# ``--dist loadgroup``): every test runs in the group of its file, so a module-scoped
# fixture (a sweep, a measured calibration) is built by one worker, not by each; files that use
# a shared session fixture's expensive runs share one group, so those runs happen once. The
# heaviest groups are scheduled first, so the last group to start is not the longest one.
SHARED_SESSION_FIXTURES = ("demo_reports",)
HEAVY_FIRST = ("tests/test_readme.py", "demo_reports", "tests/sweep/test_sweep.py",
               "tests/hil/test_loop_xvfb.py", "tests/sweep/test_sweep_cli.py")


def _file_of(item) -> str:
    try:
        return item.path.resolve().relative_to(PROJECT_ROOT).as_posix()
    except ValueError:
        return str(item.path)


def pytest_collection_modifyitems(config, items):
    shared = {}
    for item in items:
        shared.setdefault(_file_of(item), set()).update(
            name for name in SHARED_SESSION_FIXTURES if name in item.fixturenames)
    for item in items:
        path = _file_of(item)
        group = min(shared[path]) if shared[path] else path
        item.add_marker(pytest.mark.xdist_group(group))
        item.stash[_GROUP] = group
    rank = {group: i for i, group in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.stash[_GROUP], len(rank)))  # stable within


_GROUP = pytest.StashKey[str]()


def pytest_configure(config):
    """``-n N`` (xdist's ``--dist load``) becomes ``--dist loadgroup`` in the order above
    (xdist's own order is by test count: the README commands' 10 tests would start after
    files of 50 quick ones). A worker parses the command line again, so it is told by
    ``pytest_configure_node`` to name the groups."""
    if hasattr(config, "workerinput"):
        if config.workerinput.get("sac_loadgroup"):
            config.option.loadgroup = True
    elif getattr(config.option, "dist", "no") == "load" and getattr(config.option, "numprocesses", None):
        config.option.dist = "loadgroup"
        config.option.loadscopereorder = False


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    node.workerinput["sac_loadgroup"] = node.config.option.dist == "loadgroup"


@pytest.fixture(scope="session")
def demo_calibration_file(tmp_path_factory):
    """The demo rig's true calibration as a file (real devices need --calib)."""
    from engine.calib.io import save_calibration
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig_document, rig_from_dict
    from engine.sim.truth import calibration_from_truth

    path = tmp_path_factory.mktemp("calib") / "demo.json"
    save_calibration(path, calibration_from_truth(build_rig(rig_from_dict(load_rig_document("demo")))))
    return path
