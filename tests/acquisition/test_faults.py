"""Faults around a session folder (issue 13, items 5, 6, 8, 9, 11): a refused command leaves
nothing behind, a folder a crash left before its manifest is reused, one writer at a time
(the lock dies with its process), and every refusal of a running acquisition says how to
continue."""

import errno
import os
import re
import subprocess
import sys
import textwrap

import pytest

from engine.base.plan import Plan
from engine.base.ports import DeviceError
from engine.cli.main import main
from engine.errors import SacError
from engine.sessions.writer import SessionWriter
from engine.storage import atomic

from acquisition.fakes import make_calibration
from acquisition.test_sequencer import run_sync

PLAN = Plan(4, {"kind": "test"})
ARGS = ["--rig", "demo", "--scene", "screen", "--pattern", "sinuous", "--trials", "2",
        "--tile-px", "16", "--margin-px", "2", "--quiet"]


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("sac: error: ") and "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("extra,message", [
    (["--scene", "nosuch"], "unknown scene 'nosuch'"),
    (["--settle-s", "inf"], "argument --settle-s: must be a finite number"),
    (["--timeout-s", "nan"], "argument --timeout-s: must be a finite number"),
    (["--depth-mm", "nan"], "argument --depth-mm: must be a finite number"),
    (["--trials", "1000000000"], r"argument --trials: must be within \[1, 65536\]"),
    (["--settle-s", "1e9"], r"argument --settle-s: must be within \[0, 60\] s"),
    (["--settle-s", "50", "--trials", "20000"], "would take at least 11.6 days"),
])
def test_a_refused_acquisition_leaves_no_folder(tmp_path, capsys, extra, message):
    out = tmp_path / "deep" / "session"
    assert main(["acquire", *ARGS, *extra, "--out", str(out)]) == 2
    assert re.search(message, one_line_error(capsys))
    assert os.listdir(tmp_path) == []


def test_full_disk_on_the_manifest_leaves_no_folder(tmp_path, monkeypatch):
    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "write", full)
    with pytest.raises(SacError, match="No space left on device; free some space"):
        SessionWriter.create(tmp_path / "s", PLAN, make_calibration())
    assert os.listdir(tmp_path) == []


def test_disk_space_for_every_frame_is_checked_before_the_folder(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 2**20, 2**20))
    with pytest.raises(SacError, match=r"a session of 5 steps needs about .* on disk, but .* has "
                                       r"only 1.0 MiB free"):
        SessionWriter.create(tmp_path / "s", PLAN, make_calibration())
    assert os.listdir(tmp_path) == []


def test_resume_checks_the_disk_for_the_remaining_steps(tmp_path, monkeypatch):
    import shutil
    from collections import namedtuple

    SessionWriter.create(tmp_path / "s", PLAN, make_calibration(), fsync=False).close()
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 2**20, 2**20))
    with pytest.raises(SacError, match=r"resuming \(5 steps left\) needs about .* on disk"):
        SessionWriter.resume(tmp_path / "s")
    assert sorted(os.listdir(tmp_path / "s")) == ["frames", "journal.jsonl", "manifest.json"]


def test_out_naming_a_file_is_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("mine")
    assert main(["acquire", *ARGS, "--out", str(tmp_path / "file")]) == 2
    assert "is a file; choose another --out" in one_line_error(capsys)
    assert (tmp_path / "file").read_text() == "mine"


def test_a_projector_refused_on_open_leaves_no_session_folder(tmp_path, capsys, monkeypatch):
    """What a fullscreen projector without a display does: refuse in open()."""
    import engine.cli.acquire_cmd as acquire_cmd

    real = acquire_cmd.open_devices

    def refusing(devices, calibration):
        projector, camera = real(devices, calibration)

        def no_display():
            raise DeviceError("fullscreen projector: no display (is DISPLAY set?)")

        projector.open = no_display
        return projector, camera

    monkeypatch.setattr(acquire_cmd, "open_devices", refusing)
    assert main(["acquire", *ARGS, "--out", str(tmp_path / "s")]) == 2
    assert "no display" in one_line_error(capsys)
    assert os.listdir(tmp_path) == []


def test_a_folder_killed_right_after_mkdir_is_reused_and_resume_says_so(tmp_path, capsys):
    out = tmp_path / "s"
    (out / "frames").mkdir(parents=True)
    (out / "manifest.json.tmp").write_text('{"schema": "sac-se')  # killed while writing it
    assert main(["acquire", *ARGS, "--out", str(out), "--resume"]) == 2
    assert "has no manifest: the acquisition stopped before it started; run the same " \
           "command without --resume" in one_line_error(capsys)
    assert main(["acquire", *ARGS, "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == ["frames", "journal.jsonl", "manifest.json"]
    # a killed create's hidden staging folder does not block either
    (tmp_path / ".t.creating" / "frames").mkdir(parents=True)
    SessionWriter.create(tmp_path / "t", PLAN, make_calibration()).close()
    assert sorted(os.listdir(tmp_path)) == ["s", "t"]


def test_a_second_writer_is_refused_naming_the_first(tmp_path):
    folder = tmp_path / "s"
    first = SessionWriter.create(folder, PLAN, make_calibration(), fsync=False)
    try:
        with pytest.raises(SacError, match=rf"session '{folder}' is being written by another "
                                           rf"process \(pid {os.getpid()} on .*\); wait for it"):
            SessionWriter.resume(folder)
    finally:
        first.close()
    assert sorted(os.listdir(folder)) == ["frames", "journal.jsonl", "manifest.json"]  # no lock left
    SessionWriter.resume(folder).close()


def test_the_lock_dies_with_a_killed_writer(tmp_path):
    folder = tmp_path / "s"
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {str(os.path.dirname(os.path.dirname(__file__)))!r})
        from engine.base.plan import Plan
        from engine.sessions.writer import SessionWriter
        from acquisition.fakes import make_calibration
        SessionWriter.create({str(folder)!r}, Plan(4, {{"kind": "test"}}), make_calibration())
        os.kill(os.getpid(), 9)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == -9, proc.stderr
    assert (folder / ".sac-lock").exists()  # stale text, but no lock behind it
    outcome, _, _ = run_sync(folder, PLAN, make_calibration(), resume=True)
    assert outcome.state == "done" and not (folder / ".sac-lock").exists()


def test_a_failed_write_says_how_to_continue(tmp_path, capsys, monkeypatch):
    from engine.sessions import frames

    real, calls = frames.write_bytes, []

    def full_after_two(path, data, **kw):
        calls.append(path)
        if len(calls) > 2:
            raise atomic.write_error(path, OSError(errno.ENOSPC, "No space left on device"),
                                     what="frame")
        return real(path, data, **kw)

    monkeypatch.setattr(frames, "write_bytes", full_after_two)
    out = tmp_path / "s"
    assert main(["acquire", *ARGS, "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert "No space left on device" in err
    assert f"2 of 3 steps are on disk, continue with: sac acquire --resume --out {out}" in err
    monkeypatch.undo()
    assert main(["acquire", "--resume", "--quiet", "--out", str(out)]) == 0


@pytest.mark.parametrize("command", [
    ["simulate", "--rig", "demo", "--scene", "screen", "--projector-frame", "flood"],
    ["demo", "--scene", "soldier", "--trials", "2"],
    ["sweep", "--rig", "demo", "--scene", "relief", "--depths=-3:3:3", "--trials", "2"],
    ["calibrate", "--rig", "demo"],
])
def test_out_naming_a_file_or_unmakeable_folder_is_refused_before_the_work(tmp_path, capsys,
                                                                            command):
    (tmp_path / "file").write_text("mine")
    out = tmp_path / "file" if command[0] != "calibrate" else tmp_path / "file" / "c.json"
    assert main([*command, "--out", str(out)]) == 2
    err = one_line_error(capsys)
    assert "is a file" in err or "does not exist" in err
    assert sorted(os.listdir(tmp_path)) == ["file"] and (tmp_path / "file").read_text() == "mine"
    assert main([*command, "--out", "/proc/no/such/out"]) == 2
    err = capsys.readouterr().err.strip().splitlines()  # progress lines may come first
    assert err[-1].startswith("sac: error: ") and "Traceback" not in "".join(err)


def test_a_failed_reconstruction_leaves_no_output_folder(tmp_path, capsys):
    (tmp_path / "notasession").mkdir()
    assert main(["reconstruct", str(tmp_path / "notasession"), "--out",
                 str(tmp_path / "a" / "b")]) == 2
    assert "is not a session" in one_line_error(capsys)
    assert os.listdir(tmp_path) == ["notasession"]


def test_resume_works_from_another_folder_with_a_relative_rig_path(tmp_path, capsys,
                                                                   monkeypatch):
    """Issue 13, item 10: a relative --rig broke --resume from another directory."""
    import json

    from engine.resources import resource_path
    from engine.sessions import frames

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    rig = json.loads(resource_path("rigs", "demo").read_text())
    (tmp_path / "a" / "myrig.json").write_text(json.dumps({**rig, "name": "myrig"}))
    real, calls = frames.write_bytes, []

    def full_after_one(path, data, **kw):
        calls.append(path)
        if len(calls) > 1:
            raise atomic.write_error(path, OSError(errno.ENOSPC, "No space left on device"))
        return real(path, data, **kw)

    monkeypatch.setattr(frames, "write_bytes", full_after_one)
    monkeypatch.chdir(tmp_path / "a")
    args = [a if a != "demo" else "myrig.json" for a in ARGS]
    assert main(["acquire", *args, "--out", "../s"]) == 2
    capsys.readouterr()
    monkeypatch.setattr(frames, "write_bytes", real)
    monkeypatch.chdir(tmp_path / "b")
    assert main(["acquire", "--resume", "--quiet", "--out", "../s"]) == 0, capsys.readouterr().err
    assert len((tmp_path / "s" / "journal.jsonl").read_text().splitlines()) == 3
