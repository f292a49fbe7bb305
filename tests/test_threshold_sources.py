"""Every numeric threshold in tests/ says where it comes from (issue 22, docs/conventions.md).

``scripts/threshold-margins --unsourced`` lists the numeric assertions (bounds, exact zeros,
tolerances) that no comment or docstring gives a source for (physics, the design note, the
measured spread, the code's own guarantee). The ones found before the audit reached them are
listed in ``scripts/threshold-sources.baseline``; any other one fails here: write its source
and the worst figure seen beside it (scripts/threshold-figures measures them over seeds).
Pure text scanning: about a second.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_numeric_threshold_states_its_source():
    done = subprocess.run([sys.executable, "scripts/threshold-margins", "--unsourced", "--baseline",
                           "scripts/threshold-sources.baseline", "tests"],
                          cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, "numeric assertions without a stated source:\n" + done.stdout


def test_the_scan_finds_an_unsourced_threshold_and_accepts_a_sourced_one(tmp_path):
    (tmp_path / "test_x.py").write_text(
        "def test_a(x):\n"
        "    assert x < 0.3\n"
        "    assert (x == 0).all()\n"
        "    assert x == pytest.approx(1.0, rel=0.02)\n"
        "\n"
        "    assert abs(x) <= 2.5  # measured 1.2 over seeds 0-5: 2x\n"
        "    # exact by construction: the mask zeroes them\n"
        "    assert (x == 0).all()\n"
        "    assert x > 0 and x <= 1\n")
    done = subprocess.run([sys.executable, str(ROOT / "scripts/threshold-margins"), "--unsourced",
                           str(tmp_path)], capture_output=True, text=True)
    found = [line.split(": ", 2)[1] for line in done.stdout.splitlines()]
    assert done.returncode == 1 and found == ["bound", "exact zero", "tolerance"], done.stdout
