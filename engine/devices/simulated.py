"""Device adapters of the simulated bench: the simulated projector's current frame lights the
simulated camera's scene.

The engine talks to these exactly as to real devices (the ``Projector`` and ``Camera``
ports); only ``SimulatedBench.calibration_truth`` reaches into the simulator's true geometry,
as the stand-in for a measured calibration.
"""

from __future__ import annotations

import threading
import time
import weakref

import numpy as np

from engine.base.frames import check_frame
from engine.base.ports import CapturedFrame, DeviceError, Presented
from engine.devices.controls import ControlRanges, check_choice, check_value
from engine.sim.renderer import SceneRenderer, SimOptions
from engine.sim.load import make_renderer
from engine.sim.truth import calibration_from_truth


class SimulatedProjector:
    """The physical projector(s) of the simulated bench."""

    def __init__(self, bench: "SimulatedBench"):
        fmt = bench.renderer.rig.projector_format
        self.frame_shape = fmt.array_shape
        self.frame_dtype = np.dtype(fmt.dtype)
        self._bench = bench

    def open(self) -> None:
        pass

    def show(self, frame: np.ndarray, *, frame_id: int) -> Presented:
        check_frame(frame, shape=self.frame_shape, dtype=self.frame_dtype, what="projector frame")
        with self._bench.lock:
            self._bench.current_frame = frame.copy()
            self._bench.current_id = int(frame_id)
        return Presented(int(frame_id), time.monotonic())

    def close(self) -> None:
        pass


class SimulatedCamera:
    """The physical camera(s) of the simulated bench, with the camera controls a real one has.

    ``fps`` limits the frame rate as a real camera would (None: as fast as rendering goes).
    Exposure scales the rendered signal (and its noise) as the sensor model says; the
    simulated sensor has unit gain, one pixel format (its rig's) and fires per capture.
    """

    EXPOSURE_RANGE_S = (1e-5, 10.0)

    def __init__(self, bench: "SimulatedBench", *, fps: float | None = None):
        fmt = bench.renderer.rig.camera_format
        self.frame_shape = fmt.array_shape
        self.exposure_s = bench.renderer.rig.spec.camera.exposure_s
        self.gain = 1.0
        self.fps = fps
        self.pixel_format = f"Mono{(fmt.white_level or fmt.max_value).bit_length()}"
        self.trigger = "software"
        self._bench = bench
        self._last_capture = 0.0
        self.is_open = False

    def control_ranges(self) -> ControlRanges:
        return ControlRanges(self.EXPOSURE_RANGE_S, (1.0, 1.0), (self.pixel_format,),
                             ("software",))

    def set_exposure_s(self, exposure_s: float) -> bool:
        self.exposure_s = check_value("exposure_s", exposure_s, self.EXPOSURE_RANGE_S,
                                      unit=" s", device="simulated camera")
        return True

    def set_gain(self, gain: float) -> bool:
        self.gain = check_value("gain", gain, (1.0, 1.0), device="simulated camera")
        return True

    def set_pixel_format(self, name: str) -> None:
        check_choice("pixel format", name, (self.pixel_format,), device="simulated camera")

    def set_trigger(self, mode: str) -> None:
        check_choice("trigger", mode, ("software",), device="simulated camera")

    def open(self) -> None:
        self.is_open = True

    def capture(self, *, timeout_s: float = 5.0) -> CapturedFrame:
        if not self.is_open:
            raise DeviceError("simulated camera is not open")
        if self.fps:
            wait = self._last_capture + 1.0 / self.fps - time.monotonic()
            if wait > 0:
                time.sleep(wait)
        with self._bench.lock:
            frame, frame_id = self._bench.current_frame, self._bench.current_id
        image = self._bench.render(frame, exposure_s=self.exposure_s,
                                 noise_key=frame_id if frame_id >= 0 else None)
        self._last_capture = time.monotonic()
        return CapturedFrame(image, self._last_capture, self.exposure_s, self.gain,
                             meta={"simulated": True, "lit_by_frame_id": frame_id})

    def close(self) -> None:
        self.is_open = False


class SimulatedBench:
    """A simulated bench with its two ports.

    Parameters
    ----------
    rig, scene : names (or paths) of a shipped rig and scene, or a ready ``SceneRenderer``
        passed as ``renderer``.
    seed : noise seed; the noise of a frame depends only on (seed, frame id shown).
    render_process : render camera frames in a child process
        (``engine.devices.sim_render_process``: the lab application, whose GUI thread must not
        wait behind the rendering); the frames are the same. ``close`` ends it (it also ends
        when the bench is garbage-collected or the program exits).
    """

    def __init__(self, rig: str = "demo", scene: str = "soldier", *, seed: int = 0,
                 options: SimOptions = SimOptions(), camera_fps: float | None = None,
                 renderer: SceneRenderer | None = None, render_process: bool = False):
        self.renderer = renderer or make_renderer(rig, scene, seed=seed, options=options)
        self._render_process = None
        if render_process:
            from engine.devices.sim_render_process import RenderProcess

            self._render_process = RenderProcess(self.renderer)
            weakref.finalize(self, self._render_process.close)
        self.lock = threading.Lock()
        fmt = self.renderer.rig.projector_format
        self.current_frame = np.zeros(fmt.array_shape, fmt.dtype)
        self.current_id = -1
        self.projector = SimulatedProjector(self)
        self.camera = SimulatedCamera(self, fps=camera_fps)

    def render(self, frame: np.ndarray, *, exposure_s: float | None = None,
               noise_key: int | None = None) -> np.ndarray:
        """The camera frame for a projector frame (``SceneRenderer.render``), in the child
        process when there is one."""
        process = self._render_process
        if process is not None:
            try:
                return process.render(frame, exposure_s=exposure_s, noise_key=noise_key)
            except DeviceError:
                if process.alive:
                    raise
                # Reported once (the sequencer pauses or retakes the step); the frames do
                # not depend on where they are rendered, so go on in this process.
                self._render_process = None
                raise
        return self.renderer.render(frame, exposure_s=exposure_s, noise_key=noise_key)

    def close(self) -> None:
        """End the render process, if any (the bench renders in this process afterwards)."""
        process, self._render_process = self._render_process, None
        if process is not None:
            process.close()

    def calibration_truth(self):
        """The simulator's true geometry in the engine's calibration structure."""
        return calibration_from_truth(self.renderer.rig)
