"""The one JSON reader refuses every class of hostile file with one line naming the file."""

import json
import os

import pytest

from engine.errors import SacError
from engine.storage.json_reader import check_version, parse_json, read_json


@pytest.mark.parametrize("raw,message", [
    (b'{"a": "\xff\xfe"}', r"not UTF-8 text \(byte 7 is 0xff\)"),
    (b"[" * 100_000 + b"]" * 100_000, "nested deeper than"),
    (b'{"a":' * 100_000 + b"1" + b"}" * 100_000, "nested deeper than"),
    (b"[" * 40 + b"]" * 40, "nested deeper than 32 levels"),
    (b'{"power": NaN}', "NaN is not allowed"),
    (b'{"power": Infinity}', "Infinity is not allowed"),
    (b'{"power": -Infinity}', "-Infinity is not allowed"),
    (b'{"defocus": 1e400}', "too large"),
    (b'{"n": ' + b"9" * 5000 + b"}", "too large"),
    (b'{"a": 1, "a": 2}', "field 'a' appears twice"),
    (b'{"a": 1', r"not valid JSON \(line 1 column 8"),
])
def test_hostile_text_is_refused_naming_the_source(raw, message):
    with pytest.raises(SacError, match=message) as info:
        parse_json(raw, source="rig file 'r.json'")
    assert str(info.value).startswith("rig file 'r.json': ")
    assert "\n" not in str(info.value)


def test_good_document_round_trips_and_tolerates_a_byte_order_mark():
    doc = {"a": [1, 2.5, {"b": None}], "c": "\u00e9"}
    assert parse_json(b"\xef\xbb\xbf" + json.dumps(doc).encode(), source="x") == doc


def test_files_that_are_not_regular_files_or_too_large_are_refused(tmp_path):
    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)  # opening it for reading would block forever
    with pytest.raises(SacError, match="is not a regular file"):
        read_json(fifo, what="rig")
    with pytest.raises(SacError, match="is a folder"):
        read_json(tmp_path, what="rig")
    with pytest.raises(SacError, match="rig file not found"):
        read_json(tmp_path / "none.json", what="rig")
    big = tmp_path / "big.json"
    big.write_bytes(b" " * 2048 + b"{}")
    with pytest.raises(SacError, match="is 2.0 KiB, more than the 1.0 KiB a scene file may have"):
        read_json(big, what="scene", max_bytes=1024)
    (tmp_path / "list.json").write_text("[1]")
    with pytest.raises(SacError, match="must hold a JSON object, not a list"):
        read_json(tmp_path / "list.json", what="scene")


def test_versions_newer_older_and_migrated():
    base = {"schema": "sac-x", "schema_version": 1}
    with pytest.raises(SacError, match="newer than this sac"):
        check_version({**base, "schema_version": 3}, schema="sac-x", version=2, source="f")
    with pytest.raises(SacError, match="older than 2 and cannot be migrated; recalibrate"):
        check_version(base, schema="sac-x", version=2, source="f", advice="recalibrate")
    with pytest.raises(SacError, match="field 'schema' must be 'sac-y'"):
        check_version(base, schema="sac-y", version=1, source="f")
    with pytest.raises(SacError, match="must be an integer, got True"):
        check_version({**base, "schema_version": True}, schema="sac-x", version=1, source="f")
    up = check_version(base, schema="sac-x", version=2, source="f",
                       migrations={1: lambda d: {**d, "schema_version": 2, "new": 0}})
    assert up == {"schema": "sac-x", "schema_version": 2, "new": 0}
