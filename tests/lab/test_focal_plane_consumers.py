"""The tilted focal plane reaches every consumer exactly as it reaches the acquisition.

An 8 degree tilt is the issue's figure: on the demo rig it moves the far rows of the pattern
by several projector pixels, so a consumer that dropped the tilt (the depth alone) would show
the untilted frame. Each test compares the consumer under the tilt with what the acquisition
builds for the same ``FocalPlane`` (``engine.pipeline.run.build_run``), bit for bit, and checks
that the tilt changes it at all (a consumer that ignores the plane must fail).
"""

import dataclasses

import numpy as np
import pytest

from engine.base.plan import Plan
from engine.calib.radiometric import camera_linearizer
from engine.cli.main import main as sac
from engine.geometry.plane_induced import FocalPlane
from engine.lab.sessions import reprocess_session
from engine.pipeline.products import linear_light_codes, matte_frame
from engine.pipeline.run import build_run
from engine.projection.compose import compose_projector_frame
from engine.recon.rectify import rectify
from lab.bench import lab_acquisition

TILTED = FocalPlane(6.0, 8.0, 0.0)
FLAT = FocalPlane(6.0)


def changed_fraction(a, b) -> float:
    return float(np.count_nonzero(np.asarray(a) != np.asarray(b))) / np.asarray(a).size


@pytest.fixture(scope="module")
def tilted_run(demo_sim_bench, tmp_path_factory):
    """A two-trial lab acquisition on the tilted plane (the model's own focal plane)."""
    return lab_acquisition(demo_sim_bench, tmp_path_factory.mktemp("tilt") / "session",
                           trials=2, focal_plane=TILTED)


def test_the_tilt_reaches_the_run_and_its_products(tilted_run):
    model, acq = tilted_run
    assert acq.focal_plane == TILTED == acq.writer.plan.focal_plane
    assert model.products.focal_plane == TILTED


def test_the_pattern_preview_changes_as_the_acquisitions_frames(tilted_run):
    model, _ = tilted_run
    patterns = model.patterns()
    plan = Plan.for_patterns(patterns)
    # trial 1; the preview stamps frame id 0 (the run stamps the step's index): the same id here
    step = dataclasses.replace(plan.step(plan.head_count + 1), frame_id=0)
    assert step.trial == 1

    def acquisition_frame(plane):
        frames = build_run(dataclasses.replace(plan, focal_plane=plane), model.calibration,
                           patterns=patterns, listen=False).frames
        return frames(step)[0]

    flat_preview = model.pattern_preview(1, focal_plane=FLAT)[1]
    preview = model.pattern_preview(1)[1]   # the model's (tilted) plane
    np.testing.assert_array_equal(preview, acquisition_frame(TILTED))
    np.testing.assert_array_equal(flat_preview, acquisition_frame(FLAT))
    assert changed_fraction(preview, flat_preview) > 0.01


def test_the_matte_relights_the_products_plane(tilted_run):
    model, acq = tilted_run
    alpha = model.matte(lo=0.2, hi=0.6)
    lit = model.light_with_matte(alpha)
    # the frame: the matte through the homographies the acquisition composed its trials with
    composed_by_run = compose_projector_frame(linear_light_codes(alpha, model.calibration),
                                              acq.sequencer.frame_for_step.calibration,
                                              sampling="linear")
    np.testing.assert_array_equal(lit.frame, composed_by_run)
    assert changed_fraction(lit.frame, matte_frame(alpha, model.calibration, focal_plane=FLAT)) > 0.01
    # the capture: sampled on the plane the acquisition's listener rectifies on
    np.testing.assert_array_equal(lit.views, rectify(lit.captured, acq.listener.plan,
                                                     linearize=camera_linearizer(model.calibration)))


def test_the_reprocessed_session_is_on_the_tilted_plane(tilted_run):
    model, acq = tilted_run
    again = reprocess_session(acq.folder)
    assert again.focal_plane == TILTED
    for mine, run in zip(again.listener.plan.region_from_ref, acq.listener.plan.region_from_ref):
        np.testing.assert_array_equal(mine, run)
    # equal up to float32 rounding: OpenCV's warps split rows over its own pool differently run
    # to run (1e-8 on a few pixels, ConfocalListener's docstring); 1e-5 relative is ~100 ulps
    np.testing.assert_allclose(again.products.floodlit.image, model.products.floodlit.image,
                               rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(again.products.floodlit.valid, model.products.floodlit.valid)
    # the same frames reprocessed on the flat plane would differ: the tilt is not decoration
    flat_run = build_run(dataclasses.replace(again.session.plan, focal_plane=FLAT),
                         again.session.calibration)
    assert changed_fraction(flat_run.listener.plan.region_from_ref,
                            again.listener.plan.region_from_ref) > 0.1


@pytest.mark.parametrize("tilt, option", [("90,0", "--tilt"), ("0,-95", "--tilt"), ("80,0", "--tilt"),
                                          ("nan,0", "--tilt")])
def test_a_tilt_of_90_degrees_or_more_is_one_line_naming_the_option(tmp_path, capsys, tilt, option):
    out = tmp_path / "session"
    code = sac(["acquire", "--trials", "2", "--tilt", tilt, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and option in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()
