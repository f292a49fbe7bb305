"""The fuzzer over the surfaces issue 21 found outside the hardened core: calibration-plan
manifests (documents and files), image files (headers, cut and damaged files, camera RAW),
bench timing and live options. Each case is accepted and valid, or refused in one line;
never another exception, never a hang, nothing left behind."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import struct

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from engine.storage.limits import MAX_IMAGE_PX, MAX_SIDE_PX, MAX_RETRIES, MAX_SETTLE_S, MAX_TIMEOUT_S

from bench.test_plan_manifest import small_manifest
from fuzz.harness import FUZZ, all_finite, cli_parser, run_case
from fuzz.test_fuzz_documents import plausible_or_hostile
from fuzz.mutate import file_bytes, hostile, mutated
from storage.bombs import encoded

PLAN = small_manifest()


def _valid_plan(plan):
    assert all_finite(plan["options"]) and plan["camera"]["base_exposure_s"] > 0
    assert sum(len(g["frames"]) for g in plan["groups"]) == plan["frames"]
    assert all(0 < d for d in plan["options"]["depths_mm"])


@FUZZ
@given(data=st.data())
def test_calibration_plan_documents(data):
    from engine.bench.plan_manifest import check_calibration_plan

    doc = data.draw(mutated(PLAN))
    run_case("plan manifest", lambda: check_calibration_plan(doc, source="fuzz"), _valid_plan)


@FUZZ
@given(raw=file_bytes(PLAN))
def test_calibration_plan_files(tmp_path_factory, raw):
    from engine.bench.plan_manifest import read_calibration_plan

    folder = tmp_path_factory.mktemp("plan")
    (folder / "manifest.json").write_bytes(raw)
    run_case("plan manifest file", lambda: read_calibration_plan(folder), _valid_plan)
    assert os.listdir(folder) == ["manifest.json"]


_RAMP = (np.arange(24 * 40) % 251).astype(np.uint8).reshape(24, 40)
WHOLE = {".png": encoded(_RAMP, ".png"), ".jpg": encoded(_RAMP, ".jpg"),
         ".tiff": encoded(_RAMP, ".tiff"),
         ".png16": encoded((_RAMP.astype(np.uint16) * 257), ".png")}
# where each format keeps its size: PNG IHDR width/height, TIFF's first IFD entries' values
SIZE_AT = {".png": [(16, ">I"), (20, ">I")], ".png16": [(16, ">I"), (20, ">I")]}


@st.composite
def image_files(draw):
    kind = draw(st.sampled_from(sorted(WHOLE)))
    data = bytearray(WHOLE[kind])
    damage = draw(st.sampled_from(["none", "cut", "byte", "size", "size", "garbage", "jpeg-size"]))
    if damage == "cut":
        data = data[:draw(st.integers(0, len(data) - 1))]
    elif damage == "byte":
        at = draw(st.integers(0, len(data) - 1))
        data[at] = draw(st.integers(0, 255))
    elif damage == "size" and kind in SIZE_AT:
        for offset, fmt in SIZE_AT[kind]:
            data[offset:offset + 4] = struct.pack(fmt, draw(st.sampled_from(
                [0, 1, 40, 24, 16384, 16385, 100000, 2**31 - 1, 2**32 - 1])))
    elif damage == "jpeg-size" and kind == ".jpg":
        at = bytes(data).index(b"\xff\xc0")
        data[at + 5:at + 9] = struct.pack(">HH", draw(st.integers(0, 65535)), draw(st.integers(0, 65535)))
    elif damage == "garbage":
        data = bytearray(draw(st.binary(max_size=300)))
    return kind, bytes(data)


@FUZZ
@given(case=image_files())
def test_image_files(tmp_path_factory, case):
    from engine.storage.images import image_header, read_image

    kind, data = case
    folder = tmp_path_factory.mktemp("image")
    path = folder / f"capture{kind[:4]}"
    path.write_bytes(data)

    def valid(image):
        header = image_header(data, label="x")
        assert image.shape[:2] == header.shape_rc
        # the reader's limits (engine/storage), by construction: not a measured figure
        assert max(image.shape[:2]) <= MAX_SIDE_PX and image.shape[0] * image.shape[1] <= MAX_IMAGE_PX

    run_case("image file", lambda: read_image(path, what="camera"), valid)
    assert os.listdir(folder) == [path.name]


@FUZZ
@given(data=st.data())
def test_raw_files(shared_data, tmp_path_factory, data):
    """Camera RAW cut short or damaged (LibRawIOError was a traceback)."""
    from engine.devices.raw_linear import decode_raw_linear

    raw = bytearray((shared_data / "raw-kodak-dc50/RAW_KODAK_DC50.KDC").read_bytes())
    damage = data.draw(st.sampled_from(["cut", "cut", "byte", "none"]))
    if damage == "cut":
        raw = raw[:data.draw(st.integers(0, len(raw) - 1))]
    elif damage == "byte":
        at = data.draw(st.integers(0, min(len(raw) - 1, 4096)))
        raw[at] = data.draw(st.integers(0, 255))
    folder = tmp_path_factory.mktemp("raw")
    path = folder / "capture.kdc"
    path.write_bytes(bytes(raw))

    def valid(image):
        assert image.ndim == 2 and image.size and np.isfinite(image).all()

    run_case("RAW file", lambda: decode_raw_linear(path), valid)
    assert os.listdir(folder) == ["capture.kdc"]


@FUZZ
@given(timing=st.fixed_dictionaries({}, optional={
    "settle_s": plausible_or_hostile(st.floats(0, 2)),
    "capture_timeout_s": plausible_or_hostile(st.floats(0.1, 30)),
    "present_timeout_s": plausible_or_hostile(st.floats(0.1, 30)),
    "max_retries": plausible_or_hostile(st.integers(0, 10))}),
    camera=st.fixed_dictionaries({}, optional={
        "exposure_s": plausible_or_hostile(st.floats(1e-4, 1)),
        "gain": plausible_or_hostile(st.floats(0, 24))}),
    seed=plausible_or_hostile(st.integers(0, 9)))
def test_bench_timing(timing, camera, seed):
    """A bench's timing, camera controls and seed: bounded as the command line's options are
    (max_retries 1e9 retried for ever, settle_s 1e9 hung sac sweep, seed -5 was shown)."""
    from engine.acquisition.sequencer import AcquisitionOptions
    from engine.bench.devices import acquisition_options
    from engine.bench.schema import bench_from_dict

    doc = {"schema": "sac-bench", "schema_version": 1, "rig": "demo",
           "projector": {"adapter": "simulated"}, "camera": {"adapter": "simulated", **camera},
           "timing": timing, "simulation": {"scene": "soldier", "seed": seed}}

    def valid(spec):
        t = spec.timing
        assert 0 <= t.settle_s <= MAX_SETTLE_S and 0 < t.capture_timeout_s <= MAX_TIMEOUT_S
        assert 0 < t.present_timeout_s <= MAX_TIMEOUT_S and 0 <= t.max_retries <= MAX_RETRIES
        assert isinstance(acquisition_options(spec), AcquisitionOptions)
        # the option's range (a 32-bit seed) by construction: not a measured figure
        assert 0 <= spec.simulation["seed"] < 2**32

    run_case("bench timing", lambda: bench_from_dict(doc, where="fuzz"), valid)


def _option(flag, values):
    return st.one_of(st.just([]), st.sampled_from(values).map(lambda v: [flag, str(v)]))


@FUZZ
@given(words=st.tuples(
    _option("--trials", [4, 4, 4, 8, 8, 16, 4096, 0, -1, "nan", "x"]),
    _option("--window", [8, 8, 16, 16, 32, 20, 4096, 65536, 0]),
    _option("--frames", [1, 4, 8, 40, 96, 10**7, 0]),
    _option("--every", [1, 2, 4, 10**6, 0]),
    _option("--ring", [0, 3, 32, 100000, -1]),
    _option("--bin", [1, 2, 3]),
    _option("--rate-hz", [100, 1e-300, "inf", 1e6]),
    _option("--video-fps", [10, 0, "nan", 1e9]),
    st.lists(st.sampled_from(["5@3", "-5@3", "12@64", "5000@20", "5@100000", "x@1", "5@-1",
                              "nan@3", "inf@3", "1e400@2", "5", "@"]), max_size=3),
    st.sampled_from([[], ["--save-ring", "ring"]]),
    st.sampled_from([[], ["--dlp", "dlpc900"], ["--sums", "class"]])))
def test_live_options(tmp_path_factory, words):
    """sac live's options through the parser and every check made before the bench is built,
    then the memory plan against the demo rig: accepted options fit the limits."""
    from engine.cli.live_cmd import preflight
    from engine.errors import SacError
    from engine.live.memory import live_memory_bytes

    folder = tmp_path_factory.mktemp("live")
    *options, aims, ring, extra = words
    argv = ["live", *[w for o in options for w in o], *[w for a in aims for w in ("--aim", a)],
            *[str(folder / w) if w == "ring" else w for w in ring], *extra, "--out", str(folder / "out")]

    def parse_and_check():
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            try:
                args = cli_parser().parse_args(argv)
            except SystemExit:
                raise SacError(err.getvalue().strip().splitlines()[-1]) from None
        aims = preflight(args)
        return args, aims

    def valid(result):
        args, aims = result
        assert args.window % args.trials == 0 and args.frames >= args.window
        # the options' ranges by construction: not a measured figure
        assert all(0 <= t < args.frames and abs(d) <= 1e5 for t, d in aims.items())
        assert not args.save_ring or args.ring > 0
        assert live_memory_bytes(CALIBRATION, patterns=args.trials, window=args.window,
                                 ring=args.ring, bin_factor=args.bin, sums=args.sums) > 0

    run_case("live options", parse_and_check, valid)
    assert os.listdir(folder) == []


from fuzz.test_fuzz_documents import CALIBRATION as _CAL_DICT  # noqa: E402
from engine.calib.structure import Calibration  # noqa: E402

CALIBRATION = Calibration.from_dict(_CAL_DICT)
