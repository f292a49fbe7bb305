"""Every ``sac`` command of README.md runs as written, from a fresh folder, and makes what the
README says it makes; each has a --help with an example.

The commands run through bash exactly as the README spells them (``.venv/bin/sac`` is a shim
for this checkout's ``python -m engine.cli.main``). A few are shortened so the test stays quick:
each shortening below is an exact text replacement that must match, so a README edit cannot
silently lengthen the test. Two commands run at a time (the machine's two cores), each after
every earlier command whose output it names (``out/session`` before ``--resume`` and
``reconstruct out/session``, ``out/calib.json`` before ``--calib out/calib.json``) and after the
first one that made ``out/``: the order the README implies, about half the wall time.
"""

import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PREFIX = ".venv/bin/sac "

# Shortenings (README text -> what runs): fewer trials and depths, same commands and folders.
SHORTER = {
    "sac demo --scene soldier --out out/demo": "sac demo --scene soldier --out out/demo --trials 8",
    "--trials 32 --tile-px 16 \\\n    --margin-px 2 --depth-mm 0 --out out/session":
        "--trials 8 --tile-px 16 \\\n    --margin-px 2 --depth-mm 0 --out out/session",
    "sac calibrate --rig demo --out out/calib.json":
        "sac calibrate --rig demo --out out/calib.json --depths 40 --no-radiometry",
    "--calib out/calib.json --out out/demo-measured": "--calib out/calib.json --out out/demo-measured --trials 8",
    "--depths=-30:42:3 --pattern pseudo-random \\\n    --trials 12": "--depths=-6:6:6 --pattern pseudo-random \\\n    --trials 4",
    "--window 32 --frames 96 --every 2 --out out/live": "--trials 8 --window 8 --frames 12 --out out/live",
}
# What the README says each command makes, checked after it ran.
MAKES = {
    "simulate": ["out/sim/camera.tif", "out/sim/camera.png", "out/sim/made-by.json"],
    "patterns": ["out/strip.png"],
    "demo --scene soldier": ["out/demo/contact-sheet.png", "out/demo/report.json"],
    "acquire --rig": ["out/session/manifest.json"],
    "reconstruct": ["out/recon/contact-sheet.png", "out/recon/report.json"],
    "plan": ["out/plan/manifest.json"],
    "calibrate": ["out/calib.json"],
    "demo --scene blocks": ["out/demo-measured/report.json"],
    "sweep": ["out/sweep/stack.tif", "out/sweep/depth-map.tif", "out/sweep/depth-map.png",
              "out/sweep/sweep.ome.zarr/zarr.json"],
    "live": ["out/live/live.json", "out/live/video.avi", "out/live/made-by.json"],
}


def readme_commands(text: str) -> list[str]:
    """The ``.venv/bin/sac`` command lines of the README's bash blocks, continuations joined."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for command in re.split(r"(?<!\\)\n", block):
            if command.startswith(PREFIX):
                commands.append(command)
    return commands


TEXT = README.read_text()
for before in SHORTER:
    assert before in TEXT, f"README no longer says {before!r}: update SHORTER in {__file__}"
SHORT = TEXT
for before, after in SHORTER.items():
    SHORT = SHORT.replace(before, after)
COMMANDS = readme_commands(SHORT)


def run_all(folder: Path) -> list[subprocess.CompletedProcess]:
    """Run ``COMMANDS`` in ``folder`` (a ``.venv/bin/sac`` shim first), two at a time, each
    after the commands it waits for; their results in README order. Made once per test run
    (conftest's ``readme_run``): tests/cli/test_tiff_outputs.py reads the TIFFs these commands
    write instead of running the same commands again."""
    shim = folder / ".venv" / "bin" / "sac"
    shim.parent.mkdir(parents=True)
    shim.write_text(f"#!/bin/sh\nexec {shlex.quote(sys.executable)} -m engine.cli.main \"$@\"\n")
    shim.chmod(0o755)
    deps = dependencies(COMMANDS)
    with ThreadPoolExecutor(max_workers=2) as pool:
        # submitted in README order, so every command a task waits for has already started
        futures = []
        for i, command in enumerate(COMMANDS):
            wait = [futures[j] for j in sorted(deps[i])]
            futures.append(pool.submit(lambda c=command, w=wait: [f.result() for f in w] and None
                                       or run(c, folder)))
        return [f.result() for f in futures]


def run(command: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True)


def test_the_readme_lists_the_command_line():
    assert len(COMMANDS) >= 12
    assert all(c.split()[1] for c in COMMANDS)


def test_ci_runs_exactly_the_readmes_test_command_and_fails_when_pytest_fails():
    block = TEXT.split("Install and run the tests", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0]
    (command,) = [line for line in block.splitlines() if line.strip()]
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert command in ci, ".ci/run must run the README's test command verbatim"
    assert "set -euo pipefail" in ci[:ci.index(command)]  # pytest's exit code is CI's
    assert "-c constraints.txt" in command and (ROOT / "constraints.txt").is_file()
    pins = [line for line in (ROOT / "constraints.txt").read_text().splitlines()
            if line and not line.startswith("#")]
    assert all(re.fullmatch(r"[A-Za-z0-9_.-]+==[\w.+!-]+", pin) for pin in pins), pins
    assert {"numpy", "opencv-contrib-python-headless", "pytest-xdist"} <= {p.split("==")[0] for p in pins}


def _out_paths(command: str) -> tuple[str | None, set[str]]:
    """(the --out path, every out/... path the command names)."""
    words = shlex.split(command.split("  #")[0].replace("\\\n", " "))
    named = {w for w in words if w.startswith("out/")}
    out = words[words.index("--out") + 1] if "--out" in words else None
    return out, named


def dependencies(commands: list[str]) -> list[set[int]]:
    """For each command, the earlier ones it must wait for: those whose --out it names (or
    whose --out holds a path it names), and the first command that wrote into out/."""
    outs = [_out_paths(c) for c in commands]
    first = next((i for i, (out, _) in enumerate(outs) if out), None)
    deps = []
    for i, (_, named) in enumerate(outs):
        wait = {j for j in range(i) if outs[j][0] and any(
            n == outs[j][0] or n.startswith(outs[j][0] + "/") for n in named)}
        if first is not None and i > first:
            wait.add(first)
        deps.append(wait)
    return deps


def test_readme_commands_wait_for_what_they_read():
    deps = dependencies(COMMANDS)

    def at(text):
        return next(i for i, c in enumerate(COMMANDS) if text in c)

    acquire, resume = at(PREFIX + "acquire --rig"), at("--resume")
    assert acquire in deps[resume] and {acquire, resume} <= deps[at("reconstruct out/session")]
    assert at(PREFIX + "calibrate") in deps[at("--calib out/calib.json")]
    assert deps[0] == set() and at(PREFIX + "simulate") in deps[at(PREFIX + "live")]


def test_every_readme_command_runs_as_written_and_makes_what_it_says(readme_run):
    bench_folder, results = readme_run
    for command, result in zip(COMMANDS, results):
        assert result.returncode == 0, f"{command}\n{result.stderr[-2000:]}"
        words = command[len(PREFIX):]
        for key, files in MAKES.items():
            if words.startswith(key):
                for name in files:
                    assert (bench_folder / name).is_file(), f"{command}: no {name}"
        said = re.search(r"# shipped (rigs|scenes): (.*)$", command)
        if said:  # the comment lists exactly what the command prints
            listed = {line.split()[0] for line in result.stdout.splitlines()}
            assert listed == {n.strip() for n in said.group(2).split(",")}, command


@pytest.mark.parametrize("name", sorted({c[len(PREFIX):].split()[0] for c in readme_commands(TEXT)}))
def test_every_readme_command_has_help_with_an_example(name, capsys):
    # in this process (the README run above starts the installed command for each of them)
    from engine.cli.main import main

    assert main([name, "--help"]) == 0
    assert f"  sac {name}" in capsys.readouterr().out.split("example:")[-1]
