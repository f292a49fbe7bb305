"""The hardware-in-the-loop harness: only the optics are simulated.

Light leaves through a projector port (the simulated one, or the real fullscreen window on an
Xvfb screen, read back from the X server), is rendered through the simulated mirrors and scene,
and returns through pylon's emulated camera in its image-file mode, so every frame passes the
real camera driver: pixel format, trigger, grab engine, result buffers.

The trick lives here, not in the adapter: the emulator serves the file named by
``ImageFilename`` (``TestImageSelector`` Off, ``ImageFileMode`` On), and that node is writable
only while not grabbing, so each capture stops grabbing, points the node at the frame just
rendered and starts again. A 16-bit TIFF in Mono16 passes the simulated sensor's 12-bit codes
unchanged (Mono12 would scale an 8-bit file by 16 and cut a 16-bit one); uncompressed, it
is written and served in about 20 ms where a 16-bit PNG took 150-300 ms a capture.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zlib
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

os.environ.setdefault("PYLON_CAMEMU", "2")  # before pypylon is first imported

try:
    import pypylon  # noqa: F401
    HAVE_PYLON = True
except ImportError:
    HAVE_PYLON = False


class LoopCamera:
    """A ``Camera`` port: the simulated optics in front of a ``PylonCamera`` on the emulator.

    Parameters
    ----------
    bench : the ``SceneRenderer`` whose optics render what the screen shows, or a callable
        returning the current one (the operator moves the screen between stations).
    screen : ``() -> (frame (count, rows, cols), noise_key)``: what the projector shows now.
    camera : an unopened ``PylonCamera`` (Mono16, software trigger).
    folder : where the rendered frames are written for the emulator to read.
    fail_after : close the pylon device after this many captures (a camera lost mid-run).
    late_at : at this capture, render what the screen showed at the capture before (a frame
        that arrives late), once.

    Exposure is the simulated sensor's (the emulator's own exposure does not scale a file).
    """

    def __init__(self, bench, screen, camera, folder, *, fail_after: int | None = None,
                 late_at: int | None = None):
        self._bench = bench if callable(bench) else (lambda: bench)
        self.screen, self.camera = screen, camera
        self.pylon = getattr(camera, "inner", camera)  # under the bench's controls wrapper
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.fail_after, self.late_at = fail_after, late_at
        self.captures = self.injected = 0
        self._previous = None
        rig = self._bench().rig
        self.frame_shape = rig.camera_format.array_shape
        self.exposure_s = rig.spec.camera.exposure_s
        self.gain = 1.0

    def open(self) -> None:
        self.camera.open()
        cam = self.pylon._cam
        self.pylon._while_stopped(lambda: (setattr(cam.TestImageSelector, "Value", "Off"),
                                           setattr(cam.ImageFileMode, "Value", "On")))

    def capture(self, *, timeout_s: float = 5.0):
        cam = self.pylon._cam
        if self.fail_after is not None and self.captures >= self.fail_after:
            if cam is not None and cam.IsOpen():
                cam.StopGrabbing()
                cam.Close()  # as if unplugged: the adapter must report it, not hang
        self.captures += 1
        frame, key = self.screen()
        if self.captures == self.late_at and self._previous is not None:
            (frame, key), self.injected = self._previous, self.injected + 1
        self._previous = (frame, key)
        image = self._bench().render(frame, exposure_s=self.exposure_s, noise_key=key)
        path = self.folder / f"lit_{self.captures % 2}.tiff"  # never the file being served
        assert cv2.imwrite(str(path), image[0], [cv2.IMWRITE_TIFF_COMPRESSION, 1])
        if cam is not None and cam.IsOpen():
            self.pylon._while_stopped(lambda: setattr(cam.ImageFilename, "Value", str(path)))
        captured = self.camera.capture(timeout_s=timeout_s)
        return replace(captured, exposure_s=self.exposure_s)

    def close(self) -> None:
        self.camera.close()

    def __getattr__(self, name):  # pixel_format, trigger, control_ranges...: the camera's
        if name.startswith("_") or name in ("camera", "pylon"):
            raise AttributeError(name)
        return getattr(self.camera, name)


def frame_key(frame: np.ndarray) -> int:
    """A noise key from a frame's content (the same frame lit twice has the same noise)."""
    return zlib.crc32(np.ascontiguousarray(frame).tobytes()) & 0x7FFFFFFF


CHILD = Path(__file__).resolve().parent / "loop_child.py"


def run_loop(work: Path, commands, *, scene: str, late_at=None, timeout_s: float = 900):
    """Run ``sac`` commands in the loop child on a fresh Xvfb with a 576x576 projector screen
    (beside a 640x480 desk screen); returns the finished child process (asserting rc 0)."""
    sys.path.insert(0, str(CHILD.parent.parent / "devices"))
    import xvfb_screens

    with xvfb_screens.xvfb_monitors([("DESK", 640, 480), ("PROJ", 576, 576)]) as (display, rects):
        env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb")
        env.pop("QT_SCALE_FACTOR", None)
        job = {"display": display, "rect": rects["PROJ"], "scene": scene, "workdir": str(work),
               "commands": commands, "late_at": late_at}
        proc = subprocess.run([sys.executable, str(CHILD), json.dumps(job)], env=env, cwd=work,
                              capture_output=True, text=True, timeout=timeout_s)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc
