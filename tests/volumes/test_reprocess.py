"""``sac reprocess``: a sweep's depths replayed as Dask tasks into an OME-Zarr store equal the
serial replay (``engine.pipeline.replay`` via ``session_cross_sections``) bit for bit, on a
``dask.distributed`` scheduler given by address; bad input is one line, exit 2, nothing
written. The local cluster (worker processes, about 15 s to start here) is left to
bench/bench_reprocess.py, which checks it bit for bit too."""

import json
import shutil

import numpy as np
import pytest

from engine.cli.main import main
from engine.omezarr.read import open_volume
from engine.sweep.depth_map import peak_depth
from engine.sweep.reconstruct import session_cross_sections


def _bits(a):
    return np.asarray(a, np.float32).view(np.uint32)


def _serial(sweep, estimator, trials):
    names = json.loads((sweep / "sweep.json").read_text())["sessions"]
    slices = [session_cross_sections(sweep / n, estimator=estimator, trials=trials) for n in names]
    return np.stack([s[0] for s in slices]), np.stack([s[1] for s in slices]), slices[0][2]


def _check_equal_to_serial(store, sweep, estimator, trials):
    single, sap, params = _serial(sweep, estimator, trials)
    volume = open_volume(store)
    assert volume.attrs["estimator"] == estimator
    assert np.array_equal(_bits(volume.images[""].read()), _bits(single))
    assert np.array_equal(_bits(volume.images["sap"].read()), _bits(sap))
    depths = np.asarray(volume.attrs["depths_mm"])
    serial_map = peak_depth(single, depths, on_plane=1 - params["fill"], min_confidence=0.3)
    assert np.isfinite(serial_map.depth_mm).mean() > 0.05     # a depth map worth comparing
    assert np.array_equal(_bits(volume.images["depth-map"].read()), _bits(serial_map.depth_mm))
    assert np.array_equal(_bits(volume.images["confidence"].read()), _bits(serial_map.confidence))
    return single


def test_on_a_distributed_scheduler_by_address_it_equals_the_serial_replay(small_sweep, tmp_path):
    from distributed import LocalCluster

    # one in-process worker with one thread: cheap to start, and a real scheduler address
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        store = tmp_path / "diff.ome.zarr"
        assert main(["reprocess", str(small_sweep), "--estimator", "differential",
                     "--trials", "1:4", "--scheduler", cluster.scheduler_address,
                     "--out", str(store), "--quiet"]) == 0
    single = _check_equal_to_serial(store, small_sweep, "differential", range(1, 4))
    assert open_volume(store).attrs["trials"] == [1, 4]
    # and it is another reconstruction than the sweep's own (normalised, all trials)
    own = open_volume(small_sweep / "sweep.ome.zarr").images[""].read()
    both = np.isfinite(own) & np.isfinite(single)
    assert np.mean(np.abs(own[both] - single[both])) > 1e-3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["diff.ome.zarr"]   # no staging left


def _one_line_exit_2(argv, capsys, message):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sac: error:") and message in err[0], err


def test_a_scheduler_that_does_not_answer_is_one_line(small_sweep, tmp_path, capsys, monkeypatch):
    import socket

    from engine.volumes import reprocess

    monkeypatch.setattr(reprocess, "CONNECT_TIMEOUT_S", 0.5)
    with socket.socket() as s:       # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    _one_line_exit_2(["reprocess", str(small_sweep), "--scheduler", f"tcp://127.0.0.1:{port}",
                      "--out", str(tmp_path / "r.ome.zarr")], capsys, "no Dask scheduler answers")
    assert list(tmp_path.iterdir()) == []


def test_a_store_that_is_not_ours_is_refused_and_left_alone(small_sweep, tmp_path, capsys):
    import zarr

    other = tmp_path / "theirs.ome.zarr"
    zarr.open_group(str(other), mode="w").attrs["note"] = "someone else's"
    before = sorted(p.relative_to(other) for p in other.rglob("*"))
    _one_line_exit_2(["reprocess", str(small_sweep), "--workers", "1", "--out", str(other)],
                     capsys, "not a volume store written by sac")
    assert sorted(p.relative_to(other) for p in other.rglob("*")) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["theirs.ome.zarr"]


def test_a_sweep_with_a_missing_depth_is_refused_before_any_work(small_sweep, tmp_path, capsys):
    broken = tmp_path / "broken"
    names = json.loads((small_sweep / "sweep.json").read_text())["sessions"]
    broken.mkdir()
    shutil.copy(small_sweep / "sweep.json", broken)
    for name in (names[0], names[2]):
        shutil.copytree(small_sweep / name, broken / name)
    _one_line_exit_2(["reprocess", str(broken)], capsys, f"{names[1]} is missing")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken"]    # no store, no staging


@pytest.mark.parametrize("trials,message", [("4:2", "0 <= A < B <= 4"), ("0:9", "0 <= A < B <= 4"),
                                            ("a:b", "two whole numbers")])
def test_bad_trials_are_one_line(small_sweep, tmp_path, capsys, trials, message):
    _one_line_exit_2(["reprocess", str(small_sweep), "--trials", trials,
                      "--out", str(tmp_path / "r.ome.zarr")], capsys, message)
    assert list(tmp_path.iterdir()) == []


def test_a_list_of_a_sweep_and_a_session_equals_their_serial_replays(small_sweep, tmp_path):
    from distributed import LocalCluster

    session = small_sweep / json.loads((small_sweep / "sweep.json").read_text())["sessions"][1]
    outs = tmp_path / "outs"
    # the in-process scheduler of the test above: one task at a time, a real address
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        assert main(["reprocess", str(small_sweep), str(session), "--estimator", "differential",
                     "--scheduler", cluster.scheduler_address, "--out-dir", str(outs),
                     "--quiet"]) == 0
    assert sorted(p.name for p in outs.iterdir()) == [f"{session.name}-differential.ome.zarr",
                                                      "sweep-differential.ome.zarr"]
    _check_equal_to_serial(outs / "sweep-differential.ome.zarr", small_sweep, "differential", None)
    # the session: every image equal to sac reconstruct --format ome-zarr's, bit for bit
    assert main(["reconstruct", str(session), "--estimator", "differential", "--format",
                 "ome-zarr", "--out", str(tmp_path / "serial"), "--quiet"]) == 0
    serial = open_volume(tmp_path / "serial" / "images.ome.zarr").images
    again = open_volume(outs / f"{session.name}-differential.ome.zarr").images
    assert sorted(again) == sorted(serial) and len(serial) >= 9      # every labelled image
    for name in serial:
        assert np.array_equal(_bits(again[name].read()), _bits(serial[name].read())), name


def test_a_bad_list_is_one_line_before_any_task(small_sweep, tmp_path, capsys):
    session = small_sweep / json.loads((small_sweep / "sweep.json").read_text())["sessions"][0]
    (tmp_path / "plain").mkdir()
    (tmp_path / "other" / "sweep").mkdir(parents=True)   # named as the sweep: same output name
    outs = ["--out-dir", str(tmp_path / "outs")]
    cases = [([small_sweep, tmp_path / "gone"], "is not a folder"),
             ([small_sweep, tmp_path / "plain"], "neither a sweep folder"),
             ([small_sweep, session, small_sweep], "is listed twice"),
             ([small_sweep, tmp_path / "other" / "sweep"], "would both be written to")]
    for folders, message in cases:
        _one_line_exit_2(["reprocess", *map(str, folders), *outs], capsys, message)
    _one_line_exit_2(["reprocess", str(small_sweep), str(session), "--out",
                      str(tmp_path / "one.ome.zarr")], capsys, "--out names one store")
    # a store never goes inside a session folder (sessions are never modified)
    _one_line_exit_2(["reprocess", str(session), "--out", str(session / "r.ome.zarr")],
                     capsys, "must not lie inside the session folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other", "plain"]  # nothing written
    assert not any(p.name.endswith(".ome.zarr") and p.name != "sweep.ome.zarr"
                   for p in small_sweep.iterdir())
