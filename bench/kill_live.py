"""``sac live`` killed (SIGKILL, SIGINT, SIGTERM) at ten or more moments, then resumed.

For each moment a small live run (8 patterns, a window of 8, 40 trials, a video frame every 2
trials: 17 frames) is signalled once its folder holds a given number of video frames (or
before the first), then checked:

- no frame yet: ``out/`` must not exist (SIGINT/SIGTERM also remove the hidden staging folder;
  ``kill -9`` can leave only that, which the rerun removes), and the plain rerun completes;
- frames written: ``live.json`` must parse and list frames, ``video.avi`` must decode at least
  as many frames as ``live.json`` lists (OpenCV's reader), then ``sac live --resume`` must
  complete: every trial's frame present once, names matching ``live.json``, the video holding
  all of them, no lock or temporary file left.

    python bench/kill_live.py [--out /tmp/sac-kill-live]

Prints one line per case and a summary; exit 1 if any case fails.
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import sys
from pathlib import Path

from kill_moment import ROOT, leftovers as left_in, sac, signal_when

sys.path.insert(0, str(ROOT))

LIVE = ["live", "--scene", "soldier-walking", "--trials", "8", "--window", "8", "--frames", "40",
        "--every", "2", "--quiet"]
FRAMES = (40 - 8) // 2 + 1


def listed(folder: Path) -> list[dict] | None:
    try:
        return json.loads((folder / "live.json").read_text())["images"]
    except (OSError, ValueError, KeyError):
        return None


def png_count(folder: Path) -> int:
    return len(list((folder / "video").glob("frame_*.png"))) if (folder / "video").is_dir() else 0


def leftovers(folder: Path) -> list[str]:
    return left_in(folder, (".tmp", ".rebuild"))


def check_complete(folder: Path) -> str:
    from engine.live.video import count_readable_frames

    images = listed(folder) or []
    trials = [e["trial"] for e in images]
    names = sorted(p.name for p in (folder / "video").glob("*.png"))
    want = [f"frame_{t:06d}.png" for t in range(7, 40, 2)]
    problems = []
    if trials != list(range(7, 40, 2)):
        problems.append(f"trials {trials}")
    if names != want or [Path(e["file"]).name for e in images] != want:
        problems.append(f"files {names[:3]}...")
    decoded = count_readable_frames(folder / "video.avi")
    if decoded != FRAMES:
        problems.append(f"video decodes {decoded} frames")
    if json.loads((folder / "live.json").read_text()).get("state") != "done":
        problems.append("live.json not done")
    if leftovers(folder):
        problems.append(f"left {leftovers(folder)}")
    return "; ".join(problems)


def run() -> int:
    from engine.live.video import count_readable_frames

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/sac-kill-live")
    args = parser.parse_args()
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    sys.path.insert(0, str(ROOT / "bench"))
    from timing import cpu_model

    print(f"CPU: {cpu_model()}")
    cases = [(signal.SIGKILL, None), (signal.SIGINT, None), (signal.SIGTERM, None),
             (signal.SIGKILL, 1), (signal.SIGKILL, 3), (signal.SIGKILL, 8), (signal.SIGKILL, 16),
             (signal.SIGINT, 1), (signal.SIGINT, 6), (signal.SIGINT, 12),
             (signal.SIGTERM, 2), (signal.SIGTERM, 10)]
    failures = 0
    for k, (sig, frames) in enumerate(cases):
        folder = out / f"case-{k}"
        proc = sac(*LIVE, "--out", str(folder))
        # with no frame yet: 3 s, while the bench is being built
        moment, err = signal_when(proc, None if frames is None else lambda: (
            len(listed(folder) or []) >= frames), sig=sig, wait_s=3.0, poll_s=0.02)
        existed = folder.is_dir()
        entries = listed(folder) if existed else None
        decoded = count_readable_frames(folder / "video.avi") if existed else 0
        pngs = png_count(folder) if existed else 0
        stage = folder.with_name(f".{folder.name}.creating")
        problems = []
        if existed:
            if not entries:
                problems.append("folder without a listed frame")
            elif decoded < len(entries):
                problems.append(f"video decodes {decoded} < {len(entries)} listed")
            again = sac("live", "--resume", "--quiet", "--out", str(folder))
        else:
            if stage.exists() and sig != signal.SIGKILL:
                problems.append("staging folder left after a catchable signal")
            again = sac(*LIVE, "--out", str(folder))
        _, err2 = again.communicate()
        if again.returncode != 0:
            problems.append(f"{'resume' if existed else 'rerun'} rc {again.returncode}: "
                            f"{err2.strip()[-200:]}")
        else:
            bad = check_complete(folder)
            if bad:
                problems.append(bad)
        if stage.exists():
            problems.append("staging folder left after the rerun")
        failures += bool(problems)
        said = err.strip().splitlines()[-1][:110] if err.strip() else "-"
        print(f"{signal.Signals(sig).name:7} at {'no frame yet' if frames is None else f'{frames:2d} frames':>12}"
              f" ({moment:4.1f} s): folder {'kept   ' if existed else 'absent '} listed "
              f"{len(entries or []):2d} png {pngs:2d} video {decoded:2d}; "
              f"{'resume' if existed else 'rerun '} -> {'ok' if not problems else 'FAIL: ' + ' | '.join(problems)}"
              f"\n        said: {said}")
    print(f"{len(cases) - failures} of {len(cases)} cases ok")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(run())
