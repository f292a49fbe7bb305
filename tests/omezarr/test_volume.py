"""Volume stores (``engine.omezarr``): what is written comes back bit for bit at physical
scale, the OME-Zarr tools accept it, and anything that is not ours is refused in one line."""

import os

import numpy as np
import pytest

from engine.errors import SacError
from engine.omezarr.pyramid import halved, level_count
from engine.omezarr.read import open_volume
from engine.omezarr.write import Grid, VolumeWriter, staging_path

DEPTHS = (-6.0, -3.0, 0.0, 3.0)
PX_MM = 0.3
SHAPE = (130, 140)   # not a power of two: the halved levels drop an odd row or column


def _stack(seed=0):
    rng = np.random.default_rng(seed)
    stack = rng.normal(0.2, 0.3, (len(DEPTHS), *SHAPE)).astype(np.float32)
    stack[:, :10] = np.nan                                  # nothing lit
    stack[0, 20, :4] = [-1e-3, np.inf, -0.0, 1e30]          # kept as written
    return stack


def _write(path, stack, depth):
    with VolumeWriter(path, kind="sweep", attrs={"note": "test"}) as writer:
        writer.create("", Grid(PX_MM, SHAPE, DEPTHS), label="cross-sections", values="C / F")
        writer.create("depth-map", Grid(PX_MM, SHAPE), label="depth map", values="depth mm")
        writer.write("", stack)
        writer.write("depth-map", depth)
        return writer.commit()


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    stack = _stack()
    depth = np.where(np.isfinite(stack[1]), stack[1] * 10, np.nan).astype(np.float32)
    path = _write(tmp_path_factory.mktemp("vol") / "v.ome.zarr", stack, depth)
    return path, stack, depth


def test_values_come_back_bit_for_bit_with_their_physical_axes(store):
    path, stack, depth = store
    volume = open_volume(path)
    assert volume.kind == "sweep" and volume.attrs["note"] == "test"
    root, dmap = volume.images[""], volume.images["depth-map"]
    assert np.array_equal(root.read().view(np.uint32), stack.view(np.uint32))
    assert np.array_equal(dmap.read().view(np.uint32), depth.view(np.uint32))
    assert root.axes == ("z", "y", "x") and dmap.axes == ("y", "x")
    # z: the depth step from the first depth; y, x: the reference pixel, 0 at the grid centre
    assert root.scale == (3.0, PX_MM, PX_MM)
    assert root.translation == pytest.approx((-6.0, -(SHAPE[0] - 1) / 2 * PX_MM,
                                              -(SHAPE[1] - 1) / 2 * PX_MM))
    assert dmap.scale == (PX_MM, PX_MM) and dmap.translation == root.translation[1:]


def test_levels_halve_with_a_nan_aware_mean_and_keep_the_pixel_centres(store):
    path, stack, _ = store
    root = open_volume(path).images[""]
    assert len(root.levels) == level_count(SHAPE) == 2       # 130 -> 65 (>= 64), not 32
    level1 = root.read(1)
    assert level1.shape == (len(DEPTHS), 65, 70)
    block = stack[2, 40:42, 50:52]
    # level 1 is the 2 x 2 block mean: float32 rounding only, by construction
    assert level1[2, 20, 25] == pytest.approx(block.mean(), rel=1e-6)
    assert np.all(np.isnan(level1[:, :5]))                    # all four NaN -> NaN
    partly = np.array([[np.nan, 1.0], [3.0, np.nan]], np.float32)
    assert halved(partly)[0, 0] == 2.0                        # the mean of what was measured
    # level 1's pixel (0, 0) is centred between level 0's pixels 0 and 1 of that axis
    import zarr
    meta = zarr.open_group(str(path), mode="r").attrs["ome"]["multiscales"][0]["datasets"]
    scale1, shift1 = (t[k] for t, k in zip(meta[1]["coordinateTransformations"],
                                           ("scale", "translation")))
    assert scale1 == [3.0, 2 * PX_MM, 2 * PX_MM]
    assert shift1[1] == pytest.approx(root.translation[1] + PX_MM / 2)


def test_ome_zarr_tools_accept_every_image(store):
    import zarr
    from ome_zarr.io import parse_url
    from ome_zarr.reader import Reader
    from ome_zarr_models import open_ome_zarr

    path, stack, _ = store
    group = zarr.open_group(str(path), mode="r")
    for image in (group, group["depth-map"]):
        model = open_ome_zarr(image)                          # raises unless a valid image
        axes = model.attributes.ome.multiscales[0].axes
        assert all(a.unit == "millimeter" and a.type == "space" for a in axes)
    node = next(iter(Reader(parse_url(str(path)))()))
    assert node.data[0].shape == stack.shape


def test_a_store_that_is_not_ours_is_refused_in_one_line(tmp_path):
    import zarr

    other = tmp_path / "other.ome.zarr"
    group = zarr.open_group(str(other), mode="w")
    group.create_array("0", shape=(4, 4), dtype="float32")
    with pytest.raises(SacError, match="not one written by sac"):
        open_volume(other)
    with pytest.raises(SacError, match="not a volume store written by sac"):
        VolumeWriter(other, kind="sweep")
    (tmp_path / "plain").mkdir()
    with pytest.raises(SacError, match="not a zarr v3 store"):
        open_volume(tmp_path / "plain")


def test_damaged_or_linked_stores_are_refused(store, tmp_path):
    import shutil

    path, _, _ = store
    copy = tmp_path / "copy.ome.zarr"
    shutil.copytree(path, copy)
    meta = copy / "depth-map" / "0" / "zarr.json"
    meta.write_text(meta.read_text().replace('"float32"', '"float64"'))
    with pytest.raises(SacError, match="data_type"):
        open_volume(copy)
    shutil.rmtree(copy)
    shutil.copytree(path, copy)
    os.symlink("/etc/passwd", copy / "depth-map" / "0" / "c" / "x")
    with pytest.raises(SacError, match="holds a link"):
        open_volume(copy)


def test_a_failed_write_leaves_nothing_and_an_older_store_untouched(store, tmp_path):
    path, stack, depth = store
    target = tmp_path / "v.ome.zarr"
    _write(target, stack, depth)
    before = sorted(p.relative_to(target) for p in target.rglob("*"))
    with pytest.raises(SacError):
        with VolumeWriter(target, kind="sweep") as writer:
            writer.create("", Grid(PX_MM, SHAPE, DEPTHS), values="C / F")
            writer.write("", stack[:2])                          # the wrong shape
    assert not staging_path(target).exists()
    assert sorted(p.relative_to(target) for p in target.rglob("*")) == before
    assert np.array_equal(open_volume(target).images[""].read().view(np.uint32),
                          stack.view(np.uint32))
    assert sorted(os.listdir(tmp_path)) == ["v.ome.zarr"]
