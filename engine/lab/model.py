"""The lab's state and actions, without Qt: bench, calibration, patterns, acquisitions,
products and refocusing; its other jobs are parts of it in their own files: the devices and
their leases (``model_devices``), mattes and relighting (``model_relight``), live mode and
live confocal (``model_live``).

The GUI holds a ``LabModel`` and calls it; slow calls (``open_bench``, ``light_with_matte``,
``engine.lab.sessions.reprocess_session``) are plain functions the GUI runs on a worker thread.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.base.plan import Step
from engine.bench.response import with_bench_response
from engine.acquisition.sequencer import AcquisitionOptions
from engine.acquisition.verify import MODES as VERIFY_MODES
from engine.bench.devices import acquisition_options
from engine.calib.io import load_calibration
from engine.calib.structure import Calibration
from engine.devices.simulated import SimulatedBench
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.lab.acquisition import LabAcquisition
from engine.lab.devices import DeviceOwner
from engine.lab.live import LatestSlot
from engine.lab.model_devices import DeviceJobs
from engine.lab.model_live import LiveJobs
from engine.lab.model_relight import LitResult, RelightJobs  # noqa: F401  (LitResult: its API)
from engine.lab.patterns import PatternSettings, pattern_summary
from engine.lab.refocus import FloodlitFrame
from engine.lab.sessions import Reprocessed
from engine.patterns import PatternSequence
from engine.pipeline.frames import PlanFrames
from engine.pipeline.products import Products
from engine.recon.estimate import Estimate


def open_bench(rig: str = "demo", scene: str = "soldier", *, seed: int = 0,
               render_process: bool = False) -> SimulatedBench:
    """The simulated bench (slow: seconds; run it off the GUI thread); ``render_process``
    renders its camera frames in a child process (the GUI: see ``SimulatedBench``)."""
    return SimulatedBench(rig, scene, seed=seed, render_process=render_process)


def check_calibration_fits(calibration: Calibration, projector, camera) -> None:
    """``SacError`` unless the calibration's frame formats are the devices' ones."""
    for what, fmt, device in (("projector", calibration.projector_format, projector),
                              ("camera", calibration.camera_format, camera)):
        if tuple(fmt.array_shape) != tuple(device.frame_shape):
            raise SacError(f"calibration {what} frames are {tuple(fmt.array_shape)}, the rig's "
                           f"{what} gives {tuple(device.frame_shape)}")


class LabModel(DeviceJobs, RelightJobs, LiveJobs):
    """What the operator has chosen and what has been measured.

    Attributes
    ----------
    rig_name, scene_name : the bench's names.
    bench : the ``SimulatedBench`` or a bench file's ``DeviceBench`` (its ports are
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
        self.bench: SimulatedBench | None = None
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
        # The one owner of the open devices: every job takes its ports as a lease from it
        # (an acquisition until it finishes, live mode and live confocal until stopped), so
        # two worker threads never capture at once.
        self.devices = DeviceOwner()
        # the floodlit frame behind the products: what the depth slider refocuses
        self.floodlit_source: FloodlitFrame | None = None

    # Bench and calibration ---------------------------------------------------------------
    def set_bench(self, bench, rig_name: str, scene_name: str, *,
                  calibration: Calibration | None = None, calibration_path=None) -> None:
        """Use ``bench``: anything with ``projector`` and ``camera`` ports (the simulated bench,
        or a bench file's devices, ``engine.bench.devices.open_bench_file``). Its calibration
        is ``calibration`` when given, else the simulator's truth (None on real devices until
        one is loaded or measured)."""
        self._idle("change the bench")
        self.bench, self.rig_name, self.scene_name = bench, rig_name, scene_name
        self.bench_spec, self.verify = None, "auto"  # a bench file's: set_bench_file
        if calibration is not None:
            check_calibration_fits(calibration, bench.projector, bench.camera)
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
        return self.bench is not None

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

    bench_spec = None  # the bench file's spec when the bench came from one

    def _need_bench(self):
        if self.bench is None:
            raise SacError("the bench is not open yet")
        return self.bench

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
        self._need_bench()
        return self.use_calibration(self.read_calibration(path), path=Path(path))

    def read_calibration(self, path) -> Calibration:
        """The calibration file ``path``, refused unless it is this rig's; not put in use."""
        return load_calibration(path, rig_name=self.own_rig_name())

    def use_calibration(self, calibration: Calibration, *, path=None) -> Calibration:
        """Use a calibration (e.g. just measured by the wizard); refused (state unchanged) if
        it belongs to another rig or its frames are not the devices'."""
        self._idle("change the calibration")
        bench = self._need_bench()
        own = self.own_rig_name()
        if calibration.rig_name != own:
            raise SacError(f"this calibration is for rig {calibration.rig_name!r}, not {own!r}")
        check_calibration_fits(calibration, bench.projector, bench.camera)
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
        lease = self.lease("start another acquisition", job="an acquisition", camera=camera)
        try:
            acq = self._start(folder, focal_plane, settings, options, lease, fsync)
        except BaseException:
            lease.release()
            raise
        lease.hold_until(acq)  # the run's own threads drive the devices until it finishes
        return acq

    def _start(self, folder, focal_plane, settings, options, lease, fsync) -> LabAcquisition:
        plane = self.focal_plane if focal_plane is None else focal_plane
        settings = self.settings if settings is None else settings
        patterns = settings.build(self._need_calibration().ref_shape_rc)
        self.settings = settings
        acq = LabAcquisition(folder, calibration=self._need_calibration(), patterns=patterns,
                             projector=lease.projector, camera=lease.camera,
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

