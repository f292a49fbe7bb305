"""The lab model on the simulated bench: what the GUI shows, checked against physics and
against the engine computed independently."""

import dataclasses
import json
import threading
import time

import numpy as np
import pytest

from engine.acquisition.sequencer import AcquisitionOptions
from engine.calib.io import save_calibration
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.lab.model import LabModel
from engine.lab.sessions import reprocess_session
from engine.lab.patterns import PatternSettings
from engine.pipeline.products import make_products
from engine.sim.truth import ground_truth
from lab.bench import StoppingCamera, lab_acquisition


def folder_state(folder):
    """Every file under ``folder`` with its size and mtime (to prove nothing changed)."""
    return sorted((str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns)
                  for p in folder.rglob("*"))


@pytest.fixture(scope="module")
def acquired(demo_sim_bench, tmp_path_factory):
    return lab_acquisition(demo_sim_bench, tmp_path_factory.mktemp("lab") / "session", trials=8)


def test_live_products_are_the_listeners_products(acquired):
    model, acq = acquired
    assert acq.progress.done == acq.progress.total == 9 and acq.progress.eta_s == 0
    again = make_products(acq.listener, estimator=model.estimator)
    np.testing.assert_array_equal(model.products.confocal_sap.image, again.confocal_sap.image)
    np.testing.assert_array_equal(model.products.sap.image, again.sap.image)
    # The newest frame in the live slot is the last step's.
    step, frame = acq.frames.peek()
    assert step.index == 8 and frame.shape == (1, 1152, 1152)


def test_saved_session_reprocesses_to_the_same_images(acquired):
    model, acq = acquired
    before = folder_state(acq.folder)
    again = reprocess_session(acq.folder)
    assert folder_state(acq.folder) == before
    # the same frames reprocessed: float32 rounding only, by construction
    np.testing.assert_allclose(again.products.confocal_sap.image, model.products.confocal_sap.image,
                               atol=1e-6, equal_nan=True)


def gradient_energy(image, where):
    gy, gx = np.gradient(np.nan_to_num(image))
    return float(np.hypot(gx, gy)[where].mean())


def test_refocused_sap_is_sharpest_at_each_objects_depth(acquired, demo_sim_bench):
    model, _ = acquired
    seen = ground_truth(demo_sim_bench.renderer).visible_object
    names = [o.name for o in demo_sim_bench.renderer.scene.objects]
    soldier, leaves = seen == names.index("soldier"), seen == names.index("leaves-back")
    at0, at12, at40 = (model.refocused_sap(FocalPlane(d)).image for d in (0.0, 12.0, 40.0))
    # Soldier's chest on the reference plane, back leaves 40 mm in front of it (at 40 mm the
    # soldier's pixels pick up the sharp leaves in front of them, so compare with 12 mm).
    assert gradient_energy(at0, soldier) > 1.2 * gradient_energy(at12, soldier)
    assert gradient_energy(at40, leaves) > 1.5 * gradient_energy(at0, leaves)


def test_matte_lights_the_focal_plane_object(acquired, demo_sim_bench):
    model, _ = acquired
    on = ground_truth(demo_sim_bench.renderer).target_visible
    alpha = model.matte(lo=0.3, hi=0.6)
    assert alpha[on].mean() > 5 * alpha[~on].mean()
    lit = model.light_with_matte(alpha)
    assert np.nanmean(lit.sap.image[on]) > 3 * np.nanmean(lit.sap.image[~on])
    inverse = model.light_with_matte(model.matte(lo=0.3, hi=0.6, inverse=True))
    # The holdout lights the background instead: relatively darker on the target.
    ratio = np.nanmean(inverse.sap.image[on]) / np.nanmean(inverse.sap.image[~on])
    assert ratio < np.nanmean(lit.sap.image[on]) / np.nanmean(lit.sap.image[~on]) / 3


def test_calibration_of_another_rig_is_refused_and_changes_nothing(acquired, tmp_path):
    model, _ = acquired
    other = dataclasses.replace(model.calibration, rig_name="paper")
    path = save_calibration(tmp_path / "paper.json", other)
    kept = model.calibration
    with pytest.raises(SacError, match="rig 'paper', not 'demo'"):
        model.load_calibration(path)
    assert model.calibration is kept and model.calibration_path is None
    own = save_calibration(tmp_path / "demo.json", kept)
    model.load_calibration(own)
    assert model.calibration_path == own
    model.use_truth()


def test_broken_session_is_refused_untouched(acquired, tmp_path):
    _, acq = acquired
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "frames").mkdir()
    manifest = json.loads((acq.folder / "manifest.json").read_text())
    (broken / "manifest.json").write_text(json.dumps(manifest))
    journal = (acq.folder / "journal.jsonl").read_text().splitlines()
    (broken / "journal.jsonl").write_text("\n".join(journal[:3]) + "\n")  # frames missing
    before = folder_state(broken)
    with pytest.raises(SacError, match="missing"):
        reprocess_session(broken)
    assert folder_state(broken) == before


def test_camera_that_stops_pauses_with_a_message_and_keeps_frames(demo_sim_bench, tmp_path):
    model = LabModel()
    model.set_bench(demo_sim_bench, "demo", "soldier")
    model.set_settings(PatternSettings(trials=4))
    acq = model.start_acquisition(tmp_path / "s", fsync=False,
                                  options=AcquisitionOptions(max_retries=1, capture_timeout_s=0.1),
                                  camera=StoppingCamera(demo_sim_bench.camera, good=3))
    deadline = time.monotonic() + 30
    while acq.state != "paused" and time.monotonic() < deadline:
        time.sleep(0.02)
    assert acq.state == "paused" and "step 3" in acq.message and "the 3 frames before it are safe on disk" in acq.message
    with pytest.raises(SacError, match="while an acquisition is running"):
        model.start_acquisition(tmp_path / "other")
    acq.cancel()
    assert acq.wait(10).state == "cancelled"
    assert len((tmp_path / "s" / "journal.jsonl").read_text().splitlines()) == 3
    assert not (tmp_path / "other").exists()
    # Still usable: the camera works again and a new run completes.
    model.set_settings(PatternSettings(trials=2))
    assert model.start_acquisition(tmp_path / "again", fsync=False).wait(30).state == "done"


def test_bad_pattern_settings_are_refused_and_kept(acquired):
    model, _ = acquired
    kept = model.settings
    with pytest.raises(SacError, match="tile_px"):
        model.set_settings(PatternSettings(tile_px=0))
    with pytest.raises(SacError, match="cannot drive"):
        model.set_settings(PatternSettings(family="flood"))
    assert model.settings == kept


class SlowCamera(StoppingCamera):
    """The rig's camera, half a second per frame."""

    def capture(self, *, timeout_s=5.0):
        time.sleep(0.5)
        return self.camera.capture(timeout_s=timeout_s)


def test_one_action_drives_the_devices_at_a_time(acquired, demo_sim_bench, tmp_path):
    model, _ = acquired
    alpha = model.matte(lo=0.3, hi=0.6)
    box = {}
    worker = threading.Thread(target=lambda: box.setdefault(
        "lit", model.light_with_matte(alpha, camera=SlowCamera(demo_sim_bench.camera, good=10))))
    worker.start()
    time.sleep(0.1)
    with pytest.raises(SacError, match="busy with another action"):
        model.start_acquisition(tmp_path / "s")
    with pytest.raises(SacError, match="busy with another action"):
        model.snap()
    worker.join()
    assert not (tmp_path / "s").exists() and box["lit"].views.shape == (16, 256, 256)
    assert model.snap().image.shape == (1, 1152, 1152)  # free again


def test_progress_names_the_floodlit_step_and_the_trials(acquired):
    model, acq = acquired
    progress = model.progress()
    assert (progress.done, progress.total, progress.trials_done, progress.trials_total) == (9, 9, 8, 8)
    assert progress.floodlit_done
    assert progress.text() == "done: floodlit done, trial 8 of 8 (9 of 9 steps)"


def test_convergence_has_one_point_per_trial(acquired):
    model, acq = acquired
    points = acq.convergence_points()
    np.testing.assert_array_equal(points[:, 0], np.arange(1, 9))
    # The first trial makes the estimate (change 1); later ones move it by a few % (each
    # pixel's mean of 1-3 extractions here: 8 trials in 4 grid offsets, 2.25 on average).
    assert points[0, 1] == 1.0 and np.all(points[1:, 1] < 0.1)


def test_convergence_falls_as_the_extractions_per_pixel_grow(demo_sim_bench, tmp_path):
    # 16 trials in 8 grid offsets: by trial 8 a pixel has 2.25 extractions on average, by trial
    # 16 4.5 (one per offset that leaves it inside its tile). A running mean moves by ~1/n1 of
    # its spread per extraction (tests/lab/test_convergence.py): the change about halves.
    model = LabModel()
    model.set_bench(demo_sim_bench, "demo", "soldier")
    model.set_settings(PatternSettings(family="permuted", trials=16, tile_px=16, margin_px=2))
    acq = model.start_acquisition(tmp_path / "s", fsync=False)
    assert acq.wait(60).state == "done"
    points = acq.convergence_points()
    np.testing.assert_array_equal(points[:, 0], np.arange(1, 17))
    assert points[-1, 1] < 0.7 * points[7, 1], points[:, 1]   # measured 0.025 / 0.046


def test_model_api_for_the_gui(acquired, demo_sim_bench):
    model, acq = acquired
    assert model.bench_open and model.own_rig_name() == "demo"
    assert model.truth().rig_name == "demo"
    shape, dtype = model.projector_format()
    assert shape == tuple(demo_sim_bench.projector.frame_shape) and dtype == demo_sim_bench.projector.frame_dtype
    assert model.can_refocus
    assert model.adopt_settings(model.settings)
    try:
        assert model.set_estimator("differential")
        model.recompute_products()
        assert model.take_products().estimator == "differential"
    finally:
        model.set_estimator("normalized")
        model.recompute_products()
        model.take_products()


def test_progress_text_names_every_step_before_the_trials():
    from engine.lab.acquisition import LabProgress

    progress = LabProgress(done=2, total=19, head=(("dark", True), ("floodlit", True),
                                                   ("coaxial", False)),
                           trials_done=0, trials_total=16, eta_s=4.0, state="running")
    assert progress.text() == ("running: dark frame done, floodlit done, coaxial probe pending, "
                               "trial 0 of 16 (2 of 19 steps), ETA 4.0 s")
    probes = LabProgress(done=3, total=20, head=(("floodlit", True), ("coaxial", True),
                                                 ("coaxial", True), ("coaxial", False)),
                         trials_done=0, trials_total=16, eta_s=None, state="running",
                         probes=(0, 4, 7))
    assert probes.text() == ("running: floodlit done, coaxial probes 2 of 3 (next: projector 7), "
                             "trial 0 of 16 (3 of 20 steps)")


def test_live_confocal_drives_the_devices_through_the_models_lease(demo_sim_bench, tmp_path):
    """Live confocal takes the model's lease (it was built on the rig directly, past the
    device lock and the projector-window mirror): while it runs, a snap and an acquisition
    are refused naming it, and the frames it shows reach the mirrored port's preview slot."""
    from engine.lab.patterns import PatternSettings

    model = LabModel()
    model.set_bench(demo_sim_bench, "demo", "soldier")
    model.settings = PatternSettings(trials=2)
    model.take_shown()
    live = model.start_live_confocal(window_cycles=1)
    try:
        assert model.devices.holder == "live confocal"
        with pytest.raises(SacError, match=r"busy with another action \(live confocal\)"):
            model.snap()
        with pytest.raises(SacError, match="busy with another action"):
            model.start_acquisition(tmp_path / "s", fsync=False)
        deadline = time.monotonic() + 30
        while (shown := model.take_shown()) is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert shown is not None and shown[0] == 0  # the first pattern, through the mirror
    finally:
        model.stop_live_confocal()
    assert model.devices.holder is None and not live.running
    assert not (tmp_path / "s").exists() and model.snap().image.shape == (1, 1152, 1152)
