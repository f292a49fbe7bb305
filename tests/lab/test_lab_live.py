"""The lab's live confocal worker (headless): records one cycle, replays it, images in a slot."""

from engine.demo.figures import ncc
from engine.devices.simulated import SimulatedBench
from engine.lab.live_confocal import CATCH_UP_S, LiveConfocal
from engine.patterns.sequence import generate
from engine.sim.truth import ground_truth


def test_live_confocal_worker_makes_images_and_reaims():
    bench = SimulatedBench("demo", "soldier", seed=4)
    cal = bench.calibration_truth()
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=8, tile_px=16, margin_px=2)
    live = LiveConfocal(bench, cal, patterns, window=16, rate_hz=40.0)
    try:
        import time
        deadline = time.monotonic() + 90
        while live.images_made < 3 and time.monotonic() < deadline and live.error is None:
            live.images.take()          # the GUI takes what is made
            time.sleep(0.01)
        assert live.error is None and live.images_made >= 3
        images, _ = live.images.peek()
        assert images.trials == 16
        truth = ground_truth(bench.renderer)
        assert ncc(images.confocal_sap.image, truth.target_image, images.confocal_sap.valid) > 0.3
        # never more images than taken: an untaken image is not replaced
        made, trial, start = live.images_made, live.session.trial, time.monotonic()
        time.sleep(0.3)
        assert live.images_made == made
        # the replay keeps the session's pace by construction: at most 40 a second, plus the trials
        # it may owe from being behind by up to CATCH_UP_S when the interval began, plus the one due
        # (unpaced, 4 ms of CPU a trial allow ~250 a second). Under load CI saw 15 in 0.30 s, two
        # over the old "+ 2" bound, which had left the catch-up out.
        assert live.session.trial - trial <= 40 * (time.monotonic() - start + CATCH_UP_S) + 1
    finally:
        live.stop()
    assert not live.running and live.state == "stopped"
