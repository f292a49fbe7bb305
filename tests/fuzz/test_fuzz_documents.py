"""The fuzzer over the document loaders: rig, scene, calibration, bench, pattern parameters
and the command line's numbers (issue 13). Every case is accepted and valid, or refused with
one ``SacError`` line; never another exception, never a hang, never a file left behind."""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from engine.calib.io import load_calibration, validate_calibration
from engine.rigs.build import build_rig
from engine.rigs.schema import load_rig_document, rig_from_dict
from engine.sim.load import texel_mm_for
from engine.sim.scene import build_scene, load_scene_document
from engine.sim.truth import calibration_from_truth

from fuzz.harness import FUZZ, all_finite, cli_parser, run_case
from fuzz.mutate import file_bytes, hostile, mutated

DEMO = build_rig(rig_from_dict(load_rig_document("demo")))
TEXEL_MM = texel_mm_for(DEMO)
RIGS = {name: load_rig_document(name) for name in ("demo", "array", "curved")}
SCENES = {name: load_scene_document(name) for name in ("soldier", "murky", "target")}
CALIBRATION = calibration_from_truth(DEMO).to_dict()


def _valid_rig(spec):
    rig = build_rig(spec)
    calibration = calibration_from_truth(rig)
    validate_calibration(calibration)
    assert all_finite(calibration.to_dict())


@FUZZ
@given(data=st.data())
def test_rig_documents(data):
    doc = data.draw(mutated(RIGS[data.draw(st.sampled_from(sorted(RIGS)))]))
    run_case("rig", lambda: rig_from_dict(doc, origin="fuzz.json"), _valid_rig)


@FUZZ
@given(raw=file_bytes(RIGS["demo"]))
def test_rig_files(tmp_path_factory, raw):
    from engine.rigs.schema import load_rig

    folder = tmp_path_factory.mktemp("rig")
    path = folder / "fuzz.json"
    path.write_bytes(raw)
    run_case("rig file", lambda: load_rig(path), _valid_rig)
    assert os.listdir(folder) == ["fuzz.json"]


def _valid_scene(scene):
    for obj in scene.objects:
        assert np.all(np.isfinite(obj.center_mm)) and np.all(np.isfinite(obj.albedo))
        # the reader's limit (engine/storage), by construction: not a measured figure
        assert obj.albedo.size <= 3 * 16_000_000


@FUZZ
@given(data=st.data())
def test_scene_documents(data):
    doc = data.draw(mutated(SCENES[data.draw(st.sampled_from(sorted(SCENES)))]))
    run_case("scene", lambda: build_scene(doc, DEMO.reference, texel_mm=TEXEL_MM), _valid_scene)


@FUZZ
@given(raw=file_bytes(CALIBRATION))
def test_calibration_files(tmp_path_factory, raw):
    folder = tmp_path_factory.mktemp("calib")
    path = folder / "calib.json"
    path.write_bytes(raw)

    def valid(calibration):
        assert all_finite(calibration.to_dict())
        # usable downstream, not only parsed: refocus to a tenth of the way to the devices
        # (a plane some device cannot see is refused there, in one line, which is fine too)
        from engine.errors import SacError

        try:
            moved = calibration.at_depth(0.1 * calibration.focal_distance_mm)
        except SacError as exc:
            assert "\n" not in str(exc)
            return
        assert all(np.isfinite(np.asarray(d.frame_from_ref)).all() for d in moved.projectors)

    run_case("calibration", lambda: load_calibration(path, rig_name="demo"), valid)
    assert os.listdir(folder) == ["calib.json"]


@FUZZ
@given(data=st.data())
def test_bench_files(tmp_path_factory, data):
    import json

    from engine.bench.schema import load_bench
    from engine.resources import resource_path

    base = json.loads(resource_path("benches", "simulated").read_text())
    folder = tmp_path_factory.mktemp("bench")
    path = folder / "bench.json"
    path.write_bytes(data.draw(file_bytes(base)))
    run_case("bench", lambda: load_bench(path))
    assert os.listdir(folder) == ["bench.json"]


PATTERN_FAMILIES = ("scan", "multispot", "pseudo-random", "permuted", "hadamard",
                    "random-tiles", "sinuous", "flood", "dark")
def plausible_or_hostile(plausible):
    """Mostly plausible values, so accepted cases are reached (and checked) too."""
    return st.one_of(plausible, plausible, plausible, hostile)


@FUZZ
@given(family=st.sampled_from(PATTERN_FAMILIES), shape=st.one_of(
           st.just((64, 96)), st.tuples(st.integers(-2, 300), st.integers(-2, 300)),
           st.sampled_from([(100000, 100000), (16384, 16384), (0, 5), (1, 1)]), hostile),
       trials=plausible_or_hostile(st.one_of(st.none(), st.integers(1, 40))),
       tile=plausible_or_hostile(st.integers(1, 32)),
       margin=plausible_or_hostile(st.integers(0, 4)),
       fill=plausible_or_hostile(st.floats(0.05, 0.95)),
       seed=plausible_or_hostile(st.integers(0, 100)))
def test_pattern_parameters(family, shape, trials, tile, margin, fill, seed):
    from engine.patterns import generate

    def valid(seq):
        lit, extract = seq.trial(0)
        assert lit.shape == tuple(seq.shape_rc) and extract.shape == lit.shape
        assert 0.0 <= seq.fill <= 1.0

    run_case("pattern parameters", lambda: generate(
        family, shape_rc=shape, trials=trials, tile_px=tile, margin_px=margin, fill=fill,
        seed=seed), valid)


@FUZZ
@given(data=st.data())
def test_recorded_pattern_parameters(data):
    """``from_params``: what a manifest's plan gives back on --resume and reconstruct."""
    from engine.patterns import generate
    from engine.patterns.sequence import from_params

    family = data.draw(st.sampled_from(PATTERN_FAMILIES))
    exact = family in ("scan", "multispot", "hadamard", "flood", "dark")
    params = generate(family, shape_rc=(64, 64), trials=None if exact else 8, tile_px=8,
                      margin_px=1, fill=0.5, seed=1).params
    doc = data.draw(mutated(params))

    def valid(seq):
        lit, _ = seq.trial(0)
        assert lit.shape == tuple(seq.shape_rc)

    run_case("recorded pattern", lambda: from_params(doc), valid)


def _options(parser, prefix=""):
    """(command, option action) of every option of every (nested) subcommand."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _options(sub, f"{prefix} {name}".strip())
        elif action.option_strings:
            yield prefix, action


def _numeric_options(parser):
    """(command, option, action) for every option with a checked numeric type."""
    for command, opt in _options(parser):
        if getattr(opt.type, "__name__", "") in ("number", "integer"):
            yield command, opt.option_strings[0], opt


def test_every_numeric_option_is_checked():
    from engine.cli.main import build_parser

    parser = build_parser()
    plain = [(command, a.option_strings[0]) for command, a in _options(parser)
             if a.type in (int, float)]
    assert plain == [], f"options parsed with plain int/float (NaN and inf pass): {plain}"
    assert len(list(_numeric_options(parser))) >= 30


@FUZZ
@given(data=st.data(), text=st.one_of(
    st.sampled_from(["nan", "NaN", "inf", "-inf", "1e309", "1e308", "-1", "0", "-0", "1e9",
                     "1000000000", "99999999999999999999", "0x10", "1_000", "", " ", "abc",
                     "3.5", "2", "1e-320"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**15, 10**15).map(str), st.text(max_size=5)))
def test_command_line_numbers(data, text):
    parser = cli_parser()
    command, option, action = data.draw(st.sampled_from(sorted(
        _numeric_options(parser), key=lambda t: (t[0], t[1]))), label="option")

    def parse():
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            try:
                return action.type(text)
            except argparse.ArgumentTypeError as exc:
                from engine.errors import SacError
                raise SacError(f"argument {option}: {exc}") from None

    def valid(value):
        assert isinstance(value, (int, float)) and math.isfinite(value), (command, option, value)

    run_case("command-line number", parse, valid)
