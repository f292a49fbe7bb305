"""Shared by the lab and GUI tests: one simulated demo bench, and a camera that stops."""

from functools import lru_cache

from engine.base.ports import CaptureTimeout
from engine.lab.model import open_bench


@lru_cache(maxsize=1)
def demo_sim_bench():
    """The demo rig with the soldier scene, built once per test run (it takes seconds)."""
    return open_bench("demo", "soldier")


class StoppingCamera:
    """The rig's camera, until it stops delivering after ``good`` frames."""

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
