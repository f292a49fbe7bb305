"""The simulated camera's rendering in a child process, as a real camera's sensor is outside
the application.

Rendering a frame of the simulated bench is ~0.1-0.2 s of numpy and OpenCV work, and part of it
holds the GIL. In the lab application that work ran on the acquisition's thread, in the GUI's
process: when the machine was loaded and the rendering thread was preempted while it held the
GIL, the GUI thread waited behind it (bench/bench_gui.py splits each stall of the GUI thread
into its own work, run-queue wait and sleep; the sleep was that wait). In a child process the
rendering holds no lock of ours; the camera thread only waits on a pipe.

The child is ``python -m engine.devices.sim_render_process`` with pipes for stdin and stdout
(not ``multiprocessing``: its spawn start re-imports the parent's main script, the whole GUI,
and fails in scripts without a main guard). It gets the renderer once (pickled, ~100 MB for the
demo rig, a fraction of a second), then renders each (frame, exposure, noise key) it is sent.
The noise of a frame depends only on (seed, frame id), so its frames equal the in-process ones
bit for bit. It exits at end of input, so it never outlives the application.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np

from engine.base.ports import DeviceError

CHILD_NICE = 5  # the child renders behind the GUI thread, as the lab's worker threads do
PROTOCOL = pickle.HIGHEST_PROTOCOL


def serve(inp, out) -> None:
    """The child's loop: a renderer, then render requests until ``None`` or end of input; each
    answer is ``("ok", image)`` or ``("error", one line)``."""
    renderer = pickle.load(inp)
    pickle.dump(("ready", None), out, PROTOCOL)
    out.flush()
    while True:
        try:
            request = pickle.load(inp)
        except EOFError:
            return
        if request is None:
            return
        frame, exposure_s, noise_key = request
        try:
            answer = ("ok", renderer.render(frame, exposure_s=exposure_s, noise_key=noise_key))
        except Exception as exc:  # the parent raises it as a device error
            answer = ("error", f"{type(exc).__name__}: {exc}")
        pickle.dump(answer, out, PROTOCOL)
        out.flush()


class RenderProcess:
    """``renderer.render`` served by a child process.

    Parameters
    ----------
    renderer : a ``SceneRenderer`` (pickled into the child once).

    ``render`` is safe to call from any thread (one request at a time); ``close`` ends the
    child. A child that died makes ``render`` raise ``DeviceError`` with one line.
    """

    def __init__(self, renderer):
        package_root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH"))
                                            if p)
        self._lock = threading.Lock()
        self._child = subprocess.Popen(
            [sys.executable, "-m", "engine.devices.sim_render_process"], env=env,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        with self._lock:
            self._call(renderer, "ready")

    @property
    def pid(self) -> int:
        return self._child.pid

    @property
    def alive(self) -> bool:
        return self._child.poll() is None

    def _ended(self) -> DeviceError:
        try:
            code = self._child.wait(1.0)
        except subprocess.TimeoutExpired:
            code = None
        return DeviceError(f"the simulated camera's render process ended (exit code {code})")

    def _call(self, request, kind: str):
        try:
            pickle.dump(request, self._child.stdin, PROTOCOL)
            self._child.stdin.flush()
            got, value = pickle.load(self._child.stdout)
        except (EOFError, OSError, pickle.UnpicklingError, ValueError):
            raise self._ended() from None
        if got == "error":
            raise DeviceError(f"simulated camera: {value}")
        if got != kind:
            raise DeviceError(f"the simulated camera's render process answered {got!r}")
        return value

    def render(self, frame: np.ndarray, *, exposure_s: float | None = None,
               noise_key: int | None = None) -> np.ndarray:
        """As ``SceneRenderer.render``, in the child."""
        with self._lock:
            return self._call((np.ascontiguousarray(frame), exposure_s, noise_key), "ok")

    def close(self) -> None:
        with self._lock:
            try:
                pickle.dump(None, self._child.stdin, PROTOCOL)
                self._child.stdin.close()
            except (OSError, ValueError):
                pass
            try:
                self._child.wait(2.0)
            except subprocess.TimeoutExpired:
                self._child.kill()
                self._child.wait(2.0)
            self._child.stdout.close()


def main() -> None:
    try:
        os.nice(CHILD_NICE)
    except (AttributeError, OSError):
        pass
    # The answers go to the pipe the parent reads; anything else printed goes to stderr.
    answers = os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())
    try:
        serve(sys.stdin.buffer, answers)
    except (BrokenPipeError, KeyboardInterrupt):
        pass  # the parent went away


if __name__ == "__main__":
    main()
