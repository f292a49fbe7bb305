"""Hardware in the loop at several depths, with radiometry: ``sac calibrate`` through the real
fullscreen window on an Xvfb screen and pylon's emulated camera, only the optics simulated
(the harness of ``tests/hil``), against the simulator's truth.

Figures printed (one run on this machine; its CPU model is printed):
1. geometry: mean and max distance of every device's measured homography from the truth over
   the reference grid (goal: mean <= 0.3 reference px), region IoU, parallax error;
2. camera response: the measured curve against the true one as a fraction of full scale
   (both 1 at code 4000, 0 at the black level), largest difference over codes 64..4000;
3. projector response: the measured ramp against the true codes -> light (normalised 0 at
   code 0, 1 at the top code), largest difference, and the light at half level.

With ``--gamma G`` the rig is the demo with a gamma-G camera and a gamma-G projector (as in
``tests/calib/test_procedure.py``), so the responses have something to find; 1 is the demo.
The suite's test (``tests/hil/test_loop_xvfb.py``) runs one depth without radiometry: this
run takes minutes.

Run: PYTHONPATH=. python bench/bench_hil.py [--depths 40,80] [--gamma 2.2]
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from timing import cpu_model  # noqa: E402  (bench/ is on the path: python bench/bench_hil.py)
from tests.hil.loop import HAVE_PYLON, run_loop  # noqa: E402


def rig_file(folder: Path, gamma: float) -> str:
    """The demo rig, or a copy with gamma-``gamma`` camera and projector."""
    if gamma == 1.0:
        return "demo"
    from engine.rigs.schema import load_rig_document

    doc = load_rig_document("demo")
    doc["name"] = f"demo-gamma-{gamma:g}"
    doc["camera"].update(response="gamma", response_gamma=gamma)
    doc["projector"]["gamma"] = gamma
    path = folder / "rig.json"
    path.write_text(json.dumps(doc))
    return str(path)


def response_figures(measured, truth) -> dict:
    from engine.calib.radiometric import Response

    cam_m = Response.from_json(measured.radiometry["camera"])
    cam_t = Response.from_json(truth.radiometry["camera"])
    codes = np.linspace(64, 4000, 40)
    ours = np.interp(codes, cam_m.codes, cam_m.linear[:, 0])
    true = np.interp(codes, cam_t.codes, cam_t.linear[:, 0])
    camera_err = np.abs(ours / ours[-1] - true / true[-1]).max()
    proj_m = Response.from_json(measured.radiometry["projector"])
    top = proj_m.max_code
    levels = np.arange(top + 1.0)
    if "projector" in truth.radiometry:
        proj_t = Response.from_json(truth.radiometry["projector"])
        true_p = np.interp(levels, proj_t.codes, proj_t.linear[:, 0])
    else:
        true_p = levels / top  # a linear projector
    true_p = (true_p - true_p[0]) / (true_p[-1] - true_p[0])
    ours_p = np.interp(levels, proj_m.codes, proj_m.linear[:, 0])
    return {"camera_max_err": float(camera_err),
            "projector_max_err": float(np.abs(ours_p - true_p).max()),
            "projector_half_level": [float(np.interp(top / 2, levels, ours_p)),
                                     float(np.interp(top / 2, levels, true_p))]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--depths", default="40,80")
    parser.add_argument("--gamma", type=float, default=1.0)
    args = parser.parse_args()
    if not HAVE_PYLON:
        print("pypylon is not installed ('sac-confocal[pylon]')")
        return 1
    from engine.calib.io import load_calibration
    from engine.calib.procedure import compare_with_truth
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    work = Path(tempfile.mkdtemp(prefix="sac-hil-"))
    rig = rig_file(work, args.gamma)
    bench = {"schema": "sac-bench", "schema_version": 1, "name": "loop", "rig": rig,
             "calibration": None,
             "projector": {"adapter": "fullscreen", "screen": "PROJ", "backend": "raster"},
             "camera": {"adapter": "pylon", "pixel_format": "Mono16", "trigger": "software"},
             "timing": {"settle_s": 0.0, "capture_timeout_s": 10.0, "present_timeout_s": 10.0,
                        "max_retries": 3}}
    (work / "loop.json").write_text(json.dumps(bench))
    started = time.perf_counter()
    proc = run_loop(work, [["calibrate", "--bench", "loop.json", "--out", "calib.json",
                            "--depths", args.depths]], scene="screen", timeout_s=3600)
    wall = time.perf_counter() - started
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)  # the loop child and Xvfb
    record = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")][-1]
    spec = load_rig(rig)
    measured = load_calibration(work / "calib.json", rig_name=spec.name)
    truth = calibration_from_truth(build_rig(spec))
    geo = compare_with_truth(measured, truth)
    radio = response_figures(measured, truth)
    print(f"CPU: {cpu_model()}")
    print(f"sac calibrate --bench loop.json --depths {args.depths} (radiometry on), rig {spec.name}, "
          f"through Xvfb + pylon emulator: {record['captures']} captures in {wall:.0f} s wall "
          f"({usage.ru_utime + usage.ru_stime:.0f} s CPU in the child processes)")
    print(f"geometry vs truth: mean {geo['mean_ref_px']:.3f} ref px (goal <= 0.3), max "
          f"{geo['max_ref_px']:.3f}, region IoU >= {geo['min_iou']:.3f}, parallax "
          f"{100 * geo['parallax_rel_err']:.2f} %")
    print(f"camera response vs truth: largest difference {100 * radio['camera_max_err']:.1f} % "
          "of full scale over codes 64..4000")
    half_m, half_t = radio["projector_half_level"]
    print(f"projector response vs truth: largest difference {100 * radio['projector_max_err']:.1f} "
          f"% of full white; light at half level {half_m:.3f} measured, {half_t:.3f} true")
    return 0


if __name__ == "__main__":
    sys.exit(main())
