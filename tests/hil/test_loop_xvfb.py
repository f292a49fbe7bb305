"""Hardware in the loop: only the optics are simulated.

Projector frames leave through the real fullscreen window on an Xvfb screen; the screen's
pixels are read back from the X server, lit through the simulated mirrors and scene, and
return through pylon's emulated camera into the sequencer. Real ``sac`` commands run on a
bench file: ``sac bench check``, ``sac calibrate`` (its operator prompts answered by moving the
simulated screen and board), ``sac acquire`` (with a late frame injected) and ``sac
reconstruct``; the same plan on the simulated bench is the in-memory reference.
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .loop import HAVE_PYLON, run_loop

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "devices"))
import xvfb_screens  # noqa: E402

BENCH = {"schema": "sac-bench", "schema_version": 1, "name": "loop", "rig": "demo",
         "calibration": None,
         "projector": {"adapter": "fullscreen", "screen": "PROJ", "backend": "raster"},
         "camera": {"adapter": "pylon", "pixel_format": "Mono16", "trigger": "software"},
         "timing": {"settle_s": 0.0, "capture_timeout_s": 10.0, "present_timeout_s": 10.0,
                    "max_retries": 3}}
ACQUIRE = ["--pattern", "sinuous", "--trials", "16", "--seed", "3", "--scene", "blocks"]

pytestmark = [pytest.mark.xvfb,
              pytest.mark.skipif(not HAVE_PYLON, reason="pypylon not installed ('sac-confocal[pylon]')"),
              pytest.mark.skipif(xvfb_screens.XVFB is None or not xvfb_screens.HAVE_XLIBS,
                                 reason="needs Xvfb, libX11 and libXrandr")]


def sac(*argv, cwd):
    return subprocess.run([sys.executable, "-m", "engine.cli.main", *map(str, argv)], cwd=cwd,
                          capture_output=True, text=True)


def ncc(a, b):
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    work = tmp_path_factory.mktemp("loop")
    (work / "loop.json").write_text(json.dumps(BENCH))
    return work


@pytest.fixture(scope="module")
def calibrated(work):
    proc = run_loop(work, [["bench", "check", "loop.json", "--cards", "4", "--json", "check.json"],
                           ["calibrate", "--bench", "loop.json", "--out", "calib.json",
                            "--depths", "40", "--no-radiometry"]], scene="screen", late_at=60)
    return work, proc


def test_bench_check_measures_the_loop(calibrated):
    work, proc = calibrated
    report = json.loads((work / "check.json").read_text())
    assert report["frame_shape"] == [1, 1152, 1152] and report["dtype"] == "uint16"
    assert report["bit_depth"] == 16 and report["camera"]["pixel_format"] == "Mono16"
    assert report["seen"] == 4 and report["unreadable"] == 0 and report["mismatched"] == 0
    assert report["presentation"]["frames"] == 30 and report["median_latency_s"] > 0


def test_calibration_through_the_loop_matches_the_simulators_truth(calibrated):
    from engine.calib.io import load_calibration
    from engine.calib.procedure import compare_with_truth
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    work, proc = calibrated
    assert proc.stderr.count("[operator]") == 4  # every station was set up when asked
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    # capture 60 (P0's Gray code) showed the frame before: caught by the id on the card
    # (the bench check before it took fewer captures), taken again
    assert records[1]["late_injected"] == 1
    assert "1 calibration captures showed another frame and were taken again" in proc.stdout
    measured = load_calibration(work / "calib.json", rig_name="demo")
    cmp = compare_with_truth(measured, calibration_from_truth(build_rig(load_rig("demo"))))
    print(f"loop calibration vs truth: mean {cmp['mean_ref_px']:.3f} ref px, max "
          f"{cmp['max_ref_px']:.3f}, parallax {100 * cmp['parallax_rel_err']:.2f} %")
    assert cmp["mean_ref_px"] <= 0.3 and cmp["min_iou"] >= 0.95
    assert cmp["parallax_rel_err"] < 0.01


def test_confocal_image_through_the_loop_equals_the_in_memory_run_and_a_late_frame_is_retaken(
        calibrated):
    import tifffile

    work, _ = calibrated
    run_loop(work, [["acquire", "--bench", "loop.json", "--calib", "calib.json", *ACQUIRE,
                     "--out", "loop-session", "--quiet"],
                    ["reconstruct", "loop-session", "--out", "loop-recon"]],
             scene="blocks", late_at=6)
    memory = sac("acquire", "--calib", "calib.json", *ACQUIRE, "--out", "memory-session",
                 "--quiet", cwd=work)
    assert memory.returncode == 0, memory.stderr
    assert sac("reconstruct", "memory-session", "--out", "memory-recon", cwd=work).returncode == 0
    a = tifffile.imread(work / "loop-recon" / "confocal-normalized.tif").astype(float)
    b = tifffile.imread(work / "memory-recon" / "confocal-normalized.tif").astype(float)
    score = ncc(a, b)
    print(f"confocal NCC loop vs in-memory: {score:.4f}")
    assert score >= 0.99
    entries = [json.loads(line) for line in (work / "loop-session" / "journal.jsonl").read_text().splitlines()]
    retaken = [e for e in entries if e["attempts"] > 1]
    # the sixth capture showed the fifth step's frame: caught by the frame id, captured again
    assert [e["step"] for e in retaken] == [5] and retaken[0]["seen_id"] == retaken[0]["frame_id"]
    assert all(e["meta"]["camera"].startswith("pylon:") for e in entries)
