"""The guarded image reader: every hostile image is one line naming the file, before decoding;
whole images come back exactly as stored."""

import os

import numpy as np
import pytest

from engine.errors import SacError
from engine.storage.images import image_header, open_raw, read_image, read_npy

from storage.bombs import bombs, encoded


@pytest.mark.parametrize("name,data", sorted(bombs().items()))
def test_hostile_images_are_refused_in_one_line_naming_the_file(tmp_path, name, data):
    path = tmp_path / "capture.img"
    path.write_bytes(data)
    with pytest.raises(SacError) as info:
        read_image(path, what="camera")
    message = str(info.value)
    assert "capture.img" in message and "\n" not in message, message
    if "x1" in name or "Mpx" in name or "12000" in name:
        assert "the size its header claims" in message  # refused on the header, not decoded


@pytest.mark.parametrize("suffix", [".png", ".tiff", ".jpg"])
@pytest.mark.parametrize("dtype,channels", [(np.uint8, 1), (np.uint8, 3), (np.uint16, 1)])
def test_whole_images_read_back_as_stored(tmp_path, suffix, dtype, channels):
    if suffix == ".jpg" and dtype == np.uint16:
        pytest.skip("8-bit JPEG only")
    rng = np.random.default_rng(0)
    shape = (37, 53) if channels == 1 else (37, 53, 3)
    image = rng.integers(0, np.iinfo(dtype).max, shape).astype(dtype)
    path = tmp_path / f"x{suffix}"
    path.write_bytes(encoded(image, suffix))
    back = read_image(path)
    assert back.shape == image.shape and back.dtype == image.dtype
    if suffix != ".jpg":
        assert np.array_equal(back, image)
    header = image_header(path.read_bytes(), label="x")
    assert header.shape_rc == (37, 53) and header.cut_short == ""


def test_special_files_are_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "fifo.png")
    with pytest.raises(SacError, match="not a regular file"):
        read_image(tmp_path / "fifo.png")
    with pytest.raises(SacError, match="is a folder"):
        read_image(tmp_path)
    with pytest.raises(SacError, match="not found"):
        read_image(tmp_path / "none.png")


def test_npy_header_is_checked_before_reading(tmp_path):
    good = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)
    np.save(tmp_path / "m.npy", good)
    assert np.array_equal(read_npy(tmp_path / "m.npy"), good)
    raw = (tmp_path / "m.npy").read_bytes()
    (tmp_path / "cut.npy").write_bytes(raw[:-8])
    with pytest.raises(SacError, match="cut.npy' is not a readable .npy"):
        read_npy(tmp_path / "cut.npy")
    big = np.lib.format.open_memmap(tmp_path / "big.npy", mode="w+", dtype=np.uint8,
                                    shape=(20000, 20000))  # sparse file: 400 MB claimed
    del big
    with pytest.raises(SacError, match="20000x20000 px must have sides"):
        read_npy(tmp_path / "big.npy")


def test_raw_cut_short_is_one_line_and_prints_nothing(shared_data, tmp_path, capfd):
    """LibRaw raised LibRawIOError (a traceback) and printed 'Unexpected end of file'."""
    data = (shared_data / "raw-blackmagic-dng/Blackmagic.dng").read_bytes()
    for cut in (100, len(data) // 2):
        (tmp_path / "cut.dng").write_bytes(data[:cut])
        with pytest.raises(SacError, match="cut.dng could not be (read|decoded) by LibRaw") as info:
            with open_raw(tmp_path / "cut.dng") as raw:
                raw.raw_image_visible
        assert "\n" not in str(info.value)
    assert capfd.readouterr().err == ""
