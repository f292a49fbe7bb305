"""On real devices the calibration wizard asks the operator to place the screen and the board
at each station, and the procedure waits until they are in place."""

import dataclasses
import json

import cv2
import numpy as np


def test_wizard_prompts_the_operator_at_each_station(qtbot, tmp_path, monkeypatch):
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    # a dark camera: each frame's card unreadable, so taken 6 times
    window, prompts = _replay_window(qtbot, tmp_path, monkeypatch, [np.zeros((1152, 1152), np.uint16)] * 30)
    truth = calibration_from_truth(build_rig(load_rig("demo")))
    seen = []

    def stand_in(devices_at, layout, *, depths_mm, radiometry, progress):
        for surface, depth in (("screen", 0.0), ("screen", 0.0), ("board", 0.0), ("screen", 40.0)):
            projector, camera = devices_at(surface, depth)
            projector.show(np.zeros(projector.frame_shape, np.uint8), frame_id=1)
            seen.append(camera.capture().image.shape)
        return dataclasses.replace(truth, source="measured")

    assert window.model.calibration is None  # real devices, nothing measured yet
    wizard = window.bench_control.open_wizard(procedure=stand_in, depths_mm=(40.0,), radiometry=False)
    wizard.next()
    qtbot.waitUntil(lambda: wizard.procedure.isComplete(), timeout=30000)
    assert prompts == [
        "Place the diffuse screen 0 mm in front of the vergence point, then press OK.",
        "Place the checker board 0 mm in front of the vergence point, then press OK.",
        "Place the diffuse screen 40 mm in front of the vergence point, then press OK."]
    assert seen == [(1, 1152, 1152)] * 4 and wizard.versus_truth is None
    wizard.next()
    assert wizard.errors.validatePage(), window.messages[-3:]
    assert window.model.calibration.source == "measured"


def test_wizard_shows_each_stations_detections_and_a_retake_replaces_the_capture(qtbot, tmp_path,
                                                                                 monkeypatch):
    """Real devices: after a station's capture the wizard shows it with the regions and checker
    corners found and the summary (a PROBLEM line for a dark view); Retake captures again and
    the procedure goes on with the new capture."""
    from engine.calib.board import board_from_views
    from engine.calib.detections import StationDetections, at_station
    from engine.devices.sim_stations import simulated_stations
    from engine.errors import SacError
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth

    stations = simulated_stations("demo")
    projector, camera = stations("board", 0.0)
    projector.show(np.full(projector.frame_shape, 255, np.uint8), frame_id=1)
    board = camera.capture().image[0]
    # the board not in view yet, then in view
    window, prompts = _replay_window(qtbot, tmp_path, monkeypatch, [np.zeros_like(board), board])
    truth = calibration_from_truth(build_rig(load_rig("demo")))
    regions = [c.region_rc for c in truth.cameras]
    card_r0, card_c0 = truth.frame_id["projector_rc"][:2]
    used = []

    def take(projector, camera):
        frame = np.zeros(projector.frame_shape, np.uint8)
        frame[0, card_r0, card_c0] = 255  # a card that is not flat: no id stamp, one capture
        projector.show(frame, frame_id=1)
        view = camera.capture().image[0]
        corners, error = {}, None
        try:
            board_from_views(view, regions, [c.frame_from_ref for c in truth.cameras],
                             square_mm=5.0, seen=corners)
        except SacError as exc:
            error = str(exc)
        return view, StationDetections("board", 0.0, view, 16, tuple(regions), corners=corners,
                                       error=error)

    def stand_in(devices_at, layout, *, depths_mm, radiometry, progress):
        used.append(at_station(devices_at, "board", 0.0, take))
        return dataclasses.replace(truth, source="measured")

    wizard = window.bench_control.open_wizard(procedure=stand_in, depths_mm=(40.0,), radiometry=False)
    wizard.next()
    page = wizard.procedure
    box = page.review_box
    qtbot.waitUntil(lambda: box.accept_button.isEnabled(), timeout=30000)
    first = box.summary.text()
    assert "checker board at 0 mm: 16 of 16 mirror regions found" in first
    assert "PROBLEM: C0: 0 checker corners (< 36)" in first, first
    assert not box.picture.pixmap().isNull() and box.shown.shape == (420, 420, 3)
    box.retake_button.click()
    qtbot.waitUntil(lambda: box.accept_button.isEnabled() and box.summary.text() != first,
                    timeout=30000)
    second = box.summary.text()
    counts = {int(k[1:]): int(n) for k, n in (part.split() for part in
              second.split("checker corners per searched view: ")[1].split("\n")[0].split(", "))}
    assert "PROBLEM" not in second and min(counts.values()) >= 36 and 0 in counts, second
    # the corners are drawn: yellow dots inside C0's outline
    r0, c0, h, w = (int(v * 420 / 1152) for v in regions[0])
    dots = np.all(box.shown[r0:r0 + h, c0:c0 + w] == (255, 200, 0), axis=-1)
    assert dots.sum() >= counts[0]
    box.accept_button.click()
    qtbot.waitUntil(lambda: page.isComplete(), timeout=30000)
    assert prompts == ["Place the checker board 0 mm in front of the vergence point, then press OK."]
    np.testing.assert_array_equal(used[0], board)  # the retake's capture, not the dark one
    assert page.reviews == 2 and [page.steps.item(i).text() for i in range(page.steps.count())][-2:] == [
        "operator: retake", "operator: accepted"]


def _replay_window(qtbot, tmp_path, monkeypatch, frames):
    """A window on a real-devices bench (null projector, a camera replaying ``frames``), and
    the list the operator prompts go to (answered at once)."""
    from PySide6.QtCore import QSettings

    from sacapp.main_window import MainWindow

    for i, frame in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"cam{i:04d}.png"), frame)
    (tmp_path / "bench.json").write_text(json.dumps({
        "schema": "sac-bench", "schema_version": 1, "name": "replay", "rig": "demo",
        "calibration": None, "projector": {"adapter": "null"},
        "camera": {"adapter": "opencv", "source": "cam%04d.png"}}))
    prompts = []
    monkeypatch.setattr("sacapp.calibration_wizard.QMessageBox.information",
                        lambda parent, title, text: prompts.append(text))
    # the camera replays a fixed sequence: no live stream may take frames from it
    monkeypatch.setattr("sacapp.calibration_wizard.LIVE_INTERVAL_S", None)
    settings = QSettings(str(tmp_path / "s.ini"), QSettings.Format.IniFormat)
    window = MainWindow(settings=settings, session_root=tmp_path / "sessions", fsync=False,
                        bench_file=tmp_path / "bench.json")
    qtbot.addWidget(window)
    qtbot.waitUntil(lambda: window.model.bench_spec is not None, timeout=30000)
    return window, prompts


def test_closing_the_wizard_while_a_station_waits_for_review_stops_the_procedure(qtbot, tmp_path,
                                                                                  monkeypatch):
    from engine.calib.detections import StationDetections, at_station

    window, _ = _replay_window(qtbot, tmp_path, monkeypatch, [np.zeros((1152, 1152), np.uint16)] * 8)

    def take(projector, camera):
        projector.show(np.zeros(projector.frame_shape, np.uint8), frame_id=1)
        view = camera.capture().image[0]
        return view, StationDetections("screen", 0.0, view, 16)

    def stand_in(devices_at, layout, *, depths_mm, radiometry, progress):
        at_station(devices_at, "screen", 0.0, take)
        raise AssertionError("the procedure went on after the wizard was closed")

    wizard = window.bench_control.open_wizard(procedure=stand_in, depths_mm=(40.0,), radiometry=False)
    wizard.next()
    box = wizard.procedure.review_box
    qtbot.waitUntil(lambda: box.accept_button.isEnabled(), timeout=30000)
    assert "PROBLEM: 0 of 16 mirror regions found" in box.summary.text()
    wizard.reject()
    qtbot.waitUntil(lambda: window.tasks.busy == 0, timeout=30000)
    assert "calibration cancelled by the operator" in wizard.error_label.text()


def test_the_station_prompt_streams_the_camera_until_the_operator_says_it_is_placed(
        qtbot, tmp_path, monkeypatch):
    """While the operator places the board, the page shows the camera live (fixed levels, the
    camera's white level; clipped pixels red); OK ends the stream and the station's capture is
    the frame after the streamed ones."""
    from PySide6.QtCore import QCoreApplication

    from engine.calib.detections import StationDetections, at_station
    from engine.lab.calibration import station_live_picture

    frames = [np.full((1152, 1152), 4000 * (k + 1), np.uint16) for k in range(12)]
    frames[1][:10, :10] = 65535  # clipped: drawn red
    window, _ = _replay_window(qtbot, tmp_path, monkeypatch, frames)
    monkeypatch.setattr("sacapp.calibration_wizard.LIVE_INTERVAL_S", 0.05)
    taken = []

    def take(projector, camera):
        projector.show(np.zeros(projector.frame_shape, np.uint8), frame_id=1)
        view = camera.capture().image[0]
        taken.append(view)
        return view, StationDetections("board", 0.0, view, 16)

    def stand_in(devices_at, layout, *, depths_mm, radiometry, progress):
        at_station(devices_at, "board", 0.0, take)
        raise RuntimeError("stop after the station")

    wizard = window.bench_control.open_wizard(procedure=stand_in, depths_mm=(40.0,), radiometry=False)
    page, box = wizard.procedure, wizard.procedure.review_box
    shown = []

    def placing(parent, title, text):  # the operator watches two live frames, then OK
        qtbot.waitUntil(lambda: box.live_frames >= 2, timeout=30000)
        shown.append((box.shown.copy(), box.summary.text(), box.live_frames))

    monkeypatch.setattr("sacapp.calibration_wizard.QMessageBox.information", placing)
    wizard.next()
    qtbot.waitUntil(lambda: bool(taken), timeout=30000)
    # every live picture was posted to this thread before the capture: deliver them all
    QCoreApplication.sendPostedEvents()
    picture, text, seen = shown[0]
    streamed = box.live_frames
    assert streamed >= 2 and picture.shape == (420, 420, 3)
    assert text.startswith("live: Place the checker board")
    # the stream shows the camera's frames in order, at its white level (16-bit PNG files)
    white = window.model.camera_white_level()
    assert white == 65535
    k = int(np.flatnonzero([np.array_equal(picture, station_live_picture(f, white_level=white))
                            for f in frames])[0])
    assert k == seen - 1, (k, seen)  # the newest live frame when the operator said OK
    clipped = station_live_picture(frames[1], white_level=white)
    assert np.all(clipped[:3, :3] == (255, 0, 0))  # frame 1's clipped corner, red
    # 8-bit colours: grey is strictly between 0 and 255 (by definition, not a figure)
    assert 0 < clipped[200, 200, 0] == clipped[200, 200, 1] < 255  # grey, not clipped
    # OK stopped the stream: the station's capture comes after the streamed frames, and no
    # live frame follows it
    # not a threshold: the frame index is encoded as 4000 DN steps, by construction of the test camera
    assert int(taken[0][0, 0]) // 4000 - 1 >= streamed
    # the procedure has gone on to the station's review (it waits there for Accept): whatever
    # its thread posted before is delivered, and none of it is a live frame
    qtbot.waitUntil(lambda: box.accept_button.isEnabled(), timeout=30000)
    QCoreApplication.sendPostedEvents()
    assert box.live_frames == streamed


def test_the_wizard_drives_the_devices_on_the_models_lease(qtbot, tmp_path, monkeypatch):
    """Real devices: the procedure and the live stream of the station prompt use the model's
    device lease (``engine.lab.devices``), as every job does. While the operator places the
    board, live mode and a snap are refused, naming the wizard (the wizard used to stream
    the bench's camera past the lease, and both started); the lease ends with the procedure."""
    from engine.errors import SacError

    frames = [np.full((1152, 1152), 4000 * (k + 1), np.uint16) for k in range(12)]
    window, _ = _replay_window(qtbot, tmp_path, monkeypatch, frames)
    monkeypatch.setattr("sacapp.calibration_wizard.LIVE_INTERVAL_S", 0.05)
    refusals = []

    def placing(parent, title, text):  # the operator tries other jobs while the stream runs
        qtbot.waitUntil(lambda: wizard.procedure.review_box.live_frames >= 1, timeout=30000)
        for job in (lambda: window.model.start_live("flood"), window.model.snap):
            try:
                job()
                refusals.append(None)
            except SacError as exc:
                refusals.append(str(exc))
        window.model.stop_live()  # had it started

    def stand_in(devices_at, layout, *, depths_mm, radiometry, progress):
        devices_at("board", 0.0)  # the prompt, streaming until the operator says OK
        raise RuntimeError("stop after the station")

    monkeypatch.setattr("sacapp.calibration_wizard.QMessageBox.information", placing)
    wizard = window.bench_control.open_wizard(procedure=stand_in, depths_mm=(40.0,),
                                              radiometry=False)
    wizard.next()
    qtbot.waitUntil(lambda: len(refusals) == 2 and window.tasks.busy == 0, timeout=30000)
    assert refusals == [
        "cannot start live mode: the camera and projector are busy with another action "
        "(the calibration wizard)",
        "cannot snap a frame: the camera and projector are busy with another action "
        "(the calibration wizard)"], refusals
    assert "stop after the station" in wizard.error_label.text()
    assert window.model.devices.holder is None  # released when the procedure ended
