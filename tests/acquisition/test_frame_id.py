"""The frame-id code: every id survives stamp -> camera view -> decode, at any exposure and in
any flipped view; mixed and dark frames read as None, never as a wrong id."""

from dataclasses import replace

import numpy as np
import pytest

from engine.acquisition.frame_id import (FrameIdSpec, code_cells, decode_frame_id, n_cells,
                                         patch_as_seen, spec_from_calibration, stamp_frame_id)
from engine.errors import SacError

from .fakes import PROJ_RC, CAM_RC, make_calibration


@pytest.fixture(scope="module")
def spec():
    return spec_from_calibration(make_calibration())


def seen(frame_id, spec, *, gain=200.0, dtype=np.uint16, **flips):
    frame = np.zeros((1, *PROJ_RC), np.uint8)
    stamp_frame_id(frame, frame_id, spec)
    return patch_as_seen(frame, spec, np.zeros(CAM_RC, dtype), gain=gain, **flips)


def test_every_id_round_trips(spec):
    decoded = [decode_frame_id(seen(i, spec), spec) for i in range(spec.modulus)]
    assert decoded == list(range(spec.modulus))


@pytest.mark.parametrize("gain", [0.5, 1.0, 20.0, 257.0])
def test_decoding_is_exposure_independent(spec, gain):
    # from 0.2 % of full scale (0.5 x 255 counts of 65535) to full scale: no fixed threshold
    # could serve both
    ids = [0, 1, 341, 682, 1023]
    assert [decode_frame_id(seen(i, spec, gain=gain), spec) for i in ids] == ids


@pytest.mark.parametrize("flip_rows,flip_cols", [(True, False), (False, True), (True, True)])
def test_flipped_views_decode_to_the_same_id(spec, flip_rows, flip_cols):
    ids = list(range(0, 1024, 37))
    got = [decode_frame_id(seen(i, spec, flip_rows=flip_rows, flip_cols=flip_cols), spec)
           for i in ids]
    assert got == ids


def test_noise_of_five_percent_of_the_contrast_is_tolerated(spec):
    rng = np.random.default_rng(1)
    ids = rng.integers(0, 1024, 50)
    got = []
    for i in ids:
        image = seen(int(i), spec, gain=100.0).astype(np.float32)
        image += rng.normal(0, 0.05 * 25500, image.shape) + 2000  # offset: black level
        got.append(decode_frame_id(np.clip(image, 0, 65535).astype(np.uint16), spec))
    assert got == [int(i) for i in ids]


def test_mixed_frames_are_unreadable_not_wrong(spec):
    rng = np.random.default_rng(2)
    for _ in range(200):
        a, b = (int(v) for v in rng.choice(1024, 2, replace=False))
        weight = rng.uniform(0.35, 0.65)
        mixed = weight * seen(a, spec).astype(float) + (1 - weight) * seen(b, spec)
        assert decode_frame_id(mixed.astype(np.uint16), spec) is None


def test_dark_or_flat_patch_is_unreadable(spec):
    assert decode_frame_id(np.zeros(CAM_RC, np.uint16), spec) is None
    assert decode_frame_id(np.full(CAM_RC, 40000, np.uint16), spec) is None


def test_single_flipped_cell_breaks_parity_or_pairs(spec):
    image = seen(0b1011001110, spec)
    gr, gc = spec.grid_rc
    r0, c0, rows, cols = spec.camera_rc
    # invert the cell of data bit 0 only (cell index 4 in row-major order)
    i, j = divmod(4, gc)
    h, w = rows // gr, cols // gc
    cell = image[r0 + i * h:r0 + (i + 1) * h, c0 + j * w:c0 + (j + 1) * w]
    cell[...] = image.max() - cell
    assert decode_frame_id(image, spec) is None


def test_code_layout_has_marker_and_even_parity():
    for value in (0, 5, 1023):
        cells = code_cells(value, 10).astype(int)
        assert cells.size == n_cells(10) == 26
        assert list(cells[:4]) == [1, 1, 0, 0]
        pairs = cells[4:].reshape(-1, 2)
        assert np.all(pairs[:, 0] != pairs[:, 1])
        bits = pairs[:, 0]
        assert sum(int(b) << k for k, b in enumerate(bits[:-1])) == value
        assert bits.sum() % 2 == 0


def test_stamp_touches_only_the_patch(spec):
    frame = np.full((1, *PROJ_RC), 77, np.uint8)
    stamp_frame_id(frame, 99, spec)
    r0, c0, rows, cols = spec.projector_rc
    outside = np.ones(PROJ_RC, bool)
    outside[r0:r0 + rows, c0:c0 + cols] = False
    assert np.all(frame[0][outside] == 77)
    assert set(np.unique(frame[0, r0:r0 + rows, c0:c0 + cols])) == {0, 255}


def test_uint16_projector_frames_use_full_scale(spec):
    frame = np.zeros((1, *PROJ_RC), np.uint16)
    stamp_frame_id(frame, 3, spec)
    assert frame.max() == 65535


@pytest.mark.parametrize("frame_id,message", [
    ({"projector_rc": [20, 8, 12, 80], "camera_rc": [46, 4, 12, 72]}, "overlaps the region"),
    ({"projector_rc": [48, 8, 12, 80], "camera_rc": [40, 4, 12, 72]}, "overlaps the region"),
    ({"projector_rc": [60, 8, 12, 80], "camera_rc": [46, 4, 12, 72]}, "leaves the 64x96 frame"),
    ({"projector_rc": [48, 8, 4, 12], "camera_rc": [46, 4, 12, 72]}, "too small"),
    ({"projector_rc": [48, 8, 12], "camera_rc": [46, 4, 12, 72]}, "projector_rc must be"),
    ({"projector_rc": [48, 8, 12, 80], "camera_rc": [46, 4, 12, 72], "bits": 0}, "bits must be"),
    ({"camera_rc": [46, 4, 12, 72]}, "needs 'projector_rc'"),
])
def test_bad_patches_are_refused(frame_id, message):
    calibration = replace(make_calibration(), frame_id=frame_id)
    with pytest.raises(SacError, match=message):
        spec_from_calibration(calibration)


def test_no_patch_gives_none():
    assert spec_from_calibration(make_calibration(frame_id=False)) is None


def test_few_bits_wrap(spec):
    small = FrameIdSpec(spec.projector_rc, spec.camera_rc, bits=4)
    assert decode_frame_id(seen(21, small), small) == 21 % 16
