"""Session folders damaged in ways no crash makes (issue 13, item 7): each is refused with one
line, quickly (nothing blocks on a FIFO), and the folder is left as it was."""

import os
import shutil
import struct

import pytest

from engine.errors import SacError
from engine.sessions.manifest import build_manifest, write_manifest
from engine.sessions.reader import open_session

from sessions.test_sessions import (PLAN, calibration, edit_journal, read_all,  # noqa: F401
                                    refused_in_one_line_and_untouched, session, tree)


def _journal_is_a_folder(folder):
    (folder / "journal.jsonl").unlink()
    (folder / "journal.jsonl").mkdir()


def _fifo_frame(folder):
    path = folder / "frames" / "000002_trial_0001.tiff"
    path.unlink()
    os.mkfifo(path)


def _manifest_links_outside(folder):
    outside = folder.parent / "other-manifest.json"
    shutil.move(folder / "manifest.json", outside)
    (folder / "manifest.json").symlink_to(outside)


HOSTILE = {
    "journal is a folder": (_journal_is_a_folder, "journal .* is a folder"),
    "journal bytes not numbers": (lambda f: edit_journal(f, 2, lambda e: e.update(bytes=["abc"])),
                                  r"field 'bytes' must hold integers"),
    "journal crc negative": (lambda f: edit_journal(f, 2, lambda e: e.update(crc32=[-1])),
                             r"field 'crc32' must hold integers"),
    "journal files not names": (lambda f: edit_journal(f, 2, lambda e: e.update(files=[7])),
                                "field 'files' must hold file names"),
    "journal line deeply nested": (lambda f: (f / "journal.jsonl").write_text(
        "[" * 100000 + "]" * 100000 + "\n"), "nested deeper than"),
    "journal line not UTF-8": (lambda f: (f / "journal.jsonl").write_bytes(b'{"step": "\xff"}\n'),
                               "not UTF-8"),
    "journal line with NaN": (lambda f: (f / "journal.jsonl").write_text('{"step": NaN}\n'),
                              "NaN is not allowed"),
    "FIFO in place of a frame": (_fifo_frame, "is not a regular file"),
    "manifest links outside": (_manifest_links_outside, "manifest: path 'manifest.json' points outside"),
    "manifest deeply nested": (lambda f: (f / "manifest.json").write_text(
        '{"a":' * 100000 + "1" + "}" * 100000), "nested deeper than"),
    "manifest calibration NaN": (lambda f: (f / "manifest.json").write_text(
        (f / "manifest.json").read_text().replace('"focal_distance_mm": 500.0',
                                                  '"focal_distance_mm": NaN')),
        "NaN is not allowed"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_sessions_are_refused_in_one_line_and_left_untouched(session, case):
    refused_in_one_line_and_untouched(session, *HOSTILE[case])


def test_manifest_calibration_with_non_finite_numbers_built_in_memory_is_refused(session):
    import json
    data = json.loads((session / "manifest.json").read_text())
    data["calibration"]["focal_distance_mm"] = 1e400  # parses as inf in a lax reader
    (session / "manifest.json").write_text(json.dumps(data))  # json writes Infinity
    with pytest.raises(SacError, match="Infinity is not allowed"):
        open_session(session)


def _plan_folder(tmp_path, calibration):
    folder = tmp_path / "byo"
    (folder / "frames").mkdir(parents=True)
    write_manifest(folder, build_manifest(PLAN, calibration, kind="plan"))
    return folder


def _tiff_header(rows, cols) -> bytes:
    """A little-endian TIFF whose header claims ``rows`` x ``cols`` 16-bit pixels, no data."""
    entries = [(256, 4, 1, cols), (257, 4, 1, rows), (258, 3, 1, 16), (259, 3, 1, 1),
               (262, 3, 1, 1), (273, 4, 1, 8), (277, 3, 1, 1), (278, 4, 1, rows),
               (279, 4, 1, min(rows * cols * 2, 2**32 - 1))]
    ifd = struct.pack("<H", len(entries)) + b"".join(
        struct.pack("<HHII", tag, kind, count, value) for tag, kind, count, value in entries)
    return b"II*\x00" + struct.pack("<I", 8) + ifd + b"\x00\x00\x00\x00"


def test_plan_folder_frames_that_lie_block_or_point_outside_are_refused(tmp_path, calibration):
    import cv2
    import numpy as np

    folder = _plan_folder(tmp_path, calibration)
    frame = np.zeros((60, 80), np.uint16)
    for step in PLAN.steps():
        assert cv2.imwrite(str(folder / "frames" / f"{step.name}.tiff"), frame)
    assert len(read_all(folder)) == len(PLAN)  # 6 trials and the floodlit step
    target = folder / "frames" / "000002_trial_0001.tiff"

    target.write_bytes(_tiff_header(200000, 200000))  # OpenCV raised cv2.error here
    with pytest.raises(SacError, match="000002_trial_0001.tiff: the size its header claims, 200000x200000 px"):
        read_all(folder)

    target.unlink()
    os.mkfifo(target)  # reconstruct blocked forever here
    with pytest.raises(SacError, match="frame of step 2 .* is not a regular file"):
        read_all(folder)

    target.unlink()
    outside = tmp_path / "outside.tiff"
    assert cv2.imwrite(str(outside), frame)
    target.symlink_to(outside)  # accepted before, while the journal path refused the same
    with pytest.raises(SacError, match="frame of step 2: path .* points outside"):
        open_session(folder)


def test_resume_keeps_the_intact_frames_after_a_damaged_one(session, calibration):
    """Issue 13, item 10: one truncated frame cost every frame after it (deleted and taken
    again without a word); now only the damaged step is taken again."""
    import numpy as np

    from acquisition.fakes import truth_frames
    from acquisition.test_sequencer import SEED, run_sync
    from engine.sessions.writer import SessionWriter

    frames = session / "frames"
    damaged = frames / "000003_trial_0002.tiff"
    damaged.write_bytes(damaged.read_bytes()[:100])
    later = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in frames.iterdir()
             if p.name > damaged.name}
    assert len(later) == 3
    writer = SessionWriter.resume(session, fsync=False)
    assert (writer.next_index, writer.kept_count) == (3, 3)
    assert [s.index for s in writer.missing_steps()] == [3]
    writer.close()  # a resume closed unused loses nothing
    writer = SessionWriter.resume(session, fsync=False)
    assert (writer.next_index, writer.kept_count) == (3, 3)
    writer.close()
    outcome, projector, _ = run_sync(session, PLAN, calibration, resume=True)
    assert outcome.state == "done" and projector.shows == 1  # only step 3 was shown again
    assert {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in frames.iterdir()
            if p.name > damaged.name} == later  # the intact ones untouched
    truth = truth_frames(PLAN, calibration, seed=SEED)
    assert all(np.array_equal(f, t) for (_, f), t in zip(read_all(session), truth))


def test_a_crash_while_the_retaken_step_is_journalled_keeps_the_later_frames(session, calibration,
                                                                            monkeypatch):
    """The journal is cut and the kept lines put back in one atomic replace: a crash during it
    leaves the old journal, so the next resume still keeps the intact frames after the gap."""
    import numpy as np

    from acquisition.fakes import truth_frames
    from acquisition.test_sequencer import SEED, run_sync
    from engine.base.ports import CapturedFrame
    from engine.sessions import writer as writer_module
    from engine.sessions.writer import SessionWriter

    frames = session / "frames"
    damaged = frames / "000003_trial_0002.tiff"
    damaged.write_bytes(damaged.read_bytes()[:100])
    journal_before = (session / "journal.jsonl").read_bytes()

    class Killed(Exception):
        pass

    def killed(*args, **kwargs):
        raise Killed

    writer = SessionWriter.resume(session, fsync=False)
    step = next(writer.missing_steps())
    image = truth_frames(PLAN, calibration, seed=SEED)[step.index] + 1  # a new exposure's noise
    monkeypatch.setattr(writer_module.atomic, "write_bytes", killed)
    with pytest.raises(Killed):
        writer.write(step, CapturedFrame(image=image, timestamp_s=0.0, exposure_s=0.01,
                                         gain=1.0))
    monkeypatch.undo()
    writer.close()
    assert (session / "journal.jsonl").read_bytes() == journal_before
    writer = SessionWriter.resume(session, fsync=False)
    assert (writer.next_index, writer.kept_count) == (3, 3)
    writer.close()
    outcome, projector, _ = run_sync(session, PLAN, calibration, resume=True)
    assert outcome.state == "done" and projector.shows == 1
    truth = truth_frames(PLAN, calibration, seed=SEED)
    assert all(np.array_equal(f, t) for (_, f), t in zip(read_all(session), truth))
