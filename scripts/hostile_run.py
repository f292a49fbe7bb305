"""Issue 21's hidden-style run: hostile and careless input on every surface it names.

Each case runs one ``sac`` command in a fresh folder under ``/usr/bin/time -v`` and must end
in one of two ways: refused (exit 2, one ``sac: error:`` line, nothing else on stderr) or
accepted and valid (exit 0 and the case's own check of what it wrote). In both, nothing may be
left behind that the command did not promise (no half-written folder, lock or temporary
file), and each case must stay under 30 s and 2 GB resident. The table per class is printed
at the end. The pose-file/refocus classes belong to ``scripts`` of the poses work.

    python scripts/hostile_run.py [--out /tmp/sac-hostile] [--only CLASS]

Exit 1 when a case fails.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "bench")]

LIMIT_S, LIMIT_KB = 30.0, 2 * 1024 * 1024
SAC = [sys.executable, "-m", "engine.cli.main"]


class Case:
    def __init__(self, klass, name, argv, *, setup=None, during=None, expect="refuse",
                 check=None, keep=(), says=None):
        self.klass, self.name, self.argv = klass, name, argv
        self.setup, self.during, self.expect, self.check = setup, during, expect, check
        self.keep, self.says = set(keep), says


def signal_sac(proc, sig, *, after_s: float) -> None:
    """Send ``sig`` to the sac process under /usr/bin/time (time itself would take it)."""
    time.sleep(after_s)
    try:
        children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    except OSError:
        children = []
    for pid in children:
        try:
            os.kill(int(pid), sig)
        except OSError:
            pass


def signal_when(proc, sig, path: Path, *, after_s: float = 1.0, limit_s: float = 100.0) -> None:
    """``signal_sac`` once ``path`` exists (the run got that far), or after ``limit_s``."""
    start = time.monotonic()
    while not path.exists() and proc.poll() is None and time.monotonic() - start < limit_s:
        time.sleep(0.1)
    signal_sac(proc, sig, after_s=after_s)


def tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def run_case(case: Case, folder: Path) -> tuple[bool, str, float, int]:
    folder.mkdir(parents=True)
    if case.setup:
        case.setup(folder)
    before = tree(folder)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [a(folder) if callable(a) else a for a in case.argv]
    proc = subprocess.Popen(["/usr/bin/time", "-v", *SAC, *argv], cwd=folder, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if case.during:
        case.during(folder, proc)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        return False, "hung (killed after 120 s)", 120.0, 0
    timing, said = [], []
    for line in err.splitlines():
        (timing if line.startswith("\t") or line.startswith("Command ") else said).append(line)
    wall = next((l for l in timing if "Elapsed (wall clock)" in l), "0:0")
    minutes, _, seconds = wall.rsplit(" ", 1)[-1].rpartition(":")
    wall_s = float(seconds) + 60 * float(minutes.split(":")[-1] or 0)
    rss = int(next((l.split()[-1] for l in timing if "Maximum resident" in l), "0"))
    rc = proc.returncode
    problems = []
    said = [l for l in said if l.strip() and not l.startswith(("Command exited", "Command terminated"))]
    errors = [l for l in said if l.startswith("sac")]
    if case.expect == "refuse" or (case.expect == "either" and rc != 0):
        if rc not in (2, 130):
            problems.append(f"rc {rc}")
        if len(errors) != 1 or any("Traceback" in l for l in said):
            problems.append(f"{len(errors)} sac lines, {len(said)} lines: {said[-3:]}")
        if case.says and not re.search(case.says, " ".join(errors)):
            problems.append(f"message lacks {case.says!r}")
        left = tree(folder) - before - case.keep
        if left:
            problems.append(f"left behind {sorted(left)[:4]}")
    elif rc != 0:
        problems.append(f"rc {rc}: {said[-2:]}")
    if case.check and rc == 0:
        bad = case.check(folder)
        if bad:
            problems.append(bad)
    if wall_s > LIMIT_S:
        problems.append(f"{wall_s:.0f} s")
    if rss > LIMIT_KB:
        problems.append(f"{rss / 1024:.0f} MB")
    message = (errors[-1] if errors else (said[-1] if said else "")).strip()
    return not problems, "; ".join(problems) or message, wall_s, rss


# --- fixtures ---------------------------------------------------------------------------

def plan_fixture(cache: Path) -> Path:
    """A calibration plan of the demo rig (one depth, no radiometry) with the dry run's
    captures, made once and hard-linked into each case."""
    folder = cache / "plan"
    if not (folder / "manifest.json").exists():
        from engine.bench.calib_plan import write_calibration_plan

        shutil.rmtree(folder, ignore_errors=True)
        write_calibration_plan(folder, "demo", depths_mm=(40.0,), radiometry=False,
                               save_captures=True)
    return folder


def linked_plan(plan: Path, dest: Path) -> Path:
    copy = dest / "plan"
    (copy / "frames").mkdir(parents=True)
    shutil.copy(plan / "manifest.json", copy / "manifest.json")
    for p in (plan / "frames").iterdir():
        os.link(p, copy / "frames" / p.name)
    return copy


def edit_manifest(folder: Path, path, value):
    doc = json.loads((folder / "plan" / "manifest.json").read_text())
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    (folder / "plan" / "manifest.json").write_text(json.dumps(doc))


# --- the classes ------------------------------------------------------------------------

def build_cases(cache: Path) -> list[Case]:
    from storage.bombs import bombs, encoded
    from bench.test_plan_manifest import HOSTILE

    import numpy as np

    plan = plan_fixture(cache)
    first = sorted((plan / "frames").iterdir())[0].name
    out: list[Case] = []
    CAL = ["calibrate", "--from", "plan", "--out", "c.json", "--quiet"]

    # 1. calibration-plan manifest through read_json/Fields (issue's 7 and more)
    for path, value, names in HOSTILE:
        out.append(Case("1 plan manifest", f"{'.'.join(map(str, path))}={value!r}"[:40], CAL,
                        setup=lambda f, p=path, v=value: (linked_plan(plan, f), edit_manifest(f, p, v)),
                        says=re.escape(names), keep=()))
    for raw, label in ((b"", "empty"), (b"{", "cut"), (b"[]", "a list"), (b'{"a":' * 100 + b"1" + b"}" * 100, "deep"),
                       (b"\xff\xfe", "not UTF-8"), (b'{"schema": "sac-calibration-plan", "schema_version": 9}', "newer")):
        out.append(Case("1 plan manifest", f"file {label}", CAL,
                        setup=lambda f, r=raw: (linked_plan(plan, f), (f / "plan" / "manifest.json").write_bytes(r))))

    # 2. one guarded image reader: header sizes, files cut short, not images
    ramp = (np.arange(64 * 80) % 251).astype(np.uint8).reshape(64, 80)
    for name, data in sorted(bombs().items()):
        out.append(Case("2 image files", f"calibrate capture: {name}", CAL,
                        setup=lambda f, d=data: (linked_plan(plan, f), (f / "plan/frames" / first).unlink(),
                                                 (f / "plan/frames" / first).write_bytes(d))))
        out.append(Case("2 image files", f"projector frame: {name}",
                        ["simulate", "--rig", "demo", "--scene", "screen", "--projector-frame", "x.png",
                         "--out", "o"], setup=lambda f, d=data: (f / "x.png").write_bytes(d),
                        keep={"x.png"}))
        out.append(Case("2 image files", f"pattern mask: {name}",
                        ["patterns", "--family", "mask", "--mask", "m.png", "--out", "s.png"],
                        setup=lambda f, d=data: (f / "m.png").write_bytes(d), keep={"m.png"}))
    out.append(Case("2 image files", "pattern mask: a whole 256x256 PNG (accepted)",
                    ["patterns", "--family", "mask", "--mask", "m.png", "--out", "s.png"],
                    setup=lambda f: (f / "m.png").write_bytes(encoded(np.full((256, 256), 128, np.uint8), ".png")),
                    expect="accept", check=lambda f: "" if (f / "s.png").is_file() else "no strip"))
    out.append(Case("2 image files", "pattern mask: a cut .npy",
                    ["patterns", "--family", "mask", "--mask", "m.npy", "--out", "s.png"],
                    setup=lambda f: (np.save(f / "m.npy", np.zeros((256, 256), np.float32)),
                                     (f / "m.npy").write_bytes((f / "m.npy").read_bytes()[:-100])),
                    keep={"m.npy"}))

    # 4. live memory bombs, planned before allocating
    LIVE = ["live", "--scene", "soldier", "--quiet", "--out", "o"]
    for extra, says in ((["--frames", "8", "--window", "4096", "--trials", "4096", "--dlp", "dlpc900"], "less than --window"),
                        (["--frames", "5000", "--window", "4096", "--trials", "4096", "--dlp", "dlpc900"], "of memory"),
                        (["--ring", "100000", "--frames", "40"], "of memory"),
                        (["--ring", "20000", "--frames", "40"], "of memory"),
                        (["--window", "8192", "--trials", "16", "--frames", "9000"], "of memory")):
        out.append(Case("4 live memory", " ".join(extra), [*LIVE, *extra], says=says))

    # 5. bench-file timing bounded in bench show, acquire and sweep alike
    base = {"schema": "sac-bench", "schema_version": 1, "name": "b", "rig": "demo",
            "projector": {"adapter": "simulated"}, "camera": {"adapter": "simulated"}}
    hostile_timing = [("timing", "max_retries", 1e9), ("timing", "max_retries", 10**9), ("timing", "max_retries", -1),
                      ("timing", "settle_s", 1e9), ("timing", "settle_s", -1), ("timing", "settle_s", "1"),
                      ("timing", "capture_timeout_s", 0), ("timing", "capture_timeout_s", 1e300),
                      ("timing", "present_timeout_s", -5), ("timing", "present_timeout_s", 1e9),
                      ("camera", "exposure_s", 1e300), ("camera", "exposure_s", 0), ("camera", "gain", -1),
                      ("camera", "gain", 1e12), ("simulation", "seed", -5), ("simulation", "seed", 2**40),
                      ("simulation", "seed", 1.5), ("timing", "zz", 1)]
    for section, key, value in hostile_timing:
        doc = json.loads(json.dumps(base))
        doc.setdefault(section, {})[key] = value
        for command in (["bench", "show", "b.json"],
                        ["acquire", "--bench", "b.json", "--trials", "2", "--out", "s", "--quiet"],
                        ["sweep", "--bench", "b.json", "--depths=-3:3:3", "--trials", "2", "--out", "w", "--quiet"]):
            if command[0] != "bench" and section != "timing":
                continue
            out.append(Case("5 bench timing", f"{command[0]} {section}.{key}={value!r}", command,
                            setup=lambda f, d=doc: (f / "b.json").write_text(json.dumps(d)),
                            keep={"b.json"}, says=re.escape(key)))

    for timing in ({"settle_s": 0.5, "max_retries": 5}, {"capture_timeout_s": 30, "present_timeout_s": 2},
                   {"max_retries": 100, "settle_s": 60}):
        doc = {**json.loads(json.dumps(base)), "timing": timing}
        out.append(Case("5 bench timing", f"bench show {timing} (accepted)", ["bench", "show", "b.json"],
                        setup=lambda f, d=doc: (f / "b.json").write_text(json.dumps(d)), keep={"b.json"},
                        expect="accept"))

    # 6. plan --calibration depths validated before any write
    for depths in ["nan", "0", "", "inf", "1e12", "-inf", "-5", "40,40", "40,abc", "40;80",
                   "0x10", "1e-400", ",".join(str(d) for d in range(1, 201)),
                   ",".join(str(d) for d in range(1, 18)), "40,1100", "1200", "40,nan", " ", ",,",
                   "1e309", "40,-0"]:
        out.append(Case("6 plan depths", repr(depths),
                        ["plan", "--calibration", f"--depths={depths}", "--out", "p", "--quiet"],
                        says="--depths"))
    out.append(Case("6 plan depths", "into a non-empty folder",
                    ["plan", "--calibration", "--out", "p", "--quiet"],
                    setup=lambda f: ((f / "p").mkdir(), (f / "p" / "mine").write_text("x")),
                    keep={"p", "p/mine"}, says="not empty"))
    out.append(Case("6 plan depths", "SIGINT during the dry run",
                    ["plan", "--calibration", "--out", "p", "--quiet"],
                    during=lambda f, proc: signal_when(proc, signal.SIGINT, f / ".p.creating", after_s=3),
                    says="interrupted"))

    # 7. truncated / damaged camera RAW
    from conftest import SHARED_DATA

    dng = (SHARED_DATA / "raw-blackmagic-dng/Blackmagic.dng").read_bytes()
    kdc = (SHARED_DATA / "raw-kodak-dc50/RAW_KODAK_DC50.KDC").read_bytes()
    stem = first.split(".")[0]
    raws = []
    for label, data, suffix in (("DNG cut to 100 B", dng[:100], ".dng"), ("DNG cut in half", dng[:len(dng) // 2], ".dng"),
                                ("DNG cut to 10 kB", dng[:10000], ".dng"), ("KDC cut in half", kdc[:len(kdc) // 2], ".KDC"),
                                ("KDC cut to 1 kB", kdc[:1000], ".KDC"), ("NEF of text", b"not a raw file" * 50, ".NEF"),
                                ("empty CR2", b"", ".CR2"), ("DNG, zeros", b"\0" * 5000, ".dng")):
        raws.append((label, data, suffix))
    for fraction in (0.05, 0.1, 0.25, 0.4, 0.6, 0.75, 0.9, 0.99):
        raws.append((f"DNG cut at {fraction:.0%}", dng[:int(len(dng) * fraction)], ".dng"))
        raws.append((f"KDC cut at {fraction:.0%}", kdc[:int(len(kdc) * fraction)], ".KDC"))
    for label, data, suffix in raws:
        out.append(Case("7 RAW files", f"calibrate capture: {label}", CAL,
                        setup=lambda f, d=data, s=suffix: (linked_plan(plan, f), (f / "plan/frames" / first).unlink(),
                                                           (f / "plan/frames" / f"{stem}{s}").write_bytes(d))))

    # 8. live with an empty folder camera (the kill moments: bench/kill_live.py)
    def calib_file(f):
        from engine.calib.io import save_calibration
        from engine.rigs.build import build_rig
        from engine.rigs.schema import load_rig_document, rig_from_dict
        from engine.sim.truth import calibration_from_truth

        save_calibration(f / "c.json", calibration_from_truth(build_rig(rig_from_dict(load_rig_document("demo")))))
        (f / "empty").mkdir()

    out.append(Case("8 live output", "empty folder camera",
                    ["live", "--projector", "null", "--camera", "folder:empty", "--calib", "c.json",
                     "--trials", "4", "--window", "4", "--frames", "8", "--quiet", "--out", "o"],
                    setup=calib_file, keep={"c.json", "empty"}, says="no new file"))
    # a window of 32 trials: the first video frame comes long after the signal at 6 s
    SLOW_LIVE = ["live", "--scene", "soldier", "--trials", "8", "--window", "32", "--frames", "40",
                 "--out", "o"]
    for sig in (signal.SIGINT, signal.SIGTERM):
        out.append(Case("8 live output", f"{sig.name} before the first frame", SLOW_LIVE,
                        during=lambda f, proc, s=sig: signal_when(proc, s, f / ".o.creating"),
                        says="no folder is left"))
    for extra, says in ((["--window", "20", "--trials", "16"], "not a multiple"), (["--every", "0"], "--every"),
                        (["--rate-hz", "inf"], "--rate-hz"), (["--video-fps", "0"], "--video-fps"),
                        (["--bin", "3"], "--bin"), (["--aim", "x@1"], "--aim"), (["--aim", "5@-1"], "--aim"),
                        (["--ring", "-1"], "--ring"), (["--frames", "0"], "--frames"),
                        (["--trials", "nan"], "--trials"), (["--depth-mm", "1e9"], "--depth-mm"),
                        (["--scene", "nosuch"], "nosuch"), (["--rig", "nosuch"], "nosuch")):
        out.append(Case("8 live output", " ".join(extra), [*LIVE, *extra], says=says))
    out.append(Case("8 live output", "--out names a file", ["live", "--out", "o"],
                    setup=lambda f: (f / "o").write_text("x"), keep={"o"}, says="is a file"))
    out.append(Case("8 live output", "--resume of a damaged live.json", ["live", "--resume", "--out", "o"],
                    setup=lambda f: ((f / "o").mkdir(), (f / "o" / "live.json").write_text('{"schema": 1')),
                    keep={"o", "o/live.json"}, says="live report"))

    def live_valid(f):
        from engine.live.video import count_readable_frames

        report = json.loads((f / "o" / "live.json").read_text())
        names = [Path(e["file"]).name for e in report["images"]]
        if names != sorted(p.name for p in (f / "o" / "video").iterdir()):
            return f"files {names} do not match live.json"
        if count_readable_frames(f / "o" / "video.avi") != len(names) or report["state"] != "done":
            return "video or state wrong"
        return ""

    out.append(Case("8 live output", "a small run (accepted)",
                    ["live", "--scene", "soldier", "--trials", "4", "--window", "4", "--frames", "8",
                     "--every", "2", "--quiet", "--out", "o"], expect="accept", check=live_valid))
    out.append(Case("8 live output", "--out a non-empty folder",
                    ["live", "--out", "o"], setup=lambda f: ((f / "o").mkdir(), (f / "o" / "x").write_text("x")),
                    keep={"o", "o/x"}, says="not empty"))
    out.append(Case("8 live output", "--resume of nothing", ["live", "--resume", "--out", "o"],
                    says="nothing to resume"))

    # 10. calibrate --from path escapes, confined like the session reader
    def escape_capture(f):
        linked_plan(plan, f)
        (f / "outside.tiff").write_bytes((f / "plan/frames" / first).read_bytes())
        (f / "plan/frames" / first).unlink()
        (f / "plan/frames" / first).symlink_to(f / "outside.tiff")

    def escape_frames(f):
        linked_plan(plan, f)
        os.rename(f / "plan/frames", f / "frames-elsewhere")
        (f / "plan/frames").symlink_to(f / "frames-elsewhere")

    def escape_manifest(f):
        linked_plan(plan, f)
        os.rename(f / "plan/manifest.json", f / "m.json")
        (f / "plan/manifest.json").symlink_to(f / "m.json")

    def fifo_capture(f):
        linked_plan(plan, f)
        (f / "plan/frames" / first).unlink()
        os.mkfifo(f / "plan/frames" / first)

    def folder_capture(f):
        linked_plan(plan, f)
        (f / "plan/frames" / first).unlink()
        (f / "plan/frames" / first).mkdir()

    for label, setup, keep, says in (
            ("symlinked capture", escape_capture, {"outside.tiff"}, "outside the plan folder"),
            ("symlinked frames folder", escape_frames, set(), "outside the plan folder"),
            ("symlinked manifest", escape_manifest, {"m.json"}, "outside the plan folder"),
            ("FIFO capture", fifo_capture, set(), "not a regular file"),
            ("folder capture", folder_capture, set(), "a folder")):
        out.append(Case("10 plan paths", label, CAL, setup=setup, keep=keep, says=says))
    for name in ("/etc/passwd", "../../x", "..", "a/b", "", "x" * 200, "frame 1", "C:\\x", "~root", "0\x00"):
        out.append(Case("10 plan paths", f"frame name {name[:20]!r}", CAL,
                        setup=lambda f, n=name: (linked_plan(plan, f),
                                                 edit_manifest(f, ("groups", 0, "frames", 0, "name"), n)),
                        says="name"))

    # 11. late checks and advice built from what is on disk
    for extra, says in ((["--aim", "5000@20", "--frames", "40"], "5000"),
                        (["--aim", "5@100", "--frames", "40"], "never reached"),
                        (["--aim", "nan@3", "--frames", "40"], "--aim"),
                        (["--aim", "1e400@3", "--frames", "40"], "--aim"),
                        (["--save-ring", "r", "--frames", "40"], "--ring"),
                        (["--ring", "2", "--save-ring", "o", "--frames", "40"], "another folder")):
        out.append(Case("11 late checks", " ".join(extra), [*LIVE, "--trials", "8", "--window", "8", *extra], says=says))
    out.append(Case("11 late checks", "--save-ring into a non-empty folder",
                    [*LIVE, "--ring", "2", "--save-ring", "r", "--frames", "40"],
                    setup=lambda f: ((f / "r").mkdir(), (f / "r" / "x").write_text("x")), keep={"r", "r/x"},
                    says="not empty"))
    # --settle-s 30: the first frame waits 30 s after it is shown; the signal comes before
    ACQ = ["acquire", "--rig", "demo", "--scene", "soldier", "--trials", "4", "--settle-s", "30",
           "--out", "s"]
    for sig in (signal.SIGINT, signal.SIGTERM):
        out.append(Case("11 advice", f"acquire: {sig.name} before the first frame", ACQ,
                        during=lambda f, proc, s=sig: signal_when(proc, s, f / "s" / "manifest.json"),
                        says="nothing was written \\(no folder is left\\)"))

    out.append(Case("11 advice", "acquire: empty folder camera (capture fails at step 0)",
                    ["acquire", "--projector", "null", "--camera", "folder:empty", "--calib", "c.json",
                     "--timeout-s", "0.5", "--retries", "1", "--trials", "2", "--out", "s", "--quiet"],
                    setup=calib_file, keep={"c.json", "empty"},
                    says="nothing was written \\(no folder is left\\)"))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/sac-hostile")
    parser.add_argument("--only", default=None, help="run the classes whose name has this text")
    args = parser.parse_args()
    out = Path(args.out)
    cache = out / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    from timing import cpu_model

    print(f"CPU: {cpu_model()}; limits {LIMIT_S:g} s and {LIMIT_KB // 1024} MB per case")
    table = defaultdict(lambda: {"cases": 0, "refused": 0, "accepted": 0, "failed": 0,
                                 "max_s": 0.0, "max_mb": 0.0})
    selected = [c for c in build_cases(cache) if args.only is None or args.only in c.klass]
    for k, case in enumerate(selected):
        folder = out / "cases" / f"{k:03d}"
        shutil.rmtree(folder, ignore_errors=True)
        ok, message, wall_s, rss = run_case(case, folder)
        row = table[case.klass]
        row["cases"] += 1
        row["failed"] += not ok
        if ok:
            row["accepted" if case.expect == "accept" else "refused"] += 1
        row["max_s"] = max(row["max_s"], wall_s)
        row["max_mb"] = max(row["max_mb"], rss / 1024)
        print(f"{'ok  ' if ok else 'FAIL'} {case.klass:>16} | {case.name[:48]:48} | {wall_s:5.1f} s "
              f"{rss / 1024:6.0f} MB | {message[:150]}", flush=True)
    print()
    print(f"{'class':>16} | cases | refused in one line | accepted and valid | failed | max s | max MB")
    for klass in sorted(table, key=lambda k: (int(k.split()[0]), k)):
        r = table[klass]
        print(f"{klass:>16} | {r['cases']:5d} | {r['refused']:19d} | {r['accepted']:18d} | "
              f"{r['failed']:6d} | {r['max_s']:5.1f} | {r['max_mb']:6.0f}")
    failed = sum(r["failed"] for r in table.values())
    print(f"{sum(r['cases'] for r in table.values())} cases, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
