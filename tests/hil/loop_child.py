"""Run inside Xvfb by the hardware-in-the-loop test and ``bench/bench_hil.py``: real ``sac``
commands on a bench file with a fullscreen projector and a pylon camera, where only the
optics are simulated.

argv[1] is a JSON job: ``{"display", "rect" (the projector screen's x, y, w, h), "scene",
"commands": [[sac argv...], ...], "late_at": capture index or null}``. The child wraps the
bench's pylon camera in ``LoopCamera``: each capture reads the projector screen back from the
X server, lights the simulated scene with it and serves the rendering through the emulator.
``sac calibrate``'s operator prompts are answered by moving the simulated screen or board to
where the prompt says. One JSON line per command goes to stdout.
"""

import builtins
import json
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "devices"))
sys.path.insert(0, str(HERE.parent.parent))
from xvfb_screens import grab  # noqa: E402

from tests.hil.loop import LoopCamera, frame_key  # noqa: E402  (sets PYLON_CAMEMU)

import engine.bench.devices as bench_devices_module  # noqa: E402
from engine.cli.main import main as sac  # noqa: E402

job = json.loads(sys.argv[1])
state = {"bench": None, "rig": "demo"}


def _sim_bench(scene: str):
    from engine.devices.simulated import SimulatedBench

    return SimulatedBench(state["rig"], scene, seed=0).renderer


def screen():
    rgb = grab(job["display"], tuple(job["rect"]))
    frame = rgb[None, :, :, 0].copy()  # grey frames: every channel holds the code
    return frame, frame_key(frame)


loops = []
original = bench_devices_module.bench_devices


def bench_devices(spec, formats=None):
    projector, camera = original(spec, formats)
    state["rig"] = spec.rig_path
    if state["bench"] is None:
        state["bench"] = _sim_bench(job["scene"])
    loop = LoopCamera(lambda: state["bench"], screen, camera, Path(job["workdir"]) / "lit",
                      late_at=job.get("late_at"))
    loops.append(loop)
    return projector, loop


bench_devices_module.bench_devices = bench_devices


def operator(prompt: str = "") -> str:
    """Do what sac calibrate asks: move the simulated screen or board (and accept each
    station's detections)."""
    from engine.devices.sim_stations import simulated_stations

    m = re.search(r"Place the (diffuse screen|checker board) (-?[\d.]+) mm", prompt)
    if m is None:  # the review of a station's detections: accept them
        return ""
    surface, depth = ("screen" if m.group(1) == "diffuse screen" else "board"), float(m.group(2))
    stations = state.setdefault("stations", simulated_stations(state["rig"], seed=0))
    _, camera = stations(surface, depth)
    state["bench"] = camera._bench.renderer
    print(f"[operator] {surface} at {depth:g} mm", file=sys.stderr)
    return ""


builtins.input = operator

for argv in job["commands"]:
    t0 = time.monotonic()
    code = sac(argv)
    record = {"argv": argv, "code": code, "seconds": time.monotonic() - t0,
              "captures": sum(loop.captures for loop in loops), "late_injected": sum(
                  loop.injected for loop in loops)}
    print(json.dumps(record), flush=True)
    loops.clear()
    if code != 0:
        sys.exit(code)
