"""The napari reader's npe2 contract, without napari: ``get_reader`` claims our folders and
nothing else, ``read_folder`` gives layer tuples at physical scale with the values the engine
wrote (test_napari.py opens the same folders in napari itself)."""

import json

import numpy as np
import pytest

from engine.omezarr.read import open_volume
from engine.tiffio import read_tiff, read_tiff_info
from engine.volumes.napari_reader import MATTE_THRESHOLD, folder_kind, get_reader, read_folder


def _by_name(layers):
    return {meta["name"]: (data, meta, kind) for data, meta, kind in layers}


def test_the_reader_claims_each_folder_kind_and_nothing_else(folder_kinds, tmp_path):
    import zarr

    for kind, path in folder_kinds.items():
        assert folder_kind(path) == kind.split("-")[0], kind
        assert get_reader(str(path)) is read_folder and get_reader([str(path)]) is read_folder
    zarr.open_group(str(tmp_path / "theirs.ome.zarr"), mode="w")
    (tmp_path / "plain").mkdir()
    (tmp_path / "file.tif").write_bytes(b"")
    for other in ("theirs.ome.zarr", "plain", "file.tif", "missing"):
        assert get_reader(str(tmp_path / other)) is None, other


def test_a_sweep_opens_at_physical_scale_with_the_depth_map_over_it(folder_kinds):
    layers = _by_name(read_folder(str(folder_kinds["sweep"])))
    volume = open_volume(folder_kinds["volume"])
    stack, meta, kind = layers["cross-sections"]
    root = volume.images[""]
    assert kind == "image" and meta["multiscale"] and len(stack) == len(root.levels)
    assert np.array_equal(np.asarray(stack[0]), root.read(), equal_nan=True)
    assert meta["scale"] == root.scale and meta["translate"] == root.translation
    assert meta["units"] == ("mm",) * 3 and meta["axis_labels"] == ("z", "y", "x")
    # the band: from half to all of an on-plane surface's response (1 - fill)
    assert meta["contrast_limits"] == pytest.approx((0.25, 0.5))
    depth, dmeta, _ = layers["depth map"]
    depths = volume.attrs["depths_mm"]
    assert dmeta["colormap"] == "turbo" and dmeta["contrast_limits"] == (depths[0], depths[-1])
    assert dmeta["scale"] == root.scale[1:] and np.isnan(depth).any()
    assert list(layers)[-1] == "depth map"                     # drawn on top


def test_a_result_opens_its_images_in_mm_and_its_mattes_as_labels(folder_kinds):
    for kind in ("result", "result-zarr"):
        layers = _by_name(read_folder(folder_kinds[kind]))
        tif = folder_kinds["result"] / "holdout-matte.tif"
        matte = read_tiff(tif)
        labels, meta, layer_type = layers["holdout matte"]
        assert layer_type == "labels" and labels.dtype == np.uint8
        assert np.array_equal(labels, (np.nan_to_num(matte) >= MATTE_THRESHOLD).astype(np.uint8))
        assert 0.01 < labels.mean() < 0.99                       # both sides of the matte
        px = read_tiff_info(tif).pixel_mm
        assert meta["scale"] == (px, px) and meta["units"] == ("mm", "mm")
        confocal, cmeta, _ = layers["confocal normalized"]
        confocal = np.asarray(confocal[0] if isinstance(confocal, list) else confocal)
        assert np.array_equal(confocal, read_tiff(folder_kinds["result"] / "confocal-normalized.tif"),
                              equal_nan=True)


def test_a_session_opens_its_frames_and_a_live_folder_its_video(folder_kinds):
    from engine.sessions.reader import open_session, read_session

    (frames, meta, _), = read_folder(folder_kinds["session"])
    session = open_session(folder_kinds["session"])
    assert frames.shape[0] == len(session.plan)
    first = next(iter(read_session(folder_kinds["session"])))[1]
    assert np.array_equal(frames[0], first[0])
    assert meta["metadata"]["steps"][0] == session.plan.steps().__next__().name
    (video, vmeta, _), = read_folder(folder_kinds["live"])
    report = json.loads((folder_kinds["live"] / "live.json").read_text())
    assert video.shape[0] == len(report["images"])
    assert vmeta["scale"][1:] == (report["ref_px_mm"],) * 2


def test_the_sample_is_the_simulators_true_depth():
    from engine.sim.load import make_renderer
    from engine.sim.truth import ground_truth
    from engine.volumes.napari_reader import sample_relief

    (depth, meta, kind), = sample_relief()
    truth = ground_truth(make_renderer("demo", "relief", seed=0)).depth_mm
    assert kind == "image" and np.array_equal(depth, truth.astype(np.float32), equal_nan=True)
    # the relief scene's ground truth (its backdrop at -50 mm, the head's tip at 35 mm), exact by construction
    assert -50.5 < np.nanmin(depth) and np.nanmax(depth) < 35.5  # backdrop and the head's tip
