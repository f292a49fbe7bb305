import pytest

from engine.cli.main import main

# The smallest sweep a depth map takes: 3 depths (the minimum), 4 trials, the demo rig.
SMALL_SWEEP = ["sweep", "--rig", "demo", "--scene", "relief", "--pattern", "pseudo-random",
               "--trials", "4", "--tile-px", "16", "--margin-px", "2", "--seed", "3",
               "--depths=-10:10:10", "--quiet"]


@pytest.fixture(scope="session")
def small_sweep_run(tmp_path_factory):
    """(a finished 3-depth sweep folder, read-only for the tests; what it printed on stderr)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("small-sweep") / "sweep"
    said = io.StringIO()
    with contextlib.redirect_stderr(said):
        assert main([*[a for a in SMALL_SWEEP if a != "--quiet"], "--out", str(out)]) == 0
    return out, said.getvalue()


@pytest.fixture(scope="session")
def small_sweep(small_sweep_run):
    return small_sweep_run[0]


@pytest.fixture(scope="session")
def folder_kinds(small_sweep, tmp_path_factory):
    """One folder of every kind the napari reader claims: {kind: path}."""
    import json

    root = tmp_path_factory.mktemp("kinds")
    session = small_sweep / json.loads((small_sweep / "sweep.json").read_text())["sessions"][1]
    assert main(["reconstruct", str(session), "--out", str(root / "result"), "--quiet"]) == 0
    assert main(["reconstruct", str(session), "--out", str(root / "result-zarr"),
                 "--format", "ome-zarr", "--quiet"]) == 0
    assert main(["live", "--scene", "soldier-walking", "--trials", "8", "--window", "8",
                 "--frames", "12", "--out", str(root / "live"), "--quiet"]) == 0
    return {"sweep": small_sweep, "volume": small_sweep / "sweep.ome.zarr", "session": session,
            "result": root / "result", "result-zarr": root / "result-zarr", "live": root / "live"}
