"""The one atomic writer: old file or new file after any failure, umask permissions, one line."""

import errno
import os
import stat

import numpy as np
import pytest

from engine.errors import SacError
from engine.storage import atomic


def test_written_file_has_umask_permissions_and_no_temporary_left(tmp_path):
    old = os.umask(0o027)
    try:
        path = atomic.write_json(tmp_path / "a.json", {"x": 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert os.listdir(tmp_path) == ["a.json"]
    assert path.read_text() == '{\n "x": 1\n}\n'


def test_failed_replace_keeps_the_old_file_and_removes_the_temporary(tmp_path, monkeypatch):
    path = atomic.write_text(tmp_path / "a.txt", "old")

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", full)
    with pytest.raises(SacError, match=r"cannot write manifest file .*a.txt.*No space left on "
                                       r"device; free some space") as info:
        atomic.write_text(path, "new", what="manifest")
    assert info.value.__cause__.errno == errno.ENOSPC  # callers can still tell a full disk
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["a.txt"]


def test_non_finite_numbers_are_refused_before_anything_is_written(tmp_path):
    for bad in (float("nan"), float("inf"), np.float64("-inf")):
        with pytest.raises(SacError, match="non-finite number"):
            atomic.write_json(tmp_path / "a.json", {"power": bad}, what="manifest")
    assert os.listdir(tmp_path) == []


def test_a_symlink_at_the_temporary_name_is_not_followed(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("keep")
    (tmp_path / "a.json.tmp").symlink_to(victim)
    with pytest.raises(SacError, match="cannot write"):
        atomic.write_json(tmp_path / "a.json", {})
    assert victim.read_text() == "keep"


def test_unwritable_folder_is_one_line(tmp_path):
    with pytest.raises(SacError, match="cannot write .*missing/a.json"):
        atomic.write_bytes(tmp_path / "missing" / "a.json", b"x")


def test_replacing_moves_a_library_written_file_into_place_or_leaves_nothing(tmp_path):
    target = tmp_path / "s.tif"
    with atomic.replacing(target, suffix=".tmp.tif") as tmp:
        assert tmp.name == "s.tif.tmp.tif"
        tmp.write_bytes(b"data")
    assert target.read_bytes() == b"data"
    with pytest.raises(RuntimeError):
        with atomic.replacing(target, suffix=".tmp.tif") as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("encoder died")
    assert target.read_bytes() == b"data" and os.listdir(tmp_path) == ["s.tif"]
