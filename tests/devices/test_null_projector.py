import numpy as np
import pytest

from engine.devices.null_projector import NullProjector
from engine.base.ports import Projector
from engine.errors import SacError


def test_records_a_copy_of_the_last_frame_and_refuses_wrong_frames():
    proj = NullProjector((1, 6, 8), "uint16")
    assert isinstance(proj, Projector)
    with proj:
        buf = np.arange(48, dtype=np.uint16).reshape(1, 6, 8)
        done = proj.show(buf, frame_id=7)
        buf[:] = 0  # the caller reuses its buffer
        assert done.frame_id == 7 and proj.last_frame_id == 7 and proj.shown == 1
        assert proj.last_frame.sum() == sum(range(48))
        with pytest.raises(SacError, match=r"shape \(1, 8, 6\), expected \(1, 6, 8\)"):
            proj.show(np.zeros((1, 8, 6), np.uint16), frame_id=8)
        with pytest.raises(SacError, match="dtype uint8, expected uint16"):
            proj.show(np.zeros((1, 6, 8), np.uint8), frame_id=9)
        assert proj.shown == 1 and proj.last_frame_id == 7


def test_bad_parameters():
    with pytest.raises(SacError, match="frame_shape"):
        NullProjector((6, 8))
    with pytest.raises(SacError, match="frame_dtype"):
        NullProjector((1, 6, 8), "float32")
    with pytest.raises(SacError, match="before open"):
        NullProjector((1, 6, 8)).show(np.zeros((1, 6, 8), np.uint8), frame_id=0)
