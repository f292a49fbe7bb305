"""Fake ports and a small rig for acquisition and session tests.

The fake camera sees the last frame the fake projector showed through a simple, known
transform (the projector's mirror region resized onto the camera's region, times a gain, plus
noise seeded by the frame's content) and sees the frame-id patch the same way, so every
captured frame has a ground truth computed independently of the sequencer. Faults can be
injected per capture number: "timeout", "dropped", "wrong-size", "stale", "mixed".
"""

from __future__ import annotations

import time
import zlib

import cv2
import numpy as np

from engine.acquisition.frame_id import FrameIdSpec, patch_as_seen
from engine.base.plan import Step
from engine.base.frames import FrameFormat
from engine.calib.structure import Calibration, VirtualDevice
from engine.base.ports import CapturedFrame, CaptureTimeout, DeviceError, Presented

PROJ_RC = (64, 96)
CAM_RC = (60, 80)
PROJ_REGION = (0, 0, 44, 96)
CAM_REGION = (0, 0, 44, 80)
FRAME_ID = {"projector_rc": [48, 8, 12, 80], "camera_rc": [46, 4, 12, 72], "bits": 10}
GAIN = 200.0  # camera counts per projector count


def make_calibration(*, frame_id: bool = True, proj_rc=PROJ_RC, cam_rc=CAM_RC) -> Calibration:
    H = np.eye(3)
    proj = VirtualDevice("p0", 0, PROJ_REGION, H, np.array([0.0, 0.0]))
    cam = VirtualDevice("c0", 0, CAM_REGION, H, np.array([0.0, 0.0]))
    return Calibration(rig_name="fake", ref_shape_rc=(44, 80), ref_px_mm=1.0,
                       focal_distance_mm=500.0, projectors=(proj,), cameras=(cam,),
                       projector_format=FrameFormat(1, tuple(proj_rc), "uint8"),
                       camera_format=FrameFormat(1, tuple(cam_rc), "uint16"),
                       source="simulator-truth", frame_id=dict(FRAME_ID) if frame_id else {})


def pattern_frames(seed: int, *, shape_rc=PROJ_RC, calibration: Calibration | None = None):
    """``frame_for_step`` for tests: random 8-px tiles per trial in the mirror region, stamped
    with the step's frame-id code when ``calibration`` has a patch (as ``PlanFrames`` does)."""
    from engine.acquisition.frame_id import spec_from_calibration, stamp_frame_id

    r0, c0, rows, cols = PROJ_REGION
    spec = None if calibration is None else spec_from_calibration(calibration)

    def frame_for_step(step: Step) -> np.ndarray:
        frame = np.zeros((1, *shape_rc), np.uint8)
        if step.kind == "floodlit":
            frame[0, r0:r0 + rows, c0:c0 + cols] = 255
        elif step.kind in ("trial", "coaxial"):
            rng = np.random.default_rng([seed, step.index])
            tiles = rng.random((-(-rows // 8), -(-cols // 8))) < 0.5
            lit = np.kron(tiles, np.ones((8, 8), bool))[:rows, :cols]
            frame[0, r0:r0 + rows, c0:c0 + cols] = lit * 255
        if spec is not None:
            stamp_frame_id(frame, step.frame_id, spec)
        return frame

    return frame_for_step


def camera_view(projector_frame: np.ndarray, spec: FrameIdSpec | None, *, seed: int = 0,
                shape_rc=CAM_RC, gain: float = GAIN, noise: float = 30.0) -> np.ndarray:
    """What the fake camera sees when ``projector_frame`` is shown (deterministic)."""
    image = np.zeros(shape_rc, np.uint16)
    r0, c0, rows, cols = PROJ_REGION
    scene = cv2.resize(projector_frame[0, r0:r0 + rows, c0:c0 + cols].astype(np.float32),
                       (CAM_REGION[3], CAM_REGION[2]), interpolation=cv2.INTER_AREA) * gain
    rng = np.random.default_rng([seed, zlib.crc32(projector_frame.tobytes())])
    scene = scene + rng.normal(0.0, noise, scene.shape) + 500.0
    image[:CAM_REGION[2], :CAM_REGION[3]] = np.clip(np.rint(scene), 0, 65535).astype(np.uint16)
    if spec is not None:
        patch_as_seen(projector_frame, spec, image, gain=gain)
    return image


class FakeProjector:
    """Records what it shows; tells the camera."""

    def __init__(self, calibration: Calibration, *, delay_s: float = 0.0, record: bool = True):
        self.frame_shape = calibration.projector_format.array_shape
        self.frame_dtype = np.dtype(calibration.projector_format.dtype)
        self.shown: list[int] = []
        self.current: np.ndarray | None = None
        self.previous: np.ndarray | None = None
        self.delay_s = delay_s
        self.record = record  # off for memory measurements: the list grows with N
        self.shows = 0
        self.opened = self.closed = False

    def open(self) -> None:
        self.opened = True

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        if self.delay_s:
            time.sleep(self.delay_s)
        if self.current is not None and not np.array_equal(self.current, frame):
            self.previous = self.current
        self.current = frame.copy()
        self.shows += 1
        if self.record:
            self.shown.append(frame_id)
        return Presented(frame_id, time.monotonic())

    def close(self) -> None:
        self.closed = True


class FakeCamera:
    """Returns ``camera_view`` of the projector's current frame; faults by capture number.

    ``faults`` maps a 1-based capture number to a fault kind, or is a callable
    ``(capture number) -> kind or None``. ``period_s`` makes each capture take that long
    (a camera running at 1 / period_s frames per second).
    """

    def __init__(self, projector: FakeProjector, calibration: Calibration, *, seed: int = 0,
                 faults=None, period_s: float = 0.0):
        self.projector = projector
        self.frame_shape = calibration.camera_format.array_shape
        spec = calibration.frame_id
        self.spec = FrameIdSpec.from_dict(spec) if spec else None
        self.seed = seed
        self.faults = faults or {}
        self.period_s = period_s
        self.exposure_s, self.gain = 0.01, 1.0
        self.captures = 0
        self.opened = self.closed = False

    def open(self) -> None:
        self.opened = True

    def fault(self, number: int):
        return self.faults(number) if callable(self.faults) else self.faults.get(number)

    def view(self, frame: np.ndarray) -> np.ndarray:
        return camera_view(frame, self.spec, seed=self.seed, shape_rc=self.frame_shape[1:])

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        start = time.monotonic()
        self.captures += 1
        kind = self.fault(self.captures)
        if kind == "timeout":
            raise CaptureTimeout("fake camera: no frame within the time-out")
        if kind == "dropped":
            raise DeviceError("fake camera: frame dropped")
        if kind == "wrong-size":
            image = np.zeros((self.frame_shape[1] // 2, self.frame_shape[2]), np.uint16)
        elif kind == "stale" and self.projector.previous is not None:
            image = self.view(self.projector.previous)
        elif kind == "mixed" and self.projector.previous is not None:
            old, new = self.view(self.projector.previous), self.view(self.projector.current)
            image = ((old.astype(np.uint32) + new) // 2).astype(np.uint16)
        else:
            image = self.view(self.projector.current)
        if self.period_s:
            time.sleep(max(0.0, self.period_s - (time.monotonic() - start)))
        return CapturedFrame(image, time.monotonic(), self.exposure_s, self.gain,
                             meta={"capture": self.captures})

    def close(self) -> None:
        self.closed = True


def truth_frames(plan, calibration: Calibration, *, seed: int) -> list[np.ndarray]:
    """The frames an ideal acquisition of ``plan`` records, computed without the sequencer."""
    from engine.acquisition.frame_id import spec_from_calibration

    spec = spec_from_calibration(calibration)
    frames = []
    compose = pattern_frames(seed, calibration=calibration)
    for step in plan.steps():
        frame = compose(step)
        frames.append(camera_view(frame, spec, seed=seed,
                                  shape_rc=calibration.camera_format.shape_rc)[None])
    return frames
