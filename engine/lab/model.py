"""The lab's state and actions, without Qt: bench, calibration, patterns, acquisitions,
refocusing, mattes, relighting through a matte, and reprocessing saved sessions.

The GUI holds a ``LabModel`` and calls it; slow calls (``open_bench``, ``light_with_matte``,
``engine.lab.sessions.reprocess_session``) are plain functions the GUI runs on a worker thread.
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.base.frames import as_stack
from engine.base.plan import Step
from engine.bench.response import with_bench_response
from engine.acquisition.sequencer import AcquisitionOptions
from engine.acquisition.verify import MODES as VERIFY_MODES
from engine.bench.devices import acquisition_options
from engine.calib.io import load_calibration
from engine.calib.structure import Calibration
from engine.base.ports import DeviceError
from engine.devices.simulated import SimulatedRig
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.lab.acquisition import LabAcquisition
from engine.lab.devices import MirroredProjector
from engine.lab.live import LatestSlot
from engine.lab.patterns import PatternSettings, pattern_summary
from engine.lab.refocus import FloodlitFrame
from engine.lab.sessions import Reprocessed
from engine.patterns import PatternSequence
from engine.pipeline.frames import PlanFrames
from engine.calib.radiometric import camera_linearizer
from engine.pipeline.products import Products, matte_frame, view_matte
from engine.recon.estimate import Estimate
from engine.recon.sap import combine_views, views_at_plane


def open_bench(rig: str = "demo", scene: str = "soldier", *, seed: int = 0,
               render_process: bool = False) -> SimulatedRig:
    """The simulated bench (slow: seconds; run it off the GUI thread); ``render_process``
    renders its camera frames in a child process (the GUI: see ``SimulatedRig``)."""
    return SimulatedRig(rig, scene, seed=seed, render_process=render_process)


@dataclass(frozen=True)
class LitResult:
    """The scene lit through a matte.

    frame : (count, rows, cols) the projector frame shown.
    captured : (count, rows, cols) the camera frame.
    views : (V, rows, cols) float32, the capture sampled on the products' focal plane.
    sap : (rows, cols) float32, the views combined (what the operator judges).
    """

    frame: np.ndarray
    captured: np.ndarray
    views: np.ndarray
    sap: Estimate


def check_calibration_fits(calibration: Calibration, projector, camera) -> None:
    """``SacError`` unless the calibration's frame formats are the devices' ones."""
    for what, fmt, device in (("projector", calibration.projector_format, projector),
                              ("camera", calibration.camera_format, camera)):
        if tuple(fmt.array_shape) != tuple(device.frame_shape):
            raise SacError(f"calibration {what} frames are {tuple(fmt.array_shape)}, the rig's "
                           f"{what} gives {tuple(device.frame_shape)}")


class LabModel:
    """What the operator has chosen and what has been measured.

    Attributes
    ----------
    rig_name, scene_name : the bench's names.
    rig : the bench: the ``SimulatedRig`` or a bench file's ``DeviceBench`` (its ports are
        the devices), or None before ``set_bench``.
    calibration : the calibration in use (the simulator's truth until a file is loaded).
    calibration_path : the loaded file, or None.
    settings : ``PatternSettings``.
    focal_plane : the ``FocalPlane`` (depth and tilt) of the next acquisition, the pattern
        preview and refocusing: what the GUI's focal-plane controls set.
    estimator : the estimator of the confocal + SAP product.
    verify : how acquisitions check each capture (``VERIFY_MODES``; the bench file's, until
        the operator chooses another).
    acquisition : the current or last ``LabAcquisition``.
    products : the newest products (live acquisition or reprocessed session); the plane they
        were acquired at is ``products.focal_plane`` (the matte relights that one).
    """

    def __init__(self):
        self.rig_name, self.scene_name = "demo", "soldier"
        self.rig: SimulatedRig | None = None
        self.calibration: Calibration | None = None
        self.calibration_path: Path | None = None
        self.settings = PatternSettings()
        self.focal_plane = FocalPlane()
        self.estimator = "normalized"
        self.verify = "auto"
        self.acquisition: LabAcquisition | None = None
        self.products: Products | None = None
        self.mirror = None  # the projector window's FullscreenProjector, when enabled
        self.shown = LatestSlot()  # newest (frame_id, frame) any projector port showed
        # Held while one action drives the devices (starting a run, lighting, snapping), so
        # two worker threads never capture at once.
        self._devices = threading.Lock()
        # the floodlit frame behind the products: what the depth slider refocuses
        self.floodlit_source: FloodlitFrame | None = None

    # Bench and calibration ---------------------------------------------------------------
    def set_bench(self, rig, rig_name: str, scene_name: str, *,
                  calibration: Calibration | None = None, calibration_path=None) -> None:
        """Use ``rig``: anything with ``projector`` and ``camera`` ports (the simulated bench,
        or a bench file's devices, ``engine.bench.devices.open_bench_file``). Its calibration
        is ``calibration`` when given, else the simulator's truth (None on real devices until
        one is loaded or measured)."""
        self._idle("change the bench")
        self.rig, self.rig_name, self.scene_name = rig, rig_name, scene_name
        self.bench_spec, self.verify = None, "auto"  # a bench file's: set_bench_file
        if calibration is not None:
            check_calibration_fits(calibration, rig.projector, rig.camera)
        self.calibration = calibration if calibration is not None else self.truth()
        self.calibration_path = None if calibration is None else calibration_path
        self.products, self.floodlit_source = None, None

    def set_bench_file(self, opened) -> None:
        """Use an ``OpenedBench`` (``engine.bench.devices.open_bench_file``)."""
        self.set_bench(opened.bench, opened.rig_name, opened.scene_name,
                       calibration=opened.calibration,
                       calibration_path=opened.spec.calibration_path)
        self.bench_spec, self.verify = opened.spec, opened.spec.verify

    def set_verify(self, mode: str) -> None:
        """Check the next acquisitions' captures by ``mode`` (``VERIFY_MODES``): "brightness"
        or "none" for a camera that does not see the frame-id card."""
        if mode not in VERIFY_MODES:
            raise SacError(f"verify must be one of {', '.join(VERIFY_MODES)}, got {mode!r}")
        self.verify = mode

    @property
    def bench_open(self) -> bool:
        return self.rig is not None

    def truth(self) -> Calibration | None:
        """The bench's true calibration when it knows one (the simulator), else None: what
        the wizard compares a measured calibration with."""
        known = getattr(self._need_bench(), "calibration_truth", None)
        return None if known is None else known()

    def own_rig_name(self) -> str:
        """The rig name a calibration must carry to be used on this bench."""
        truth = self.truth()
        if truth is not None:
            return truth.rig_name
        # real devices: the calibration in use, else the bench's rig (nothing measured yet)
        return self.calibration.rig_name if self.calibration is not None else self.rig_name

    def projector_format(self) -> tuple[tuple[int, ...], np.dtype]:
        """The projector port's frame shape and dtype (what a projector window must take)."""
        projector = self._need_bench().projector
        return tuple(projector.frame_shape), np.dtype(projector.frame_dtype)

    def set_mirror(self, projector) -> None:
        """Mirror every projector frame to ``projector`` (the projector window), or stop
        mirroring with None; refused while an acquisition runs."""
        self._idle("change the projector window")
        self.mirror = projector

    def take_shown(self):
        """The newest ``(frame_id, frame)`` any projector port showed, if not taken yet."""
        return self.shown.take()

    bench_spec = None  # the bench file's spec when the bench came from one

    def _need_bench(self):
        if self.rig is None:
            raise SacError("the bench is not open yet")
        return self.rig

    @contextmanager
    def _using_devices(self, what: str):
        self._idle(what)
        if not self._devices.acquire(blocking=False):
            raise SacError(f"cannot {what}: the camera and projector are busy with another action")
        try:
            self._idle(what)
            yield
        finally:
            self._devices.release()

    def _idle(self, what: str) -> None:
        if self.running:
            raise SacError(f"cannot {what} while an acquisition is running (stop it first)")

    @property
    def running(self) -> bool:
        return self.acquisition is not None and self.acquisition.started \
            and not self.acquisition.finished

    def load_calibration(self, path) -> Calibration:
        """Use the calibration file ``path``; refused (state unchanged) if it is another rig's."""
        self._idle("change the calibration")
        rig = self._need_bench()
        return self.use_calibration(self.read_calibration(path), path=Path(path))

    def read_calibration(self, path) -> Calibration:
        """The calibration file ``path``, refused unless it is this rig's; not put in use."""
        return load_calibration(path, rig_name=self.own_rig_name())

    def use_calibration(self, calibration: Calibration, *, path=None) -> Calibration:
        """Use a calibration (e.g. just measured by the wizard); refused (state unchanged) if
        it belongs to another rig or its frames are not the devices'."""
        self._idle("change the calibration")
        rig = self._need_bench()
        own = self.own_rig_name()
        if calibration.rig_name != own:
            raise SacError(f"this calibration is for rig {calibration.rig_name!r}, not {own!r}")
        check_calibration_fits(calibration, rig.projector, rig.camera)
        calibration = with_bench_response(calibration, self.bench_spec)  # the bench's wins
        self.calibration, self.calibration_path = calibration, path
        return calibration

    def use_truth(self) -> Calibration:
        self._idle("change the calibration")
        truth = self.truth()
        if truth is None:
            raise SacError("this bench has no true calibration (it is not simulated)")
        self.calibration, self.calibration_path = with_bench_response(truth, self.bench_spec), None
        return self.calibration

    # Patterns ----------------------------------------------------------------------------
    def check_settings(self, settings: PatternSettings) -> dict:
        """The quality figures of ``settings`` (``SacError`` if they do not build); changes
        nothing, so the GUI can run it on a worker while the operator keeps typing."""
        return pattern_summary(settings.build(self._need_calibration().ref_shape_rc))

    def set_settings(self, settings: PatternSettings) -> dict:
        """Adopt pattern settings if they build; returns their quality figures."""
        summary = self.check_settings(settings)
        self.settings = settings
        return summary

    def adopt_settings(self, settings: PatternSettings) -> bool:
        """Adopt settings already checked with ``check_settings``; kept (False) while an
        acquisition runs, whose patterns are fixed."""
        if self.running:
            return False
        self.settings = settings
        return True

    def pattern_preview(self, trial: int, *, settings: PatternSettings | None = None,
                        focal_plane: FocalPlane | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Trial ``trial`` of ``settings`` (default: the adopted ones) as the pattern dock shows it.

        Returns (pattern (rows, cols) float32 on the reference grid: 1 where extracted, 0.5
        lit margin, 0 dark; frame (rows, cols) the first projector's frame as the acquisition
        composes it for ``focal_plane``, default the model's). Composing takes tens of ms: a
        worker.
        """
        settings = self.settings if settings is None else settings
        calibration = self._need_calibration()
        patterns = settings.build(calibration.ref_shape_rc)
        trial = int(np.clip(trial, 0, len(patterns) - 1))
        lit, extract = patterns.trial(trial)
        pattern = np.where(extract, 1.0, np.where(lit, 0.5, 0.0)).astype(np.float32)
        plane = self.focal_plane if focal_plane is None else focal_plane
        frames = PlanFrames(calibration, patterns, focal_plane=plane)
        frame = frames(Step(trial, "trial", trial, 0))
        return pattern, np.asarray(frame)[0]

    def patterns(self) -> PatternSequence:
        return self.settings.build(self._need_calibration().ref_shape_rc)

    def _need_calibration(self) -> Calibration:
        if self.calibration is None:
            self._need_bench()
            raise SacError("no calibration yet for this bench: measure one with the calibration "
                           "wizard or load a calibration file (Setup > Bench)")
        return self.calibration

    # Acquisition -------------------------------------------------------------------------
    def projector(self) -> MirroredProjector:
        """The port acquisitions use: the rig's projector, mirrored to the projector window."""
        return MirroredProjector(self._need_bench().projector, self.mirror, shown=self.shown)

    def start_acquisition(self, folder, *, focal_plane: FocalPlane | None = None,
                          settings: PatternSettings | None = None,
                          options: AcquisitionOptions | None = None, camera=None,
                          fsync: bool = True) -> LabAcquisition:
        """Create the session ``folder`` and start acquiring on a worker thread, on
        ``focal_plane`` (default: the model's).

        ``settings`` (default: ``self.settings``) are adopted once they have built, before the
        session folder is created, so refused settings leave no folder behind. Building the
        patterns and the listener takes a fraction of a second: the GUI calls this off its
        thread. ``options`` default: the bench file's timing with the model's ``verify``.
        """
        if options is None:
            options = (AcquisitionOptions(verify=self.verify) if self.bench_spec is None
                       else acquisition_options(self.bench_spec, verify=self.verify))
        with self._using_devices("start another acquisition"):
            return self._start(folder, focal_plane, settings, options, camera, fsync)

    def _start(self, folder, focal_plane, settings, options, camera, fsync) -> LabAcquisition:
        rig = self._need_bench()
        plane = self.focal_plane if focal_plane is None else focal_plane
        settings = self.settings if settings is None else settings
        patterns = settings.build(self._need_calibration().ref_shape_rc)
        self.settings = settings
        acq = LabAcquisition(folder, calibration=self._need_calibration(), patterns=patterns,
                             projector=self.projector(), camera=camera or rig.camera,
                             focal_plane=plane, options=options, estimator=self.estimator,
                             fsync=fsync)
        self.acquisition = acq
        acq.start()
        return acq

    def progress(self):
        """The current or last acquisition's ``LabProgress``, or None before the first."""
        return None if self.acquisition is None else self.acquisition.lab_progress()

    def set_estimator(self, name: str) -> bool:
        """Use estimator ``name`` from now on; True when the last (finished) acquisition's
        products must be recomputed with it (``recompute_products``, on a worker)."""
        self.estimator = str(name)
        acq = self.acquisition
        if acq is None or self.running or not acq.trial_count:
            return False
        acq.estimator = self.estimator
        return True

    def recompute_products(self) -> None:
        """Recompute the last acquisition's products (slow: a worker); ``take_products``
        then returns them."""
        if self.acquisition is not None:
            self.acquisition.update_products()

    @property
    def can_refocus(self) -> bool:
        """Whether floodlit views are there for the depth slider to refocus."""
        return self.floodlit_source is not None

    def take_products(self) -> Products | None:
        """The acquisition's newest products if there are new ones (adopted as ``products``)."""
        if self.acquisition is None:
            return None
        item = self.acquisition.products.take()
        if item is None:
            return None
        acq = self.acquisition
        self.products = item[1]
        if acq.floodlit is not None:
            self.floodlit_source = acq.floodlit
        return self.products

    def adopt(self, reprocessed: Reprocessed) -> Products:
        self.products = reprocessed.products
        if reprocessed.floodlit is not None:
            self.floodlit_source = reprocessed.floodlit
        return self.products

    # Refocusing, mattes, relighting --------------------------------------------------------
    def refocused_sap(self, focal_plane: FocalPlane | None = None) -> Estimate:
        """SAP of the floodlit frame refocused to ``focal_plane`` (default: the model's): the
        depth slider and tilt controls. Each view is sampled once from the frame (0.1-0.2 s)."""
        if self.floodlit_source is None:
            raise SacError("no floodlit frame yet: run an acquisition or open a session")
        return self.floodlit_source.sap_at(self.focal_plane if focal_plane is None else focal_plane)

    def matte(self, *, lo: float, hi: float | None = None, inverse: bool = False) -> np.ndarray:
        """Holdout matte (or its inverse) of the current products, float32 (rows, cols)."""
        if self.products is None:
            raise SacError("no confocal image yet: run an acquisition or open a session")
        if hi is not None and not hi > lo:
            raise SacError(f"matte hi={hi} must be greater than lo={lo}")
        return view_matte(self.products, lo=lo, hi=hi, inverse=inverse)

    def light_with_matte(self, alpha: np.ndarray, *, camera=None) -> LitResult:
        """Show the matte's projector frame, capture the scene it lights, rectify it.

        The frame is composed for the plane the products were acquired at, tilt included
        (``products.focal_plane``; paper figure 10), and the capture is sampled on that plane.
        Runs the devices directly, so it is refused while an acquisition runs.
        """
        rig = self._need_bench()
        calibration = self._need_calibration()
        plane = self.products.focal_plane if self.products is not None else FocalPlane()
        frame = matte_frame(alpha, calibration, focal_plane=plane)
        projector, camera = self.projector(), camera or rig.camera
        with self._using_devices("light the scene"):
            projector.open()
            camera.open()
            try:
                projector.show(frame, frame_id=0)
                captured = camera.capture()
            except DeviceError as exc:
                raise SacError(f"lighting through the matte failed: {exc}") from None
            finally:
                camera.close()
                projector.close()
        stack = as_stack(captured.image, calibration.camera_format, what="the matte's capture")
        views, valid = views_at_plane(stack, calibration, plane,
                                      linearize=camera_linearizer(calibration))
        return LitResult(frame, stack, views, combine_views(views, valid=valid))

    # Live mode ---------------------------------------------------------------------------
    live = None  # the running LiveStream

    def live_regions(self) -> list:
        """The camera's mirror regions: the calibration's, else the rig design's."""
        if self.calibration is not None:
            return [tuple(c.region_rc) for c in self.calibration.cameras]
        from engine.rigs.build import build_rig
        from engine.rigs.schema import load_rig

        rig = self.bench_spec.rig_path if self.bench_spec is not None else self.rig_name
        return [tuple(c.region_rc) for c in build_rig(load_rig(rig)).cameras]

    def camera_controls(self) -> tuple[float | None, float | None]:
        """The camera's (exposure_s, gain) as it stands (None where it does not say)."""
        camera = self._need_bench().camera
        return getattr(camera, "exposure_s", None), getattr(camera, "gain", None)

    def camera_pixel_format(self) -> str:
        """The camera's pixel format name (e.g. "Mono12"), "" where it has none."""
        return str(getattr(self._need_bench().camera, "pixel_format", "") or "")

    def live_mode_frame(self, kind: str) -> np.ndarray:
        """The projector frame of live mode ``kind`` (flood, black, card, focus-target)."""
        from engine.lab.framing import live_mode_frame

        shape, dtype = self.projector_format()
        from engine.base.frames import FrameFormat

        fmt = FrameFormat(shape[0], tuple(shape[1:3]), str(dtype))
        cal = self.calibration
        return live_mode_frame(kind, fmt, frame_id=cal.frame_id if cal is not None else None,
                          regions_rc=[tuple(p.region_rc) for p in cal.projectors] if cal else ())

    def start_live(self, kind: str = "flood"):
        """Stream the camera while the projector shows ``kind``; holds the devices until
        ``stop_live`` (an acquisition or a snap is refused meanwhile)."""
        from engine.lab.framing import LiveStream

        self._idle("start live mode")
        rig = self._need_bench()
        if not self._devices.acquire(blocking=False):
            raise SacError("cannot start live mode: the camera and projector are busy")
        try:
            stream = LiveStream(self.projector(), rig.camera, self.live_mode_frame(kind))
            stream.start()
        except BaseException:
            self._devices.release()
            raise
        self.live = stream
        return stream

    def stop_live(self) -> None:
        stream, self.live = self.live, None
        if stream is not None:
            stream.stop()
            self._devices.release()

    def snap(self, *, camera=None):
        """One camera frame under whatever the projector shows now (``CapturedFrame``)."""
        camera = camera or self._need_bench().camera
        with self._using_devices("snap a frame"):
            camera.open()
            try:
                return camera.capture()
            except DeviceError as exc:
                raise SacError(f"snap failed: {exc}") from None
            finally:
                camera.close()
