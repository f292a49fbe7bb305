"""Shared by the lab and GUI tests: one simulated demo bench, a lab acquisition on it, and a
camera that stops."""

from functools import lru_cache

from engine.base.ports import CaptureTimeout
from engine.lab.model import LabModel, open_bench
from engine.lab.patterns import PatternSettings


@lru_cache(maxsize=1)
def demo_sim_bench():
    """The demo rig with the soldier scene, built once per test run (it takes seconds)."""
    return open_bench("demo", "soldier")


def lab_acquisition(bench, folder, *, trials: int, focal_plane=None):
    """A ``LabModel`` on ``bench`` (the demo rig and soldier scene) that acquired ``trials``
    permuted trials (16 px tiles, 2 px margins) into ``folder``, at ``focal_plane`` (default
    the model's), without fsync; returns (model, acquisition), finished and its products taken."""
    model = LabModel()
    model.set_bench(bench, "demo", "soldier")
    model.set_settings(PatternSettings(family="permuted", trials=trials, tile_px=16, margin_px=2))
    if focal_plane is not None:
        model.focal_plane = focal_plane
    acq = model.start_acquisition(folder, fsync=False)
    outcome = acq.wait(60)
    assert outcome is not None and outcome.state == "done", outcome
    assert model.take_products() is not None
    return model, acq


class StoppingCamera:
    """The bench's camera, until it stops delivering after ``good`` frames."""

    def __init__(self, camera, good):
        self.camera, self.good, self.count = camera, good, 0
        self.frame_shape, self.exposure_s, self.gain = camera.frame_shape, camera.exposure_s, 1.0

    def open(self):
        self.camera.open()

    def close(self):
        self.camera.close()

    def capture(self, *, timeout_s=5.0):
        self.count += 1
        if self.count > self.good:
            raise CaptureTimeout(f"no frame within {timeout_s:g} s")
        return self.camera.capture(timeout_s=timeout_s)
