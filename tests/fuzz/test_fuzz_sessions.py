"""The fuzzer over session folders: damaged manifests and journal lines, read by
``open_session``/``iter_frames`` (never modifying the folder) and by ``SessionWriter.resume``
(which may only drop what it does not trust and must leave no lock or temporary file)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from engine.base.plan import Plan
from engine.sessions.reader import iter_frames, open_session
from engine.sessions.writer import SessionWriter

from acquisition.fakes import make_calibration
from acquisition.test_sequencer import run_sync
from fuzz.harness import FUZZ, run_case
from fuzz.mutate import file_bytes, mutated
from sessions.test_sessions import tree

PLAN = Plan(3, {"kind": "test"})


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    folder = tmp_path_factory.mktemp("template") / "s"
    outcome, _, _ = run_sync(folder, PLAN, make_calibration())
    assert outcome.state == "done"
    return folder


def _copy(template, tmp_path_factory):
    folder = tmp_path_factory.mktemp("case") / "s"
    shutil.copytree(template, folder)
    return folder


def _read_and_resume(loader, folder):
    before = tree(folder)

    def valid(frames):
        assert len(frames) == len(PLAN) and all(np.isfinite(f).all() for _, f in frames)

    run_case(f"{loader} (read)", lambda: list(iter_frames(open_session(folder))), valid)
    assert tree(folder) == before, "reading changed the session"
    run_case(f"{loader} (resume)", lambda: SessionWriter.resume(folder, fsync=False),
             lambda writer: writer.close())
    leftovers = [p.name for p in folder.rglob("*") if p.name.endswith((".tmp", ".sac-lock"))
                 or p.name.startswith(".")]
    assert leftovers == [], f"left behind: {leftovers}"


@FUZZ
@given(data=st.data())
def test_manifests(template, tmp_path_factory, data):
    folder = _copy(template, tmp_path_factory)
    manifest = json.loads((folder / "manifest.json").read_text())
    (folder / "manifest.json").write_bytes(data.draw(file_bytes(manifest)))
    _read_and_resume("manifest", folder)


@FUZZ
@given(data=st.data())
def test_journal_lines(template, tmp_path_factory, data):
    folder = _copy(template, tmp_path_factory)
    lines = (folder / "journal.jsonl").read_bytes().splitlines(keepends=True)
    index = data.draw(st.integers(0, len(lines) - 1), label="line")
    entry = json.loads(lines[index])
    if data.draw(st.booleans(), label="whole line damaged"):
        raw = data.draw(file_bytes(entry)).replace(b"\n", b" ") + b"\n"
    else:
        raw = json.dumps(data.draw(mutated(entry)), allow_nan=True).encode() + b"\n"
    lines[index] = raw
    if data.draw(st.integers(0, 5)) == 0:
        lines = lines[:data.draw(st.integers(0, len(lines)))]  # journal cut short
    (folder / "journal.jsonl").write_bytes(b"".join(lines))
    _read_and_resume("journal", folder)
