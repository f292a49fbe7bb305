"""Every kind of TIFF sac writes, read back with plain tifffile (no imagecodecs): the pixel
size, unit, axes and z-spacing match the run's calibration and parameters; camera frames keep
their raw codes and say their bit depth; each output folder's made-by.json describes it."""

import json

import numpy as np
import pytest
import tifffile

from engine.devices.simulated import SimulatedBench
from engine.sim.load import make_renderer
from engine.sessions.reader import iter_frames, open_session

RIG = "demo"


@pytest.fixture(scope="module")
def ref_px_mm():
    return SimulatedBench(RIG, "screen", seed=0).calibration_truth().ref_px_mm


@pytest.fixture(scope="module")
def runs(readme_run):
    """The folders README.md's commands wrote (run once per test run for tests/test_readme.py,
    which checks each exit code): among them simulate (sim), demo (demo), acquire (session),
    reconstruct (recon) and sweep (sweep, --depths=-6:6:6), all on the demo rig."""
    folder, results = readme_run
    failed = [r.args[-1] for r in results if r.returncode != 0]
    assert not failed, failed
    return folder / "out"


def ij(path) -> tuple[tifffile.TiffFile, dict]:
    tif = tifffile.TiffFile(str(path))
    return tif, tif.imagej_metadata or {}


def pixel_mm(tif) -> float:
    num, den = tif.pages[0].tags["XResolution"].value
    return den / num


def test_no_file_needs_a_codec_and_none_is_compressed(runs):
    tiffs = sorted(runs.rglob("*.tif")) + sorted(runs.rglob("*.tiff"))
    assert len(tiffs) > 20
    for path in tiffs:
        with tifffile.TiffFile(str(path)) as tif:
            assert all(p.compression == 1 for p in tif.pages), path  # 1: none
            tif.asarray()


@pytest.mark.parametrize("folder", ["demo", "recon"])
def test_result_images_carry_pixel_size_on_the_reference_plane(runs, ref_px_mm, folder):
    for path in sorted((runs / folder).glob("*.tif")):
        tif, meta = ij(path)
        with tif:
            assert tif.series[0].axes == "YX" and tif.series[0].dtype == np.float32
            assert meta["unit"] == "mm"
            # the pixel size through the TIFF's resolution tag: float32 rounding only, by construction
            assert pixel_mm(tif) == pytest.approx(ref_px_mm, rel=1e-6)


def test_sweep_stack_has_z_spacing_origin_and_pixel_size(runs, ref_px_mm):
    for name in ("stack.tif", "stack-sap.tif"):
        tif, meta = ij(runs / "sweep" / name)
        with tif:
            assert tif.series[0].axes == "ZYX" and tif.series[0].shape[0] == 3
            assert meta["unit"] == "mm" and meta["spacing"] == pytest.approx(6.0)
            assert -meta["zorigin"] * meta["spacing"] == pytest.approx(-6.0)  # first slice depth
            # float32 rounding of the resolution tag, as above
            assert pixel_mm(tif) == pytest.approx(ref_px_mm, rel=1e-6)
    for name in ("depth-map.tif", "confidence.tif"):
        tif, meta = ij(runs / "sweep" / name)
        with tif:
            # float32 rounding of the resolution tag, as above
            assert tif.series[0].axes == "YX" and pixel_mm(tif) == pytest.approx(ref_px_mm, rel=1e-6)
    depth = tifffile.imread(str(runs / "sweep" / "depth-map.tif"))
    have = np.isfinite(depth)
    assert have.any() and np.all((depth[have] >= -6) & (depth[have] <= 6))


def test_camera_frames_keep_raw_codes_and_record_bit_depth(runs):
    bench = make_renderer(RIG, "soldier", seed=0)
    fmt = bench.rig.projector_format
    truth = bench.render(np.full(fmt.array_shape, fmt.max_value, fmt.dtype))[0]
    tif, meta = ij(runs / "sim" / "camera.tif")
    with tif:
        assert tif.series[0].dtype == np.uint16 and meta["bit_depth"] == 12 and meta["max"] == 4095
        assert np.array_equal(tif.asarray(), truth)
    session = open_session(runs / "session")
    step, frame = next(iter(iter_frames(session)))
    files = sorted((runs / "session").rglob(f"{step.name}.tif*"))
    tif, meta = ij(files[0])
    with tif:
        assert meta["bit_depth"] == 12 and np.array_equal(tif.asarray(), frame[0])
        # 12-bit codes by construction
        assert tif.asarray().max() <= 4095


@pytest.mark.parametrize("folder", ["sim", "demo", "recon", "sweep"])
def test_each_output_folder_has_a_sidecar_of_what_made_it(runs, folder, ref_px_mm):
    doc = json.loads((runs / folder / "made-by.json").read_text())
    assert doc["made_by"]["command"].startswith("sac ")
    files = doc["files"]
    tiffs = {p.name for p in (runs / folder).glob("*.tif")}
    assert tiffs and tiffs <= set(files)
    # only what stays: '.sac-lock' was listed, a file gone when the command ends (issue 23)
    assert set(files) == {p.name for p in (runs / folder).iterdir()
                          if (p.is_file() or p.name.endswith(".ome.zarr")) and p.name != "made-by.json"}
    for name in tiffs:
        if folder != "sim":
            assert files[name]["pixel_mm"] == pytest.approx(ref_px_mm, rel=1e-6)
    if folder == "sweep":
        assert files["stack.tif"]["z_spacing_mm"] == 6.0 and doc["parameters"]["depths"] == "-6:6:6"
        store = runs / folder / "sweep.ome.zarr"                  # a volume store: its total size
        assert files["sweep.ome.zarr"] == {
            "format": "OME-Zarr", "bytes": sum(p.stat().st_size for p in store.rglob("*") if p.is_file())}
