"""The built wheel carries the shipped rigs and scenes and finds them without a checkout.

CI (.ci/run) also installs the wheel into a fresh venv; this test is the quick form: build the
wheel from a copy of the source tree, unpack it elsewhere and run ``sac rigs``/``sac scenes``
from a third folder with only the unpacked wheel on the path.
"""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SOURCES = ("engine", "sacapp", "resources", "docs", "setup.py", "pyproject.toml", "README.md")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        (shutil.copytree if (ROOT / name).is_dir() else shutil.copy2)(
            ROOT / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                      if (ROOT / name).is_dir() else {}))
    dist = tmp_path_factory.mktemp("dist")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "-w", str(dist), str(src)], check=True, capture_output=True)
    (whl,) = dist.glob("sac_confocal-*.whl")
    return whl


def test_wheel_lists_every_shipped_resource(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = sorted((ROOT / "resources").glob("*/*.json"))  # rigs, scenes, benches, ...
    assert {f.parent.name for f in shipped} >= {"rigs", "scenes"}
    for f in shipped:
        assert f"engine/shipped/{f.parent.name}/{f.name}" in names, f"{f} is not in the wheel"
    assert not any(n.startswith(("tests/", "resources/")) for n in names)
    for page in sorted((ROOT / "docs").glob("*.md")):  # what the GUI's Help shows
        assert f"sacapp/docs/{page.name}" in names, f"{page} is not in the wheel"


def test_unpacked_wheel_finds_its_resources_from_another_folder(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site)}

    def sac(*args):
        return subprocess.run([sys.executable, "-m", "engine.cli.main", *args], cwd=cwd, env=env,
                              capture_output=True, text=True)

    rigs = sac("rigs")
    assert rigs.returncode == 0, rigs.stderr
    shipped = sorted(p.stem for p in (ROOT / "resources" / "rigs").glob("*.json"))
    assert sorted(line.split()[0] for line in rigs.stdout.splitlines()) == shipped
    scenes = sac("scenes")
    assert scenes.returncode == 0 and "soldier" in scenes.stdout
    where = subprocess.run([sys.executable, "-c", "import engine.resources as r; print(r.resources_dir())"],
                           cwd=cwd, env=env, capture_output=True, text=True)
    assert Path(where.stdout.strip()) == site / "engine" / "shipped"


HELP_CHECK = """
import sys
from PySide6.QtWidgets import QApplication, QMainWindow
from sacapp import help

app = QApplication([])
window = QMainWindow()
window.error = lambda text: sys.exit(text)
help.add_help_menu(window, {})
for action in window.help_menu.actions()[:len(help.TOPICS)]:
    action.trigger()
    print(window.help_browser.page, window.help_browser.browser.toPlainText().splitlines()[0])
"""


def test_unpacked_wheel_opens_its_help_pages_from_another_folder(wheel, tmp_path):
    """Help > each topic renders the page the wheel carries (it said "not installed beside the
    program" for anyone who installed with pip)."""
    from sacapp.help import TOPICS

    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    shown = subprocess.run([sys.executable, "-c", HELP_CHECK], cwd=cwd, capture_output=True,
                           text=True, env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site),
                                           "QT_QPA_PLATFORM": "offscreen"})
    assert shown.returncode == 0, shown.stderr[-2000:]
    lines = shown.stdout.splitlines()
    assert len(lines) == len(TOPICS)
    for line, (_, name) in zip(lines, TOPICS):
        path, heading = line.split(" ", 1)
        assert Path(path) == site / "sacapp" / "docs" / name
        title = (ROOT / "docs" / name).read_text().splitlines()[0].lstrip("# ").replace("`", "")
        assert heading == title  # rendered: the heading without its Markdown marks


def test_an_installation_without_resources_is_an_error(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    shutil.rmtree(site / "engine" / "shipped" / "scenes")
    (site / "engine" / "shipped" / "scenes").mkdir()
    r = subprocess.run([sys.executable, "-m", "engine.cli.main", "scenes"], cwd=tmp_path,
                       env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(site)},
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "ships no scenes" in r.stderr


def test_a_folder_named_like_a_rig_does_not_hide_it(tmp_path, monkeypatch):
    from engine.resources import resource_path

    monkeypatch.chdir(tmp_path)
    (tmp_path / "demo").mkdir()  # e.g. the output folder of `sac demo --out demo`
    assert resource_path("rigs", "demo") == ROOT / "resources" / "rigs" / "demo.json"
    (tmp_path / "mine.json").write_text("{}")
    assert resource_path("rigs", "mine.json") == Path("mine.json")
    with pytest.raises(Exception, match="rig file not found: sub/none"):
        resource_path("rigs", "sub/none")
