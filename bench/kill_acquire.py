"""The README's acquisition under ``kill -9`` at ten moments, and a concurrent ``--resume``.

For each moment the acquisition is killed, resumed with ``sac acquire --resume`` and checked
against an uninterrupted run of the same command: every step's frame file must have the same
CRC-32 (the simulated bench is deterministic per seed), the journal exactly one line per step,
no temporary or lock file left. Then a second writer is started while the first runs: it must
be refused in one line naming the first, and the first must finish intact.

    python bench/kill_acquire.py [--out /tmp/sac-kill] [--trials 32] [--after 1,4,8,12,17,22,27,31]

``--trials`` and ``--after`` (the journal lengths to kill at, besides before the folder and
right after it appears) make a shorter run on a loaded machine.

Prints one line per case and a summary; exit 1 if any case lost or changed a frame.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path

from kill_moment import leftovers as left_in, sac, signal_when

ACQUIRE = ["acquire", "--rig", "demo", "--scene", "soldier", "--pattern", "sinuous",
           "--tile-px", "16", "--margin-px", "2", "--depth-mm", "0", "--quiet"]


def journal(folder: Path) -> list[dict]:
    path = folder / "journal.jsonl"
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.endswith("}")]


def crcs(folder: Path) -> dict[int, list[int]]:
    return {e["step"]: e["crc32"] for e in journal(folder)}


def leftovers(folder: Path) -> list[str]:
    return left_in(folder, (".tmp",))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="/tmp/sac-kill")
    parser.add_argument("--trials", type=int, default=32, help="coded trials of the acquisition")
    parser.add_argument("--after", default="1,4,8,12,17,22,27,31",
                        help="kill after these many journaled frames (comma-separated)")
    args = parser.parse_args()
    acquire = [*ACQUIRE, "--trials", str(args.trials)]
    after = [int(n) for n in args.after.split(",") if n.strip()]
    out = Path(args.out)
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    print(f"CPU: {platform.processor() or platform.machine()}, {os.cpu_count()} cores")

    t0 = time.monotonic()
    ref = sac(*acquire, "--out", str(out / "reference"))
    ref.wait()
    duration = time.monotonic() - t0
    reference = crcs(out / "reference")
    steps = len(reference)
    print(f"uninterrupted: {steps} steps in {duration:.1f} s (rc {ref.returncode})")

    # Moments spread over the run: before the session folder exists, right after it appears,
    # and after each of ``after`` frames are journaled (by default ten moments in all).
    triggers = [("before the folder", None), ("folder just created", 0)] + \
        [(f"after {n} frames", n) for n in after]
    failures = 0
    for k, (label, lines) in enumerate(triggers):
        folder = out / f"kill-{k}"
        proc = sac(*acquire, "--out", str(folder))
        moment, _ = signal_when(proc, None if lines is None else lambda: (
            (folder / "manifest.json").exists() and len(journal(folder)) >= lines), wait_s=1.0)
        before = len(journal(folder))
        existed = folder.exists()
        # what a user does after a crash: --resume; a folder that never appeared: rerun
        resumed = sac("acquire", "--resume", "--quiet", "--out", str(folder)) if existed else \
            sac(*acquire, "--out", str(folder))
        _, err = resumed.communicate()
        got = crcs(folder)
        ok = resumed.returncode == 0 and got == reference and not leftovers(folder) \
            and len(journal(folder)) == steps
        failures += not ok
        print(f"kill -9 {label:>20} ({moment:4.1f} s): folder {'existed' if existed else 'absent '},"
              f" {before:2d} steps on disk; {'resume' if existed else 'rerun '} rc "
              f"{resumed.returncode}, {len(got)}/{steps} steps, frames "
              f"{'identical' if got == reference else 'DIFFERENT'}, leftovers "
              f"{leftovers(folder) or 'none'} -> {'ok' if ok else 'FAIL: ' + err.strip()[-200:]}")

    folder = out / "concurrent"
    first = sac(*acquire, "--out", str(folder))
    while len(journal(folder)) < 3 and first.poll() is None:
        time.sleep(0.05)
    second = sac("acquire", "--resume", "--quiet", "--out", str(folder))
    _, err2 = second.communicate()
    first.wait()
    got = crcs(folder)
    ok = (second.returncode == 2 and "being written by another process" in err2
          and err2.count("\n") == 1 and first.returncode == 0 and got == reference
          and len(journal(folder)) == steps and not leftovers(folder))
    failures += not ok
    print(f"concurrent --resume: rc {second.returncode}: {err2.strip()}")
    print(f"first writer: rc {first.returncode}, {len(journal(folder))} journal lines for "
          f"{steps} steps, frames {'identical' if got == reference else 'DIFFERENT'} -> "
          f"{'ok' if ok else 'FAIL'}")
    cases = len(triggers) + 1
    print(f"summary: {cases - failures}/{cases} cases ok")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
