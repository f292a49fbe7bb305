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
def once_per_run(tmp_path_factory):
    """``once_per_run(name, make)``: ``make(folder)``'s value (picklable), made once per test
    run into a fresh ``folder`` and shared by every xdist worker; ``.folder(name)`` that folder
    (read-only for the tests). The pattern pytest-xdist documents: the workers' temporary
    folders share a parent, and a file lock there lets the first worker that asks make it while
    another that asks too waits, then reads it back; a failed ``make`` leaves nothing, so the
    next one to ask tries again (and fails the same way)."""
    import fcntl
    import pickle

    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "once-per-run"
    root.mkdir(exist_ok=True)
    values = {}

    def get(name: str, make):
        if name not in values:
            made, folder = root / f"{name}.pickle", root / name
            with open(root / f"{name}.lock", "w") as lock:
                fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
                if not made.exists():
                    shutil.rmtree(folder, ignore_errors=True)
                    folder.mkdir()
                    value = make(folder)
                    made.with_suffix(".part").write_bytes(pickle.dumps(value))
                    made.with_suffix(".part").rename(made)
                values[name] = pickle.loads(made.read_bytes())
        return values[name]

    get.folder = lambda name: root / name
    return get


@pytest.fixture(scope="session")
def demo_reports(once_per_run):
    """``demo_reports(scene)``: ``run_demo(scene)``'s report on the simulator's truth, run once
    per test run, by whichever xdist worker asks first (the demo tests and the calibration tests
    compare with the same runs); ``demo_reports.folder(scene)``: the folder that run wrote (what
    ``sac demo --out`` writes)."""
    from engine.demo.run import run_demo

    def get(scene: str) -> dict:
        return once_per_run(f"demo-{scene}", lambda folder: run_demo(scene, out=folder))

    def folder(scene: str) -> Path:
        get(scene)
        return once_per_run.folder(f"demo-{scene}")

    get.folder = folder
    return get


@pytest.fixture(scope="session")
def readme_run(once_per_run):
    """(the folder README.md's ``sac`` commands ran in, as tests/test_readme.py shortens them;
    their ``CompletedProcess`` results in README order), run once per test run. Its ``out/``
    holds what a user's first session makes: tests that read such folders read these."""
    from test_readme import run_all

    return once_per_run.folder("readme"), once_per_run("readme", run_all)


# pytest-xdist (the README's test command runs ``-n 2``; ``pytest_configure`` below makes that
# ``--dist loadgroup``): every test runs in the group of its file, so a module-scoped
# fixture (a sweep, a measured calibration) is built by one worker, not by each; a session
# fixture's expensive runs (demo_reports, the small sweep) go through ``once_per_run``, made
# once for both workers. A worker takes the next group as it finishes one, so the heaviest
# groups (test time at -n 2, main 84946c1) are scheduled first and the run ends on small files.
HEAVY_FIRST = ("tests/calib/test_procedure.py", "tests/test_readme.py",
               "tests/hil/test_loop_xvfb.py", "tests/demo/test_scenes.py",
               "tests/volumes/test_napari.py", "tests/bench/test_calibration_plan.py",
               "tests/gui/test_layout.py", "tests/sweep/test_sweep.py",
               "tests/live/test_moving.py", "tests/recon/test_depth_of_field.py",
               "tests/pipeline/test_coaxial_probes.py", "tests/sweep/test_sweep_cli.py",
               "tests/projection/test_dlp.py", "tests/live/test_live_output.py")


def _file_of(item) -> str:
    try:
        return item.path.resolve().relative_to(PROJECT_ROOT).as_posix()
    except ValueError:
        return str(item.path)


def pytest_collection_modifyitems(config, items):
    for item in items:
        group = _file_of(item)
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
