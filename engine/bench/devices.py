"""The devices, calibration and timing a bench file describes (built, not opened).

Every camera gets its controls (exposure, gain, pixel format, trigger) through the
camera-controls protocol when it is opened, so a bench drives the OpenCV, pylon and simulated
cameras alike. Real devices need the bench's measured calibration for acquisition; the
calibration procedure and ``sac bench check`` need only the rig's design (frame formats and
the frame-id card), see :func:`bench_formats`.
"""

from __future__ import annotations

from dataclasses import dataclass

from engine.bench.schema import BenchSpec
from engine.devices.controls import apply_controls
from engine.errors import SacError


class ControlledCamera:
    """A camera whose bench-file controls are applied right after it opens.

    Everything else is the wrapped camera's (attributes and methods are delegated), so the
    sequencer, the GUI and ``sac bench check`` see one ``Camera`` with ``CameraControls``.
    """

    def __init__(self, camera, controls: dict):
        self.__dict__["inner"] = camera
        self.__dict__["controls"] = {k: v for k, v in controls.items() if v is not None}
        self.__dict__["notes"] = []

    def open(self) -> None:
        self.inner.open()
        try:
            self.notes.extend(apply_controls(self.inner, self.controls))
        except BaseException:
            self.inner.close()
            raise

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def __setattr__(self, name, value):
        setattr(self.inner, name, value)


@dataclass(frozen=True)
class BenchFormats:
    """What the bench's rig design says its devices take and give."""

    projector_format: object
    camera_format: object
    frame_id: dict


def bench_formats(spec: BenchSpec) -> BenchFormats:
    """Frame formats and the frame-id card from the bench's calibration, else its rig design."""
    if spec.calibration_path:
        calibration = bench_calibration(spec)
        return BenchFormats(calibration.projector_format, calibration.camera_format,
                            dict(calibration.frame_id))
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig

    design = build_rig(load_rig(spec.rig_path))
    return BenchFormats(design.projector_format, design.camera_format, dict(design.frame_id))


def bench_calibration(spec: BenchSpec):
    """The bench's ``Calibration``: its file, or on the simulated bench the simulator's truth,
    with the projector response the bench file states, if it states one (it wins)."""
    from engine.bench.response import with_bench_response

    return with_bench_response(_calibration_of(spec), spec)


def _calibration_of(spec: BenchSpec):
    from engine.rigs.schema import load_rig

    rig = load_rig(spec.rig_path)
    if spec.calibration_path:
        from engine.calib.io import load_calibration

        return load_calibration(spec.calibration_path, rig_name=rig.name)
    if not spec.simulated:
        raise SacError(f"real devices need --calib or a bench file naming a 'calibration' (bench "
                       f"{spec.name!r} names none); measure one with sac calibrate --bench FILE "
                       "--out calib.json")
    from engine.rigs.build import build_rig
    from engine.sim.truth import calibration_from_truth

    return calibration_from_truth(build_rig(rig))


def bench_devices(spec: BenchSpec, formats: BenchFormats | None = None):
    """(projector, camera) ports of the bench, not opened yet.

    ``formats`` (default :func:`bench_formats`) fixes the frame shapes the adapters take and
    deliver. On the simulated bench the camera is the ``SimulatedBench``'s, so both see one scene.
    """
    formats = formats or bench_formats(spec)
    p, c = spec.projector, spec.camera
    controls = {k: c.settings.get(k) for k in ("exposure_s", "gain", "pixel_format", "trigger")}
    if spec.simulated:
        from engine.devices.simulated import SimulatedBench

        sim = SimulatedBench(spec.rig_path, spec.simulation["scene"], seed=spec.simulation["seed"])
        return sim.projector, ControlledCamera(sim.camera, controls)
    from engine.devices.registry import build_camera, build_projector

    pf, cf = formats.projector_format, formats.camera_format
    projector = build_projector(p.adapter, p.settings, frame_format=pf,
                                present_timeout_s=spec.timing.present_timeout_s)
    if cf.count != 1:
        raise SacError(f"bench {spec.name!r}: one camera drives a rig of {cf.count} cameras")
    settings = dict(c.settings)
    for key in ("source", "path"):  # files and folders named relative to the bench file
        if key in settings:
            settings[key] = spec.beside(settings[key])
    if c.adapter == "pylon":  # set when the camera is built, not as controls after opening
        settings.update(pixel_format=controls.pop("pixel_format"),
                        trigger=controls.pop("trigger"))
    camera = build_camera(c.adapter, settings, frame_format=cf)
    return projector, ControlledCamera(camera, controls)


def acquisition_options(spec: BenchSpec, **overrides):
    """``AcquisitionOptions`` from the bench's timing and capture check; ``overrides`` that
    are not None win."""
    from engine.acquisition.sequencer import AcquisitionOptions

    t = spec.timing
    values = {"settle_s": t.settle_s, "capture_timeout_s": t.capture_timeout_s,
              "max_retries": t.max_retries, "verify": spec.verify}
    values.update({k: v for k, v in overrides.items() if v is not None})
    return AcquisitionOptions(**values)


class DeviceBench:
    """A bench of real devices for the lab: its two ports and its calibration (no truth).

    The lab's model sees a bench as ``projector``, ``camera`` and, for the simulator only,
    ``calibration_truth()``; this is the real-device side of that.
    """

    def __init__(self, spec: BenchSpec, projector, camera):
        self.spec, self.projector, self.camera = spec, projector, camera


@dataclass(frozen=True)
class OpenedBench:
    """What the lab needs of a bench file: the bench object (a ``SimulatedBench`` or a
    ``DeviceBench``), its rig and scene names, and the calibration to start with (None: the
    simulator's truth, or none yet on real devices)."""

    bench: object
    rig_name: str
    scene_name: str
    calibration: object
    spec: BenchSpec


def open_bench_file(path=None, *, render_process: bool = False) -> OpenedBench:
    """Build the bench of a bench file (None: the shipped simulated bench), not opened yet.

    Slow on the simulated bench (seconds: the scene is loaded); run it off the GUI thread.
    ``render_process``: the simulated camera renders in a child process (see ``SimulatedBench``).
    """
    from engine.bench.schema import load_bench
    from engine.rigs.schema import load_rig

    spec = load_bench(path)
    rig_name = load_rig(spec.rig_path).name
    # the simulator's truth is the lab's own default, unless the bench states a response
    stated = spec.calibration_path or (spec.simulated and
                                       spec.projector.settings.get("response") is not None)
    calibration = bench_calibration(spec) if stated else None
    formats = bench_formats(spec)
    if spec.simulated:
        from engine.devices.simulated import SimulatedBench

        sim = SimulatedBench(spec.rig_path, spec.simulation["scene"], seed=spec.simulation["seed"],
                           render_process=render_process)
        controls = {k: spec.camera.settings.get(k) for k in ("exposure_s", "gain", "pixel_format",
                                                             "trigger")}
        apply_controls(sim.camera, {k: v for k, v in controls.items() if v is not None})
        return OpenedBench(sim, rig_name, spec.simulation["scene"], calibration, spec)
    projector, camera = bench_devices(spec, formats)
    return OpenedBench(DeviceBench(spec, projector, camera), rig_name, "", calibration, spec)
