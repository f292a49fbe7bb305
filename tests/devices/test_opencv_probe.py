"""OpenCV camera probing: only indices that open and give a frame are offered; a driver that
hangs costs the probe its time-out, not the caller's thread."""

import threading

import numpy as np

from engine.devices.opencv_probe import probe_opencv_cameras


class _Capture:
    def __init__(self, index, release_event):
        self.index, self.release_event = index, release_event
        self.released = False

    def isOpened(self):
        if self.index == 3:  # a busy device whose driver blocks
            self.release_event.wait(10)
        return self.index in (0, 2, 3)

    def read(self):
        if self.index == 0:
            return True, np.zeros((480, 640, 3), np.uint8)
        return False, None  # 2: opens, streams nothing

    def release(self):
        self.released = True


def test_only_indices_that_open_and_give_a_frame_are_cameras():
    unblock, made = threading.Event(), {}

    def factory(index, backend):
        if index == 4:
            raise RuntimeError("driver exploded")
        made[index] = _Capture(index, unblock)
        return made[index]

    try:
        found = probe_opencv_cameras(range(5), timeout_s=0.5, capture_factory=factory)
    finally:
        unblock.set()
    assert [f["index"] for f in found] == [0, 1, 2, 3, 4]
    assert [f["index"] for f in found if f["ok"]] == [0]
    assert found[0]["shape"] == (480, 640, 3) and found[0]["dtype"] == "uint8"
    assert found[1]["problem"] == "does not open"
    assert found[2]["problem"] == "opens but gives no frame"
    assert found[3]["problem"] == "no answer within 0.5 s"
    assert found[4]["problem"] == "RuntimeError: driver exploded"
    assert made[0].released and made[2].released  # nothing left open
