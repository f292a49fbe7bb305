"""The simulated camera rendering in a child process (what the lab application uses) gives the
frames the in-process rendering gives, and a render process that died is one device error."""

import os
import signal

import numpy as np
import pytest

from engine.base.ports import DeviceError
from engine.devices.simulated import SimulatedBench
from lab.conftest import demo_sim_bench  # noqa: F401  (the shared bench)


def test_frames_rendered_in_the_child_equal_the_in_process_ones_then_a_dead_child_is_one_line(
        demo_sim_bench):  # noqa: F811
    in_process = demo_sim_bench
    child = SimulatedBench(renderer=in_process.renderer, render_process=True)
    try:
        shape = in_process.projector.frame_shape
        rng = np.random.default_rng(3)
        frames = [np.zeros(shape, np.uint8), np.full(shape, 255, np.uint8),
                  (rng.random(shape) < 0.5).astype(np.uint8) * 255]
        for frame_id, frame in enumerate(frames):
            for rig in (in_process, child):
                rig.projector.show(frame, frame_id=frame_id)
                rig.camera.open()
            expected = in_process.camera.capture().image
            got = child.camera.capture().image
            assert got.dtype == expected.dtype == np.uint16
            np.testing.assert_array_equal(got, expected)  # the noise is keyed by frame id
        assert frames and expected.std() > 0  # a lit random pattern, not an empty frame

        os.kill(child._render_process.pid, signal.SIGKILL)
        with pytest.raises(DeviceError) as caught:
            child.camera.capture()
        message = str(caught.value)
        assert "render process ended" in message and "\n" not in message
        # reported once; the step's retake renders in this process, the same frame
        np.testing.assert_array_equal(child.camera.capture().image, expected)
    finally:
        child.close()
