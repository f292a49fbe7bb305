"""Bench files: the shipped simulated bench, strict fields, and ``sac bench check``'s figures."""

import json
import subprocess
import sys

import numpy as np
import pytest

from engine.bench.check import check_bench
from engine.bench.devices import BenchFormats
from engine.bench.schema import bench_from_specs, load_bench, save_bench
from engine.acquisition.frame_id import FrameIdSpec, patch_as_seen
from engine.base.frames import FrameFormat
from engine.base.ports import CapturedFrame, Presented
from engine.errors import SacError


def sac(*argv, cwd=None):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *map(str, argv)],
                          capture_output=True, text=True, cwd=cwd)


def test_the_shipped_simulated_bench_is_a_bench_file_and_round_trips(tmp_path):
    spec = load_bench("simulated")
    assert spec.simulated and spec.rig == "demo" and spec.simulation == {"scene": "soldier", "seed": 0}
    save_bench(tmp_path / "copy.json", spec)
    again = load_bench(tmp_path / "copy.json")
    assert again.to_dict() == spec.to_dict()


def test_the_capture_check_of_a_bench_file_reaches_the_acquisition_options(tmp_path):
    """ "verify" (how captures are checked; default auto) round-trips and becomes the
    sequencer's option, which an explicit choice overrides."""
    from dataclasses import replace

    from engine.bench.devices import acquisition_options

    assert load_bench("simulated").verify == "auto"
    assert acquisition_options(load_bench("simulated")).verify == "auto"
    spec = replace(load_bench("simulated"), verify="brightness")
    save_bench(tmp_path / "b.json", spec)
    again = load_bench(tmp_path / "b.json")
    assert again.verify == "brightness" and again.to_dict()["verify"] == "brightness"
    assert acquisition_options(again).verify == "brightness"
    assert acquisition_options(again, verify="none").verify == "none"


@pytest.mark.parametrize("change,message", [
    (lambda d: d["camera"].update(exposure=0.1), "field 'camera.exposure' is not known"),
    (lambda d: d["timing"].update(settle_s="fast"), "field 'timing.settle_s' must be a number"),
    (lambda d: d["projector"].update(adapter="hdmi"), "field 'projector.adapter' must be one of"),
    (lambda d: d.update(schema_version=7), "schema_version 7 is newer"),
    (lambda d: d["camera"].update(adapter="pylon"), "the simulated bench provides both devices"),
    (lambda d: d["projector"].update(response={"gamma": -2}), "field 'projector.response.gamma' must be"),
    (lambda d: d["projector"].update(response="sRGB"), "field 'projector.response' must be \"linear\""),
    (lambda d: d["projector"].update(response={"codes": [0, 255, 128], "linear": [0, 1, 0.5]}),
     "field 'projector.response.codes' must be increasing"),

    (lambda d: d.update(verify="card"), "field 'verify' must be one of auto, frame-id"),
])
def test_a_wrong_field_is_one_line_naming_it_exit_2(tmp_path, change, message):
    doc = load_bench("simulated").to_dict()
    change(doc)
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    result = sac("bench", "show", tmp_path / "bad.json")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert message in result.stderr and result.stderr.count("\n") == 1, result.stderr


def test_the_projector_response_of_the_bench_file_wins_and_is_recorded(tmp_path):
    """A stated response round-trips, replaces the calibration's own where the response is
    applied (grey levels pre-distorted to be linear in light), and the session records it."""
    from dataclasses import replace

    from engine.bench.devices import bench_calibration
    from engine.calib.io import save_calibration
    from engine.calib.radiometric import gamma_response, projector_response_of
    from engine.cli.main import main
    from engine.pipeline.products import linear_light_codes
    from engine.sessions.reader import open_session

    def light_codes(calibration):  # the codes that make light 0.25 of full white
        return float(linear_light_codes(np.array([0.25, 1.0]), calibration)[0])

    doc = load_bench("simulated").to_dict()
    doc["projector"]["response"] = {"gamma": 2.0}
    doc["simulation"]["scene"] = "screen"  # loads in a second (the soldier takes five)
    (tmp_path / "b.json").write_text(json.dumps(doc))
    spec = load_bench(tmp_path / "b.json")
    save_bench(tmp_path / "copy.json", spec)
    assert load_bench(tmp_path / "copy.json").to_dict() == spec.to_dict() == {**doc}
    assert light_codes(bench_calibration(spec)) == pytest.approx(0.5, abs=1e-4)  # 0.25 ** (1/2)
    # a calibration that measured gamma 1.5: the bench's gamma 2 wins; without one, its own
    measured = bench_calibration(load_bench("simulated"))
    measured = replace(measured, radiometry={**measured.radiometry,
                                             "projector": gamma_response(1.5).to_json()})
    save_calibration(tmp_path / "calib.json", measured)
    with_calib = replace(spec, calibration=str(tmp_path / "calib.json"))
    assert light_codes(bench_calibration(with_calib)) == pytest.approx(0.5, abs=1e-4)
    own = replace(with_calib, projector=replace(spec.projector, settings={}))
    assert light_codes(bench_calibration(own)) == pytest.approx(0.25 ** (1 / 1.5), abs=1e-4)
    linear = replace(with_calib, projector=replace(spec.projector, settings={"response": "linear"}))
    assert projector_response_of(bench_calibration(linear)) is None
    assert light_codes(bench_calibration(linear)) == pytest.approx(0.25)
    # an acquisition on the bench records the stated response and uses it
    out = tmp_path / "session"
    assert main(["acquire", "--bench", str(tmp_path / "b.json"), "--pattern", "sinuous",
                 "--trials", "1", "--out", str(out), "--quiet"]) == 0
    session = open_session(out)
    assert session.manifest["acquisition"]["devices"]["bench"]["projector"]["response"] == {"gamma": 2.0}
    assert session.calibration.radiometry["projector_source"] == f"bench {spec.name!r}"
    assert light_codes(session.calibration) == pytest.approx(0.5, abs=1e-4)


def test_bench_new_then_show_a_real_bench_with_relative_calibration(tmp_path):
    result = sac("bench", "new", "lab.json", "--projector", "fullscreen:HDMI-1", "--camera",
                 "pylon:40012345", "--pixel-format", "Mono12", "--exposure-s", "0.02",
                 "--calib", "calib.json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    spec = load_bench(tmp_path / "lab.json")
    assert spec.camera.settings == {"device": "40012345", "pixel_format": "Mono12", "exposure_s": 0.02}
    assert spec.calibration_path == str(tmp_path / "calib.json")  # relative to the bench file
    assert sac("bench", "new", "lab.json", cwd=tmp_path).returncode == 2  # no silent overwrite


def test_bench_check_on_the_simulated_bench_prints_what_it_measured(tmp_path):
    result = sac("bench", "check", "simulated", "--cards", "4", "--json", tmp_path / "check.json")
    assert result.returncode == 0, result.stderr
    assert "camera frames: 1152x1152 px (cols x rows), uint16, 12 bits" in result.stdout
    assert "4 of 4 seen; 0 late" in result.stdout
    report = json.loads((tmp_path / "check.json").read_text())
    assert report["recommended_settle_s"] == 0.0 and report["bit_depth"] == 12
    assert report["camera"]["pixel_format"] == "Mono12"


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class _LaggingBench:
    """A projector and a camera that sees a frame only ``lag_s`` after it was presented;
    each capture takes ``period_s`` of the fake clock."""

    def __init__(self, fmt_p, fmt_c, spec, clock, *, lag_s, period_s):
        self.fmt_p, self.fmt_c, self.spec, self.clock = fmt_p, fmt_c, spec, clock
        self.lag_s, self.period_s = lag_s, period_s
        self.shown = []  # (time, frame)
        self.frame_shape, self.frame_dtype = fmt_p.array_shape, np.uint8

    def show(self, frame, *, frame_id):
        self.shown.append((self.clock.t, frame.copy()))
        return Presented(frame_id, self.clock.t)

    def capture(self, *, timeout_s=5.0):
        start = self.clock.t
        visible = [f for t, f in self.shown if t + self.lag_s <= start]
        image = np.zeros(self.fmt_c.array_shape, np.uint16)
        if visible:
            patch_as_seen(visible[-1], self.spec, image[0], gain=16.0)
        self.clock.t += self.period_s
        return CapturedFrame(image, self.clock.t, 0.01)


def test_check_counts_late_frames_and_recommends_the_settle_that_avoids_them():
    frame_id = {"projector_rc": [48, 8, 12, 80], "camera_rc": [46, 4, 12, 72], "bits": 10}
    fmt_p, fmt_c = FrameFormat(1, (64, 96), "uint8"), FrameFormat(1, (60, 80), "uint16", 1, 4095)
    clock = _Clock()
    bench = _LaggingBench(fmt_p, fmt_c, FrameIdSpec.from_dict(frame_id), clock,
                          lag_s=0.035, period_s=0.010)
    report = check_bench(bench, bench, BenchFormats(fmt_p, fmt_c, frame_id), cards=5, burst=3,
                         clock=clock)
    # captures start 0, 10, 20, 30, 40 ms after each card: four still show the card before
    # (the first card: nothing readable), the fifth shows it, 50 ms after it was presented
    assert report.ok and report.seen == 5
    assert report.stale == 4 * 4 and report.unreadable == 4 and report.mismatched == 0
    assert report.latencies_s == pytest.approx([0.05] * 5)
    assert report.recommended_settle_s == pytest.approx(0.050)  # 40 ms needed, +25 %
    assert report.bit_depth == 12


def test_calibration_stations_give_each_frame_the_bench_settle_time():
    from engine.bench.stations import operator_stations

    clock = _Clock()
    asked = []

    class Projector:
        frame_shape, frame_dtype = (1, 4, 4), np.uint8

        def open(self):
            pass

        def show(self, frame, *, frame_id):
            return Presented(frame_id, clock.t)

        def close(self):
            pass

    class Camera:
        def open(self):
            pass

        def close(self):
            pass

    import engine.bench.stations as stations

    slept = []
    real_sleep = stations.time.sleep
    stations.time.sleep = slept.append
    try:
        devices_at = operator_stations(Projector(), Camera(), lambda *a: asked.append(a[:2]),
                                       settle_s=0.04)
        for surface, depth in (("screen", 0.0), ("screen", 0.0), ("board", 40.0)):
            projector, _ = devices_at(surface, depth)
            projector.show(np.zeros((1, 4, 4), np.uint8), frame_id=1)
    finally:
        stations.time.sleep = real_sleep
    assert asked == [("screen", 0.0), ("board", 40.0)] and slept == [0.04] * 3


def test_calibration_frames_on_real_devices_are_checked_and_late_ones_taken_again():
    """The lagging bench with no settle time: the procedure's flat frames get the id on the
    card, captures still showing the previous frame are retaken; the card's own Gray code is
    left unstamped."""
    from engine.bench.stations import operator_stations
    from engine.calib.procedure import flat_frame, shoot

    frame_id = {"projector_rc": [48, 8, 12, 80], "camera_rc": [46, 4, 12, 72], "bits": 10}
    fmt_p, fmt_c = FrameFormat(1, (64, 96), "uint8"), FrameFormat(1, (60, 80), "uint16", 1, 4095)
    clock = _Clock()
    bench = _LaggingBench(fmt_p, fmt_c, FrameIdSpec.from_dict(frame_id), clock, lag_s=0.035,
                          period_s=0.010)
    bench.open = bench.close = lambda: None
    devices_at = operator_stations(bench, bench, lambda *a: None, frame_id=frame_id)
    projector, camera = devices_at("screen", 0.0)
    ids = iter(range(7, 100))
    caps = shoot(projector, camera, np.concatenate([flat_frame(fmt_p, 0), flat_frame(fmt_p, 200)]), ids)
    spec = FrameIdSpec.from_dict(frame_id)
    from engine.acquisition.frame_id import decode_frame_id

    assert [decode_frame_id(c[0], spec) for c in caps] == [7, 8]
    assert projector.retaken == 4 + 4  # 4 captures of each frame came too early (35 ms lag)
    card = np.zeros(fmt_p.array_shape, np.uint8)
    card[0, 48:60, 8:88] = np.arange(80, dtype=np.uint8)  # a pattern on the card: not stamped
    projector.show(card, frame_id=9)
    assert projector.expected is None and (bench.shown[-1][1] == card).all()
