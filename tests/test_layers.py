"""The layers of docs/architecture.md hold: import-linter's contracts pass, and the architecture
note lists the same layers as the contracts in pyproject.toml."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    # lint-imports of the interpreter running the tests (the venv's bin dir), run from the
    # checkout so that it reads this pyproject.toml and analyses these packages.
    lint = Path(sys.executable).with_name("lint-imports")
    assert lint.is_file(), f"{lint} is missing: import-linter is in the test extra (pip install -e '.[test]')"
    # --no-cache: nothing written into the checkout, nothing stale read from it
    result = subprocess.run([str(lint), "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    report = result.stdout + result.stderr
    assert result.returncode == 0, report[-4000:]
    assert re.search(r"Contracts: (\d+) kept, 0 broken", report)


def test_architecture_note_lists_the_contracted_layers():
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    engine = next(c for c in config["contracts"] if c["type"] == "layers" and "engine.cli" in c["layers"])
    note = (ROOT / "docs" / "architecture.md").read_text()
    block = re.search(r"```layers\n(.*?)```", note, re.S).group(1)
    assert [line.strip() for line in block.splitlines() if line.strip()] == engine["layers"]
