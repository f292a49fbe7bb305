"""``sac bench check``: open every device, show frame-id cards, capture them, measure.

For each card (the rig's frame-id code with a new id, on black) the camera captures until the
code it sees is the one shown: frames still showing the previous id are *late* (stale),
frames with no readable code *unreadable*, and any other id *mismatched*. The latency is from
presentation to the end of the first capture showing the card; the recommended settle time is
what would have made every first capture good: the latest start (after presentation) of a
first good capture that followed a stale one, with a 25 % margin. A burst of cards shown
back to back gives the presentation intervals (see ``engine.acquisition.timing``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from engine.acquisition.frame_id import FrameIdSpec, decode_frame_id, stamp_frame_id
from engine.acquisition.timing import describe, interval_summary, latency_summary
from engine.base.ports import DeviceError
from engine.errors import SacError

SETTLE_MARGIN = 1.25


@dataclass
class CheckReport:
    """What ``check_bench`` measured (JSON-ready through ``to_dict``)."""

    frame_shape: tuple = ()
    dtype: str = ""
    bit_depth: int | None = None
    max_code: int = 0
    cards: int = 0
    seen: int = 0
    stale: int = 0
    unreadable: int = 0
    mismatched: int = 0
    latencies_s: list = field(default_factory=list)
    settle_needed_s: list = field(default_factory=list)
    intervals: dict = field(default_factory=dict)
    problems: list = field(default_factory=list)
    camera: dict = field(default_factory=dict)
    # the last frame the camera gave (rows, cols[, 3]) as delivered: what the devices dialog
    # shows; not in to_dict (a report file stays small)
    frame: np.ndarray | None = field(default=None, repr=False)

    @property
    def recommended_settle_s(self) -> float:
        need = max(self.settle_needed_s, default=0.0)
        return math.ceil(round(need * SETTLE_MARGIN * 1000.0, 6)) / 1000.0  # whole ms, up

    @property
    def ok(self) -> bool:
        return not self.problems

    def to_dict(self) -> dict:
        return {"frame_shape": list(self.frame_shape), "dtype": self.dtype,
                "bit_depth": self.bit_depth, "max_code": self.max_code, "cards": self.cards,
                "seen": self.seen, "stale": self.stale, "unreadable": self.unreadable,
                "mismatched": self.mismatched, **latency_summary(self.latencies_s),
                "recommended_settle_s": self.recommended_settle_s, "presentation": self.intervals,
                "camera": self.camera, "problems": list(self.problems)}

    def lines(self) -> list[str]:
        rows, cols = self.frame_shape[1:3] if len(self.frame_shape) >= 3 else (0, 0)
        bits = f"{self.bit_depth} bits" if self.bit_depth else "bit depth unknown"
        out = [f"camera frames: {cols}x{rows} px (cols x rows), {self.dtype}, {bits}, "
               f"brightest code {self.max_code}",
               f"frame-id cards: {self.seen} of {self.cards} seen; {self.stale} late (still the "
               f"previous card), {self.unreadable} unreadable, {self.mismatched} mismatched",
               describe({**self.intervals, **latency_summary(self.latencies_s)}),
               f"recommended settle time: {self.recommended_settle_s:.3f} s"]
        if self.camera:
            out.insert(1, "camera controls: " + ", ".join(f"{k} {v}" for k, v in self.camera.items()))
        return out + [f"PROBLEM: {p}" for p in self.problems]


def _card(fmt, spec: FrameIdSpec, frame_id: int) -> np.ndarray:
    frame = np.zeros(fmt.array_shape, fmt.dtype)
    stamp_frame_id(frame, frame_id, spec)
    return frame


def check_bench(projector, camera, formats, *, cards: int = 10, burst: int = 30,
                max_captures: int = 20, capture_timeout_s: float = 5.0,
                clock=time.monotonic) -> CheckReport:
    """Measure an opened projector and camera with frame-id cards (see the module docstring).

    ``formats`` is a ``BenchFormats`` (frame formats and the frame-id card of the rig).
    """
    if not formats.frame_id:
        raise SacError("the rig has no frame-id card (frame_id_bits): sac bench check cannot "
                       "tell frames apart")
    spec = FrameIdSpec.from_dict(formats.frame_id)
    pf, cf = formats.projector_format, formats.camera_format
    report = CheckReport(cards=cards)
    report.camera = {k: getattr(camera, k) for k in ("pixel_format", "exposure_s", "gain", "trigger")
                     if getattr(camera, k, None) not in (None, "")}
    previous = None
    for k in range(1, cards + 1):
        frame_id = k % spec.modulus
        presented = projector.show(_card(pf, spec, frame_id), frame_id=frame_id)
        prev_bad_start = None
        for _ in range(max_captures):
            started = clock()
            try:
                captured = camera.capture(timeout_s=capture_timeout_s)
            except DeviceError as exc:
                report.problems.append(f"card {k}: {exc}")
                return report
            image = np.asarray(captured.image)
            stack = image if image.ndim >= 3 and image.shape[0] == cf.count else image[None]
            if not report.frame_shape:
                report.frame_shape, report.dtype = tuple(stack.shape), str(stack.dtype)
                report.bit_depth = captured.meta.get("bit_depth") or (
                    cf.white_level.bit_length() if cf.white_level else stack.dtype.itemsize * 8)
                if tuple(stack.shape) != tuple(cf.array_shape):
                    report.problems.append(f"camera gives frames {tuple(stack.shape)}, the rig "
                                           f"expects {tuple(cf.array_shape)}")
                    return report
            report.max_code = max(report.max_code, int(stack.max()))
            report.frame = stack[0]
            seen = decode_frame_id(stack[0], spec)
            if seen == frame_id:
                report.seen += 1
                report.latencies_s.append(captured.timestamp_s - presented.timestamp_s)
                if prev_bad_start is not None:
                    report.settle_needed_s.append(started - presented.timestamp_s)
                break
            prev_bad_start = started
            if seen is None:
                report.unreadable += 1
            elif previous is not None and seen == previous:
                report.stale += 1
            else:
                report.mismatched += 1
        else:
            report.problems.append(f"card {frame_id} was not seen in {max_captures} captures "
                                   "(is the card region lit and in focus?)")
            return report
        previous = frame_id
    stamps = [projector.show(_card(pf, spec, (cards + 1 + i) % spec.modulus),
                             frame_id=(cards + 1 + i) % spec.modulus).timestamp_s
              for i in range(burst)]
    report.intervals = interval_summary(stamps)
    return report


def check_bench_file(spec, *, cards: int = 10) -> tuple[CheckReport, list[str]]:
    """Open the devices of a ``BenchSpec``, run ``check_bench``, close them again.

    Returns the report and the camera's notes (controls it did not apply). What the devices
    dialog's Test button and ``sac bench check`` run.
    """
    from engine.bench.devices import bench_devices, bench_formats

    formats = bench_formats(spec)
    projector, camera = bench_devices(spec, formats)
    projector.open()
    try:
        camera.open()
        try:
            report = check_bench(projector, camera, formats, cards=cards,
                                 capture_timeout_s=spec.timing.capture_timeout_s)
        finally:
            camera.close()
    finally:
        projector.close()
    return report, list(getattr(camera, "notes", []))


def available_devices() -> dict:
    """What this machine offers: ``{"screens": [(name, (w, h))], "pylon": [serials and
    models] , "pylon_error": why none, or ""}`` (imports Qt for the screens). OpenCV cameras
    take seconds to probe: ``engine.devices.opencv_probe.probe_opencv_cameras``, off the GUI
    thread."""
    out = {"screens": [], "screens_error": "", "pylon": [], "pylon_error": ""}
    try:
        from engine.devices.fullscreen import available_screens

        out["screens"] = [(name, size) for name, size, _ in available_screens()]
    except SacError as exc:
        out["screens_error"] = str(exc)
    try:
        from engine.devices.pylon_camera import available_cameras

        out["pylon"] = available_cameras()
    except SacError as exc:
        out["pylon_error"] = str(exc)
    return out
