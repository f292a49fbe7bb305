"""The distribution is not called ``sac``: that name on the package index belongs to an
unrelated project (0.7.1), so ``pip install 'sac[pylon]'`` would fetch it. Every install hint,
extra and wheel name in the program, its docs and CI must name this project's distribution."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = (ROOT / "pyproject.toml").read_text()
NAME = re.search(r'^name = "([^"]+)"', PYPROJECT, re.M).group(1)
WHEEL_NAME = re.sub(r"[-_.]+", "_", NAME)  # how a wheel's file name spells it
FILES = [p for folder in ("engine", "sacapp", "bench", "scripts", "docs", "tests", ".ci")
         for p in sorted((ROOT / folder).rglob("*")) if p.is_file() and p.suffix in ("", ".py", ".md", ".sh")
         and "__pycache__" not in p.parts] + [ROOT / "README.md", ROOT / "setup.py"]
# 'name[extra]' in quotes or backticks; '.[extra]' (the source tree) is fine
EXTRA = re.compile(r"""['`"]([A-Za-z][\w.-]*)\[([\w,]+)\]['`"]""")
WHEEL = re.compile(r"\b([A-Za-z][\w.]*)-\*\.whl")


def test_the_name_is_not_the_one_taken_on_the_index():
    assert NAME != "sac" and NAME.startswith("sac")
    assert 'sac = "engine.cli.main:main"' in PYPROJECT and 'sacapp = "sacapp.main:main"' in PYPROJECT


def test_every_extra_and_wheel_named_anywhere_is_this_distribution():
    extras = set(re.findall(r"^(\w+) = \[", PYPROJECT.split("[project.optional-dependencies]")[1]
                            .split("\n[")[0], re.M))
    seen = 0
    for path in FILES:
        text = path.read_text(errors="replace")
        if path.name == Path(__file__).name:
            continue
        for name, extra in EXTRA.findall(text):
            if not set(extra.split(",")) & extras:
                continue  # an index into a mapping, not an extra
            seen += 1
            assert name == NAME, f"{path.relative_to(ROOT)}: '{name}[{extra}]' is not {NAME}"
        for name in WHEEL.findall(text):
            assert name == WHEEL_NAME, f"{path.relative_to(ROOT)}: {name}-*.whl is not {WHEEL_NAME}"
    assert seen >= 5  # the pylon hints (camera adapter, docs, skip reasons) were found


def test_the_pylon_hint_installs_this_project():
    from engine.devices.pylon_camera import EXTRA_HINT

    assert EXTRA_HINT.startswith(f"pip install '{NAME}[pylon]'")
