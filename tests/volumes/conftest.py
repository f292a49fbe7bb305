import pytest

from engine.cli.main import main

# The smallest sweep a depth map takes: 3 depths (the minimum), 4 trials, the demo rig.
SMALL_SWEEP = ["sweep", "--rig", "demo", "--scene", "relief", "--pattern", "pseudo-random",
               "--trials", "4", "--tile-px", "16", "--margin-px", "2", "--seed", "3",
               "--depths=-10:10:10", "--quiet"]


@pytest.fixture(scope="session")
def small_sweep_run(once_per_run):
    """(a finished 3-depth sweep folder, read-only for the tests; what it printed on stderr),
    made once per test run for every xdist worker."""
    import contextlib
    import io

    def make(folder):
        said = io.StringIO()
        with contextlib.redirect_stderr(said):
            out = folder / "sweep"
            assert main([*[a for a in SMALL_SWEEP if a != "--quiet"], "--out", str(out)]) == 0
        return said.getvalue()

    said = once_per_run("small-sweep", make)
    return once_per_run.folder("small-sweep") / "sweep", said


@pytest.fixture(scope="session")
def small_sweep(small_sweep_run):
    return small_sweep_run[0]


@pytest.fixture(scope="session")
def folder_kinds(small_sweep, once_per_run):
    """One folder of every kind the napari reader claims: {kind: path} (made once per run)."""
    import json

    session = small_sweep / json.loads((small_sweep / "sweep.json").read_text())["sessions"][1]

    def make(root):
        assert main(["reconstruct", str(session), "--out", str(root / "result"), "--quiet"]) == 0
        assert main(["reconstruct", str(session), "--out", str(root / "result-zarr"),
                     "--format", "ome-zarr", "--quiet"]) == 0
        assert main(["live", "--scene", "soldier-walking", "--trials", "8", "--window", "8",
                     "--frames", "12", "--out", str(root / "live"), "--quiet"]) == 0

    once_per_run("folder-kinds", make)
    root = once_per_run.folder("folder-kinds")
    return {"sweep": small_sweep, "volume": small_sweep / "sweep.ome.zarr", "session": session,
            "result": root / "result", "result-zarr": root / "result-zarr", "live": root / "live"}
