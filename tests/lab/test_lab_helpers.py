"""The lab's small helpers: newest-frame slot, throttle, mosaics, display striding, screen
checks, the mirrored projector, result export, pattern settings round trips."""

import threading

import cv2
import numpy as np
import pytest

from engine.base.ports import Presented
from engine.errors import SacError
from engine.lab.devices import MirroredProjector, screen_check
from engine.lab.export import export_image
from engine.lab.live import GapMeter, LatestSlot, Throttle, display_frame, mosaic
from engine.lab.patterns import PatternSettings, pattern_summary
from engine.lab.results import export_results, file_stem


def test_latest_slot_keeps_only_the_newest_item():
    slot = LatestSlot()
    assert slot.take() is None
    for i in range(5):
        slot.put(i)
    assert slot.fresh
    assert slot.take() == 4 and slot.take() is None and slot.peek() == 4 and not slot.fresh
    assert slot.dropped == 4 and slot.put_count == 5


def test_latest_slot_under_a_fast_producer_never_goes_back_in_time():
    slot, seen = LatestSlot(), []

    def produce():
        for i in range(20000):
            slot.put(i)
    thread = threading.Thread(target=produce)
    thread.start()
    while thread.is_alive():
        item = slot.take()
        if item is not None:
            seen.append(item)
    thread.join()
    last = slot.take()
    seen += [] if last is None else [last]
    assert seen == sorted(set(seen)) and seen[-1] == 19999
    assert slot.dropped == 20000 - len(seen)


def test_throttle_and_gap_meter_with_a_fake_clock():
    now = [0.0]
    throttle = Throttle(1 / 30, clock=lambda: now[0])
    fired = []
    for step in range(100):  # 1 s at 100 Hz
        now[0] = step / 100
        fired.append(throttle.ready())
    assert sum(fired) == 25  # every 4th tick of 10 ms is the first >= 33.3 ms after the last
    meter = GapMeter(clock=lambda: now[0])
    for t in (0.0, 0.01, 0.02, 0.09, 0.1):
        now[0] = t
        meter.tick()
    assert meter.longest_s == pytest.approx(0.07) and meter.ticks == 5


def test_mosaic_places_each_view_row_major():
    views = np.arange(5 * 2 * 3, dtype=np.float32).reshape(5, 2, 3)
    out = mosaic(views, gap_px=1)
    assert out.shape == (2 * 2 + 1, 3 * 3 + 2)  # 5 views: 3 columns, 2 rows
    np.testing.assert_array_equal(out[0:2, 4:7], views[1])
    np.testing.assert_array_equal(out[3:5, 4:7], views[4])
    assert np.isnan(out[2]).all() and np.isnan(out[3:5, 8:11]).all()
    with pytest.raises(SacError, match="views must be"):
        mosaic(np.zeros((2, 2)))


def test_display_frame_strides_without_copying():
    frame = np.arange(2 * 3072 * 2048, dtype=np.uint16).reshape(2, 2048, 3072)
    shown = display_frame(frame)
    assert shown.shape == (1024, 1536) and np.shares_memory(shown, frame)
    np.testing.assert_array_equal(shown, frame[0, ::2, ::2])
    colour = np.zeros((1, 100, 80, 3), np.uint8)
    colour[..., 1] = 7
    assert display_frame(colour).shape == (100, 80) and display_frame(colour).max() == 7


SCREENS = [("DESK", (1920, 1080), 1.0), ("PROJ", (1024, 768), 1.0)]


@pytest.mark.parametrize("screens, name, expect", [
    (SCREENS, "PROJ", None),
    (SCREENS[:1], "DESK", "needs a second screen"),
    (SCREENS, "HDMI-2", "'HDMI-2' is not connected; available: DESK, PROJ"),
    ([SCREENS[0], ("PROJ", (800, 600), 1.0)], "PROJ", "800x600 px but the projector's native "
                                                     "size is 1024x768"),
])
def test_screen_check(screens, name, expect):
    problem = screen_check(screens, name, (1, 768, 1024))
    assert problem is None if expect is None else expect in problem


class Recorder:
    def __init__(self, shape=(1, 4, 5), dtype=np.uint8, at=1.0):
        self.frame_shape, self.frame_dtype, self.at = shape, np.dtype(dtype), at
        self.shown, self.opened = [], 0

    def open(self):
        self.opened += 1

    def close(self):
        self.opened -= 1

    def show(self, frame, *, frame_id):
        self.shown.append((frame_id, frame.copy()))
        return Presented(frame_id, self.at)


def test_mirrored_projector_reports_the_windows_presentation():
    primary, mirror = Recorder(at=1.0), Recorder(at=2.0)
    projector = MirroredProjector(primary, mirror)
    projector.open()
    frame = np.full((1, 4, 5), 9, np.uint8)
    assert projector.show(frame, frame_id=3) == Presented(3, 2.0)
    assert primary.shown[0][0] == mirror.shown[0][0] == 3
    assert projector.shown.take()[0] == 3
    # The window is its owner's to open and close.
    assert primary.opened == 1 and mirror.opened == 0
    with pytest.raises(SacError, match="projector window takes"):
        MirroredProjector(primary, Recorder(shape=(1, 4, 6)))


def test_export_keeps_values_in_tiff_and_scales_png(tmp_path):
    image = np.linspace(0, 2, 12, dtype=np.float32).reshape(3, 4)
    image[0, 0] = np.nan
    export_image(tmp_path / "a.tiff", image)
    back = cv2.imread(str(tmp_path / "a.tiff"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(back, image)
    export_image(tmp_path / "a.png", image, white=2.0)
    png = cv2.imread(str(tmp_path / "a.png"), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint8 and png[2, 3] == 255 and png[0, 0] == 0
    with pytest.raises(SacError, match="must end in"):
        export_image(tmp_path / "a.jpg", image)
    with pytest.raises(SacError, match="does not exist"):
        export_results({"x": image}, tmp_path / "missing")
    assert file_stem("confocal + SAP (normalized)") == "confocal_SAP_normalized"


def test_pattern_settings_round_trip_and_stale_values():
    s = PatternSettings(family="random-tiles", trials=12, tile_px=8, margin_px=1, fill=0.25, seed=4)
    assert PatternSettings.from_dict(s.to_dict()) == s
    stale = PatternSettings.from_dict({"trials": "many", "seed": 3, "unknown": 1})
    assert stale == PatternSettings(seed=3)
    summary = pattern_summary(s.build((64, 64)))
    assert summary["trials"] == 12 and summary["fill_mean"] == pytest.approx(0.25, abs=0.05)


def test_live_frame_strides_to_1024_and_keeps_its_step():
    from engine.lab.live import strided_camera_view

    frame = np.arange(2 * 2048 * 3072, dtype=np.uint16).reshape(2, 2048, 3072)
    shown = strided_camera_view(frame)
    assert shown.step == 3 and shown.image.shape == (683, 1024)
    assert shown.image[5, 7] == frame[0, 15, 21] and np.shares_memory(shown.image, frame)
    assert strided_camera_view(frame[:, :512, :512]).step == 1
