"""Sessions on disk: read back exactly, refuse bad folders without touching them, resume after
crash artefacts, read frames written by other software, keep RAW files as delivered."""

import hashlib
import io
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from engine.base.plan import Plan
from engine.base.ports import CapturedFrame
from engine.errors import SacError
from engine.sessions.manifest import build_manifest, write_manifest
from engine.sessions.reader import iter_frames, open_session, read_session
from engine.sessions.writer import SessionWriter

from acquisition.fakes import make_calibration, truth_frames
from acquisition.test_sequencer import SEED, run_sync

PLAN = Plan(6, {"kind": "test"})


@pytest.fixture
def calibration():
    return make_calibration()


@pytest.fixture
def session(tmp_path, calibration) -> Path:
    folder = tmp_path / "s"
    outcome, _, _ = run_sync(folder, PLAN, calibration)
    assert outcome.state == "done"
    return folder


def tree(folder: Path) -> dict:
    """Every file and link below ``folder`` with its content hash: to prove nothing changed."""
    state = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        if path.is_symlink():
            state[rel] = ("link", str(path.readlink()))
        elif path.is_file():
            state[rel] = (path.stat().st_mtime_ns, hashlib.sha256(path.read_bytes()).hexdigest())
        else:
            state[rel] = "dir"
    return state


def read_all(folder):
    return list(iter_frames(open_session(folder)))


def edit_json(path: Path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def edit_journal(folder: Path, line: int, change):
    lines = (folder / "journal.jsonl").read_text().splitlines()
    entry = json.loads(lines[line])
    change(entry)
    lines[line] = json.dumps(entry)
    (folder / "journal.jsonl").write_text("\n".join(lines) + "\n")


def test_read_back_is_exact_and_read_only(session, calibration):
    before = tree(session)
    got = read_all(session)
    assert tree(session) == before
    truth = truth_frames(PLAN, calibration, seed=SEED)
    assert [s.kind for s, _ in got] == ["floodlit"] + ["trial"] * 6
    assert all(f.dtype == np.uint16 and np.array_equal(f, t) for (_, f), t in zip(got, truth))
    manifest = open_session(session).manifest
    assert manifest["software"]["name"] == "sac" and manifest["rig"]["name"] == "fake"
    assert manifest["calibration"] == calibration.to_dict()
    assert manifest["plan"]["pattern"] == {"kind": "test"}


def _replace_with_small_frame(folder):
    import zlib
    ok, buf = cv2.imencode(".tiff", np.zeros((30, 40), np.uint16))
    data = buf.tobytes()
    (folder / "frames" / "000002_trial_0001.tiff").write_bytes(data)
    edit_journal(folder, 2, lambda e: e.update(bytes=[len(data)], crc32=[zlib.crc32(data)]))


def _damage_a_byte(folder):
    path = folder / "frames" / "000003_trial_0002.tiff"
    data = bytearray(path.read_bytes())
    data[-5] ^= 0xFF
    path.write_bytes(bytes(data))


def _link_outside(folder):
    outside = folder.parent / "elsewhere.tiff"
    shutil.copy(folder / "frames" / "000001_trial_0000.tiff", outside)
    (folder / "frames" / "000001_trial_0000.tiff").unlink()
    (folder / "frames" / "000001_trial_0000.tiff").symlink_to(outside)


BAD = {
    "missing frame": (lambda f: (f / "frames" / "000004_trial_0003.tiff").unlink(),
                      "missing 000004_trial_0003.tiff"),
    "extra frame": (lambda f: shutil.copy(f / "frames" / "000001_trial_0000.tiff",
                                          f / "frames" / "000099_trial_0098.tiff"),
                    "no step names: frames/000099_trial_0098.tiff"),
    "journal misses steps": (lambda f: (f / "journal.jsonl").write_text(
        "".join((f / "journal.jsonl").read_text().splitlines(True)[:4])),
        "frames for 4 of 7 steps, missing from step 4"),
    "partial journal line": (lambda f: (f / "journal.jsonl").write_text(
        (f / "journal.jsonl").read_text()[:-40]), "partial"),
    "journal step out of order": (lambda f: edit_journal(f, 3, lambda e: e.update(step=5)),
                                  "names step 5, expected step 3"),
    "unknown manifest field": (lambda f: edit_json(f / "manifest.json",
                                                   lambda m: m.update(colour="blue")),
                               "unknown field.*'colour'"),
    "newer manifest version": (lambda f: edit_json(f / "manifest.json",
                                                   lambda m: m.update(schema_version=2)),
                               "newer than this sac supports"),
    "not a session": (lambda f: edit_json(f / "manifest.json",
                                          lambda m: m.update(schema="sac-rig")),
                      "'schema' must be 'sac-session'"),
    "no manifest": (lambda f: (f / "manifest.json").unlink(), "has no manifest.json"),
    "journal path outside": (lambda f: edit_journal(
        f, 2, lambda e: e.update(files=["../outside.tiff"])), "outside the session folder"),
    "journal absolute path": (lambda f: edit_journal(
        f, 2, lambda e: e.update(files=["/etc/passwd"])), "outside the session folder"),
    "frames_dir outside": (lambda f: edit_json(f / "manifest.json",
                                               lambda m: m.update(frames_dir="../x")),
                           "frames_dir: path '../x' points outside"),
    "symlink out of the folder": (_link_outside, "outside the session folder"),
    "wrong-size frame": (_replace_with_small_frame,
                         r"step 2 .* has shape \(30, 40\), expected \(1, 60, 80\)"),
    "damaged frame": (_damage_a_byte, "000003_trial_0002.tiff is damaged"),
    "truncated frame": (lambda f: (f / "frames" / "000005_trial_0004.tiff").write_bytes(
        (f / "frames" / "000005_trial_0004.tiff").read_bytes()[:100]), "file is damaged"),
    "unknown journal field": (lambda f: edit_journal(f, 1, lambda e: e.update(pickle="x")),
                              "unknown field.*'pickle'"),
}


def refused_in_one_line_and_untouched(folder, mutate, message) -> None:
    """``mutate(folder)``, then reading it raises one line matching ``message`` and changes nothing."""
    mutate(folder)
    before = tree(folder)
    with pytest.raises(SacError, match=message) as err:
        read_all(folder)
    assert "\n" not in str(err.value)
    assert tree(folder) == before


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sessions_are_refused_and_left_untouched(session, case):
    refused_in_one_line_and_untouched(session, *BAD[case])


def test_creating_over_a_non_empty_folder_is_refused(session, calibration):
    before = tree(session)
    with pytest.raises(SacError, match="already exists and is not empty"):
        SessionWriter.create(session, PLAN, calibration)
    assert tree(session) == before


def _crash_artefacts(folder, keep: int):
    """What a crash while writing step ``keep`` leaves: the journal cut after ``keep`` lines
    plus half a line, that step's final file (written, not journaled) and a temporary file."""
    lines = (folder / "journal.jsonl").read_text().splitlines(True)
    (folder / "journal.jsonl").write_text("".join(lines[:keep]) + lines[keep][:30])
    for name in sorted((folder / "frames").iterdir())[keep + 1:]:
        name.unlink()
    (folder / "frames" / "000004_trial_0003.tiff.tmp").write_bytes(b"half a frame")


def test_resume_after_a_crash_drops_the_frame_in_flight(session, calibration):
    _crash_artefacts(session, 3)
    writer = SessionWriter.resume(session, fsync=False)
    assert writer.next_index == 3
    writer.close()
    assert sorted(p.name for p in (session / "frames").iterdir()) == [
        "000000_floodlit.tiff", "000001_trial_0000.tiff", "000002_trial_0001.tiff"]
    assert (session / "journal.jsonl").read_text().count("\n") == 3
    outcome, _, _ = run_sync(session, PLAN, calibration, resume=True)
    assert outcome.state == "done" and outcome.written == 7
    truth = truth_frames(PLAN, calibration, seed=SEED)
    assert all(np.array_equal(f, t) for (_, f), t in zip(read_all(session), truth))


def test_resume_continues_from_the_first_damaged_frame(session, calibration):
    _damage_a_byte(session)  # step 3
    writer = SessionWriter.resume(session, fsync=False)
    assert writer.next_index == 3
    writer.close()
    run_sync(session, PLAN, calibration, resume=True)
    truth = truth_frames(PLAN, calibration, seed=SEED)
    assert all(np.array_equal(f, t) for (_, f), t in zip(read_all(session), truth))


def test_resume_refuses_files_it_did_not_write_and_changes_nothing(session):
    _crash_artefacts(session, 3)
    (session / "frames" / "notes.txt").write_text("mine")
    before = tree(session)
    with pytest.raises(SacError, match="unexpected 'frames/notes.txt'"):
        SessionWriter.resume(session)
    assert tree(session) == before


def test_frames_from_other_software_are_read_by_name(tmp_path, calibration):
    """A plan folder whose frames/ was filled by another tool (16-bit PNG here), no journal."""
    folder = tmp_path / "byo"
    (folder / "frames").mkdir(parents=True)
    write_manifest(folder, build_manifest(PLAN, calibration, kind="plan"))
    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 65535, (60, 80), dtype=np.uint16) for _ in range(len(PLAN))]
    for step, frame in zip(PLAN.steps(), frames):
        assert cv2.imwrite(str(folder / "frames" / f"{step.name}.png"), frame)
    got = list(read_session(folder))
    assert [s.index for s, _ in got] == list(range(7))
    assert all(np.array_equal(f[0], e) for (_, f), e in zip(got, frames))
    (folder / "frames" / "000003_trial_0002.png").unlink()
    with pytest.raises(SacError, match="missing the frame of step 3"):
        read_all(folder)


def test_raw_frames_are_kept_as_delivered_and_decoded_linearly(tmp_path, shared_data):
    from dataclasses import replace

    from engine.base.frames import FrameFormat
    from engine.devices.raw_linear import decode_raw_linear

    raw = shared_data / "raw-kodak-dc50" / "RAW_KODAK_DC50.KDC"
    image = decode_raw_linear(raw, mode="green")
    calibration = replace(make_calibration(frame_id=False),
                          camera_format=FrameFormat(1, image.shape, "uint16"))
    plan = Plan(1, {"kind": "test"}, floodlit=False)
    writer = SessionWriter.create(tmp_path / "raw", plan, calibration, fsync=False)
    entry = writer.write(plan.step(0), CapturedFrame(image, 0.0, 0.01, source_path=str(raw),
                                                     meta={"mode": "green"}))
    writer.finish()
    writer.close()
    stored = tmp_path / "raw" / entry["files"][0]
    assert stored.name == "000000_trial_0000.kdc" and entry["format"] == "raw"
    assert stored.read_bytes() == raw.read_bytes()
    ((step, frame),) = read_session(tmp_path / "raw")
    assert frame.dtype == np.float32 and np.array_equal(frame[0], image)


def test_a_grey_frame_file_is_the_bytes_tifffile_writes():
    """Frames are written as a cached ImageJ header and the raw pixels (a tenth of tifffile's
    time): the files are byte for byte what engine.tiffio.encode_tiff writes, and read back."""
    import tifffile

    from engine.sessions.frames import _encode
    from engine.tiffio import encode_tiff

    rng = np.random.default_rng(5)
    cases = [(rng.integers(0, 256, (37, 53)).astype(np.uint8), None),
             (rng.integers(0, 4096, (40, 24)).astype(np.uint16), 12),
             (rng.integers(0, 65536, (40, 24)).astype(np.uint16), 16),
             (rng.random((19, 31)).astype(np.float32), None)]
    for image, bits in cases:
        for _ in range(2):  # the second frame of a shape uses the cached header
            data = _encode(image, bit_depth=bits, stem="t")
            assert data == encode_tiff(image, axes="YX", bit_depth=bits), (image.dtype, bits)
        with tifffile.TiffFile(io.BytesIO(data)) as tif:
            np.testing.assert_array_equal(tif.asarray(), image)
