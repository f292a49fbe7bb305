"""Live mode's measurements: focus per mirror region, clipped pixels; the stream on the
simulated bench follows what the projector shows."""

import time

import cv2
import numpy as np
import pytest

from engine.lab.framing import (LiveStream, clipped_overlay, focus_measure, framing_stats,
                                live_mode_frame)

REGIONS = [(0, 0, 64, 64), (0, 64, 64, 64), (64, 0, 64, 64), (64, 64, 64, 64)]


def texture(seed=0):
    rng = np.random.default_rng(seed)
    return (1000 + 800 * rng.random((128, 128))).astype(np.float32)


def test_focus_falls_with_blur_and_ignores_gain():
    t = texture()
    measures = [focus_measure(cv2.GaussianBlur(t, (0, 0), s) if s else t) for s in (0, 0.7, 1.5, 3)]
    assert all(a > b for a, b in zip(measures, measures[1:]))
    # scale-free by definition (normalised by the mean): float rounding only
    assert focus_measure(3.0 * t) == pytest.approx(focus_measure(t), rel=1e-5)  # exposure/gain
    assert focus_measure(np.zeros((8, 8))) == 0.0


def test_the_defocused_mirror_region_is_the_one_with_the_lowest_focus_and_clipping_is_counted():
    image = texture(1)
    image[64:, 64:] = cv2.GaussianBlur(image, (0, 0), 2.0)[64:, 64:]  # region 3 out of focus
    image = image.astype(np.uint16)
    image[:5, :7] = 4095  # 35 clipped pixels
    stats = framing_stats(image[None], REGIONS, white_level=4095)
    assert int(np.argmin(stats.focus)) == 3 and stats.clipped == 35 and stats.brightest == 4095
    overlay = clipped_overlay(image, white_level=4095)
    assert (overlay[:5, :7] == (255, 0, 0)).all() and (overlay[10:, 10:, 1:] == overlay[10:, 10:, :1]).all()


def test_live_stream_follows_the_projector_frame(demo_sim_bench):
    fmt = demo_sim_bench.renderer.rig.projector_format
    stream = LiveStream(demo_sim_bench.projector, demo_sim_bench.camera, live_mode_frame("flood", fmt))
    stream.start()
    try:
        first = _next(stream)
        stream.show(live_mode_frame("black", fmt))
        while (frame := _next(stream)).meta["lit_by_frame_id"] != 2:
            pass
    finally:
        stream.stop()
    assert first.meta["lit_by_frame_id"] == 1 and stream.error is None
    assert frame.image.mean() < 0.2 * first.image.mean()  # black lights nothing but the glow
    assert stream.rate.fps is not None and stream.rate.fps > 0


def _next(stream, timeout_s=60.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        item = stream.frames.take()
        if item is not None:
            return item
        time.sleep(0.01)
    raise AssertionError(f"no live frame ({stream.error})")


def test_live_frames_light_what_they_say():
    from engine.base.frames import FrameFormat

    fmt = FrameFormat(1, (32, 48), "uint8")
    # exact by construction: 8-bit full and empty frames
    assert live_mode_frame("flood", fmt).min() == 255 and live_mode_frame("black", fmt).max() == 0
    card = live_mode_frame("card", fmt, frame_id={"projector_rc": [0, 8, 4, 16], "bits": 4})
    assert card.sum() == 255 * 4 * 16
    target = live_mode_frame("focus-target", fmt, regions_rc=[(8, 8, 16, 16)], square_px=4)
    # exact by construction: a checker of 0 and 255 squares averages 127.5, black outside
    assert target[0, 8:24, 8:24].mean() == pytest.approx(127.5) and target[0, :8].max() == 0


def test_the_lab_holds_the_devices_in_live_mode_and_changes_exposure_between_frames(demo_sim_bench):
    from engine.errors import SacError
    from engine.lab.model import LabModel

    model = LabModel()
    model.set_bench(demo_sim_bench, "demo", "soldier")
    base = demo_sim_bench.camera.exposure_s
    stream = model.start_live("black")
    try:
        with pytest.raises(SacError, match="busy"):
            model.snap()
        dark = _next(stream)
        stream.show(model.live_mode_frame("flood"))
        while (bright := _next(stream)).meta["lit_by_frame_id"] != 2:
            pass
        stream.set_controls(exposure_s=base / 4)
        while (frame := _next(stream)).exposure_s != base / 4:
            pass
        stream.set_controls(exposure_s=99.0)
        while not stream.notes:
            time.sleep(0.01)
    finally:
        model.stop_live()
        demo_sim_bench.camera.exposure_s = base
    # a quarter of the exposure, a quarter of the signal above black (the sensor is linear)
    black = dark.image.mean()
    assert frame.image.mean() - black == pytest.approx((bright.image.mean() - black) / 4, rel=0.1)
    assert "outside the camera's range" in stream.notes[0]
    assert len(model.live_regions()) == 16 and model.snap().image.shape == (1, 1152, 1152)
