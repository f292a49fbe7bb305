"""Every bad-pose-input case of tests/recon/test_posed_bad_input.py run as a user runs it
(``python -m engine.cli.main refocus ...`` under ``/usr/bin/time``): exit code, wall time,
peak memory, whether an output folder was left, and the one line printed (issues 20, 21).

    PYTHONPATH=. python bench/refocus_bad_input_table.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    sys.path.insert(0, str(ROOT / "tests" / "recon"))
    import test_posed_bad_input as cases

    print(f"{'case':>32} | rc | wall s | peak MB | left | message")
    for name in sorted(cases.CASES):
        with tempfile.TemporaryDirectory() as tmp:
            args = [str(a) for a in cases.CASES[name][0](Path(tmp) / "in")]
            if "--depths" not in args:
                args += ["--depths", "0"]
            cmd = ["/usr/bin/time", "-f", "%e %M", sys.executable, "-m", "engine.cli.main", "refocus",
                   *args, "--out", f"{tmp}/out", "--quiet"]
            done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                                  env={**os.environ, "PYTHONPATH": str(ROOT)})
            lines = done.stderr.strip().splitlines()
            wall, kb = lines[-1].split()
            message = " / ".join(line for line in lines[:-1] if not line.startswith("Command exited"))
            print(f"{name:>32} | {done.returncode:2d} | {float(wall):6.2f} | {int(kb) / 1024:7.0f} | "
                  f"{'yes' if os.path.exists(f'{tmp}/out') else 'no':>4} | {message[:150]}")


if __name__ == "__main__":
    main()
