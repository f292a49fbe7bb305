"""Live confocal speed: the per-trial update against a frame copy and against today's path.

1. Paper rig (16 views of 320x400 from one 3072x2048 uint16 frame, 12-bit, tiles 16 px with 2 px
   margins): today's ``TrialStream.add_trial`` (warp every view, then accumulate) against the
   camera-space update of ``engine.live`` at full resolution and 2x2-binned, in one batch and
   in a sliding window of 32 trials; printed as "N.Nx a frame copy". Then how the images
   differ from today's path (extracted and dark means, relative to the extracted mean).
2. High-speed 1-megapixel frame (1024x1024, 12-bit, 16 views of 256x256): trials per second of the
   windowed update, and the latency from a trial's frame to the updated displayed image
   (update + rectify the sums + estimator + confocal SAP).
3. Sliding-window cost per trial at W = 16, 64, 256 (it must not grow with W; W = 16, one period
   of the 16-pattern plan, keeps each pattern's sum as a reference to its one frame).

Frames are handed over to the window (``keep=True``, as a camera that allocates each frame; a
driver that reuses its buffers costs one frame copy more at bin 1).

Timing: the candidates of each comparison run interleaved, one call each per round, each
keeps its best round (load from other processes hits them alike).

Run: python bench/bench_live.py [rounds]
"""

from __future__ import annotations

import sys
import time

import cv2
import numpy as np

from timing import cpu_model, interleaved_ms  # noqa: E402  (bench/timing.py)

from engine.live.camera_space import plan_camera_space
from engine.live.images import live_images
from engine.live.window import LiveAccumulator
from engine.patterns.sequence import generate
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.handmade import grid_calibration
from engine.recon.rectify import plan_rectification
from engine.recon.stream import TrialStream

from bench_recon import interleaved_ms  # the same interleaved best-of timing


def scene_frames(cal, count: int, rng) -> list[np.ndarray]:
    """Smooth random uint16 camera frames (a textured scene, 12-bit)."""
    shape = cal.camera_format.array_shape
    out = []
    for _ in range(count):
        noise = rng.random(shape[1:]).astype(np.float32)
        smooth = cv2.GaussianBlur(noise, (0, 0), 3.0)
        smooth = (smooth - smooth.min()) / (np.ptp(smooth) + 1e-9)
        out.append((200 + 3500 * smooth).astype(np.uint16)[None])
    return out


#: Distinct frame arrays the schedules cycle through: 5 divides no window here, so the frame
#: leaving a window is never the very array arriving (as with a camera's new frames; a replay
#: of the same arrays changes no sum and costs nothing, ``LiveAccumulator.add_trial``).
SCENE_FRAMES = 5


class Trials:
    """A cyclic schedule over ``frames``: trial t shows pattern t mod P."""

    def __init__(self, frames, patterns):
        self.frames, self.patterns, self.t = frames, patterns, 0

    def next(self):
        p = self.t % len(self.patterns)
        frame = self.frames[self.t % len(self.frames)]
        self.t += 1
        return frame, p


def today_stream(cal):
    plan = plan_rectification(cal)
    return TrialStream(plan, ConfocalAccumulator.for_calibration(cal, camera_valid=plan.valid))


def paper_rig(rounds: int) -> None:
    from engine.rigs.build import build_rig
    from engine.rigs.schema import load_rig
    from engine.sim.truth import calibration_from_truth
    cal = calibration_from_truth(build_rig(load_rig("paper")))
    rng = np.random.default_rng(0)
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=32, tile_px=16, margin_px=2)
    frames = scene_frames(cal, SCENE_FRAMES, rng)
    masks = [patterns.trial(p) for p in range(len(patterns))]
    today = today_stream(cal)
    plans = {b: plan_camera_space(cal, patterns, bin_factor=b) for b in (1, 2)}
    runs = {}
    for b in (1, 2):
        for window in (None, 32):
            for sums in ("pattern", "class"):
                live = LiveAccumulator(plans[b], window=window, sums=sums)
                feed = Trials(frames, patterns)
                runs[(b, window, sums)] = (lambda live=live, feed=feed:
                                           live.add_trial(*feed.next(), keep=True))
    feed_today = Trials(frames, patterns)

    def today_trial():
        frame, p = feed_today.next()
        today.add_trial(frame, lit=masks[p][0], extract=masks[p][1])

    for fn in runs.values():      # fill the windows first: the steady state is what counts
        for _ in range(40):
            fn()
    t = interleaved_ms({"copy": frames[0].copy, "today": today_trial, **runs}, rounds)
    today.close()
    V, rows, cols = (len(cal.cameras), *cal.ref_shape_rc)
    print(f"paper rig: {V} views of {rows}x{cols} from a {cal.camera_format.shape_rc[1]}x"
          f"{cal.camera_format.shape_rc[0]} uint16 frame; frame copy {t['copy']:.2f} ms")
    print(f"  today's path (warp every view, then accumulate): {t['today']:.2f} ms = "
          f"{t['today'] / t['copy']:.1f}x a frame copy")
    for (b, window, sums), _ in runs.items():
        label = (f"camera space, {'full resolution' if b == 1 else '2x2 binned'}, "
                 f"{'all trials' if window is None else f'window of {window}'}, {sums} sums")
        name = (b, window, sums)
        print(f"  {label}: {t[name]:.2f} ms = {t[name] / t['copy']:.1f}x a frame copy, "
              f"{t['today'] / t[name]:.1f}x faster than today's path")
    for b in (1, 2):
        name = min((k for k in runs if k[0] == b and k[1] == 32), key=t.get)
        print(f"  best windowed update at bin {b} ({name[2]} sums): {t[name] / t['copy']:.1f}x a "
              f"frame copy (goal <= 3x)")
    differences(cal, patterns, frames, plans)


def differences(cal, patterns, frames, plans) -> None:
    """How the camera-space images differ from today's path on the same trials."""
    today = today_stream(cal)
    P = len(patterns)
    lives = {b: LiveAccumulator(plans[b]) for b in plans}
    for p in range(P):
        lit, extract = patterns.trial(p)
        today.add_trial(frames[p % len(frames)], lit=lit, extract=extract)
        for live in lives.values():
            live.add_trial(frames[p % len(frames)], p)
    ref = today.accumulator
    level = ref.extracted_mean()[ref.extracted_valid()].mean()
    for b, live in lives.items():
        acc = live.accumulator()
        parts = []
        for what, a, r, valid in (("E1", acc.extracted_mean(), ref.extracted_mean(),
                                   acc.extracted_valid() & ref.extracted_valid()),
                                  ("E0", acc.dark_mean(), ref.dark_mean(),
                                   acc.dark_valid() & ref.dark_valid())):
            d = np.abs(a - r)[valid] / level
            parts.append(f"{what} median {np.median(d):.1e}, {100 * (d > 1e-3).mean():.0f}% of "
                         f"pixels > 1e-3, max {d.max():.3f}")
        print(f"  vs today's images, bin {b} (|difference| / mean extracted value): " + "; ".join(parts))
    today.close()


def high_speed(rounds: int) -> None:
    import dataclasses
    cal = grid_calibration(grid_rc=(4, 4), camera_region_rc=(256, 256), ref_shape_rc=(256, 256))
    # a 12-bit high-speed camera (white level 4095), as the scene frames are
    cal = dataclasses.replace(cal, camera_format=dataclasses.replace(cal.camera_format,
                                                                    white_level=4095))
    rng = np.random.default_rng(1)
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=32, tile_px=16, margin_px=2)
    frames = scene_frames(cal, SCENE_FRAMES, rng)
    plan = plan_camera_space(cal, patterns)
    live = LiveAccumulator(plan, window=32)
    feed = Trials(frames, patterns)
    batch = LiveAccumulator(plan)
    feed_b = Trials(frames, patterns)
    klass = LiveAccumulator(plan, window=32, sums="class")
    feed_c = Trials(frames, patterns)
    today = today_stream(cal)
    feed_t = Trials(frames, patterns)
    masks = [patterns.trial(p) for p in range(len(patterns))]

    def today_trial():
        frame, p = feed_t.next()
        today.add_trial(frame, lit=masks[p][0], extract=masks[p][1])

    for _ in range(40):
        live.add_trial(*feed.next())
        klass.add_trial(*feed_c.next())
    t = interleaved_ms({"copy": frames[0].copy,
                        "window": lambda: live.add_trial(*feed.next(), keep=True),
                        "batch": lambda: batch.add_trial(*feed_b.next()), "today": today_trial,
                        "class": lambda: klass.add_trial(*feed_c.next(), keep=True),
                        "display": lambda: live_images(live, sap=False),
                        "display_class": lambda: live_images(klass, sap=False)}, rounds)
    today.close()
    print(f"1-megapixel high-speed frame (1024x1024 uint16, 16 views of 256x256): frame copy "
          f"{t['copy']:.3f} ms")
    print(f"  windowed update (W=32): {t['window']:.3f} ms = {1e3 / t['window']:.0f} trials/s best "
          f"round; all-trials update {t['batch']:.3f} ms; today's path {t['today']:.2f} ms = "
          f"{1e3 / t['today']:.0f} trials/s")
    sustained(live, feed, frames)
    px = sum((r.stop - r.start) * (c.stop - c.start) for _, r, c in plan.tiles)
    # W = P (one period of the cyclic schedule): each pattern's sum is its one frame in the
    # window, held by reference, so a trial reads the frame once (the saturation check); a
    # window of several periods adds the new frame to its pattern's sum and subtracts the old
    # one (frame 2 + sum read and written, twice)
    item = live._A.itemsize
    aliased = bool(live._alias)
    touched = px * (2 if aliased else 2 + 2 * (2 + 2 * item)) / 2**20
    what = ("the saturation check alone (W = P: the pattern sums are the window's frames)" if aliased
            else f"the saturation check, one addition and one subtraction "
                 f"({'uint16' if item == 2 else 'float32'} pattern sums)")
    print(f"  bound: memory traffic of {what} over the {px / 1e6:.2f} M pixels the views own: "
          f"{touched:.0f} MB per trial against 4 MB for a frame copy "
          f"({t['window'] / t['copy']:.1f}x a frame copy in time)")
    print(f"  display (pattern sums): form the estimator sums, rectify, differential, confocal SAP "
          f"{t['display']:.1f} ms; latency from a trial's frame to the updated image "
          f"{t['window'] + t['display']:.1f} ms")
    print(f"  with class sums instead: update {t['class']:.3f} ms = {1e3 / t['class']:.0f} trials/s, "
          f"display {t['display_class']:.1f} ms, latency {t['class'] + t['display_class']:.1f} ms")
    # a 16-pattern plan: its period divides every window below
    window_cost(cal, generate("permuted", shape_rc=cal.ref_shape_rc, trials=16, tile_px=16,
                              margin_px=2), frames, rounds)


def sustained(live, feed, frames, n: int = 3000) -> None:
    """Trials back to back, as a camera delivers them: the wall rate (the load's) and the CPU
    rate (the code's: trials per CPU-second of the process, on the one thread that runs the
    update), once on the 5 scene frames (10 MB: they stay in the 32 MB L3 cache) and once on fresh
    buffers, 25 frames = 50 MB (each frame comes from memory, as a camera's DMA buffer does)."""
    import gc
    from timing import cpu_timed, load_average

    fresh = [frames[k % len(frames)].copy() for k in range(25)]
    gc.collect()
    for name, pool in (("cached frames", frames), ("fresh frames", fresh)):
        feed.frames = pool   # the same schedule goes on: the window stays one period (aliased)
        run = cpu_timed(lambda: live.add_trial(*feed.next(), keep=True), n)
        threads = "1 thread" if run["process_s"] < 1.2 * run["thread_s"] else (
            f"{run['process_s'] / run['thread_s']:.1f} threads' worth")
        print(f"  sustained over {n} trials ({name}): wall {n / run['wall_s']:.0f} trials/s "
              f"({load_average()}); CPU {1e3 * run['process_s'] / n:.4f} ms a trial = "
              f"{n / run['process_s']:.0f} trials per CPU-second ({threads}, {run['gc']} GC "
              f"runs): a quiet core sustains ~{n / run['process_s']:.0f} trials/s (goal >= 4225, "
              "a DLPC350's 1-bit rate)")
    feed.frames = frames


def window_cost(cal, patterns, frames, rounds: int) -> None:
    """Per-trial cost at W = 16, 64, 256, each run for a block of trials in a row (its own
    steady state: the leaving frame is W trials old, as live), blocks of the three interleaved
    over the rounds; best block per W."""
    plan = plan_camera_space(cal, patterns)
    lives, feeds = {}, {}
    for W in (16, 64, 256):
        lives[W], feeds[W] = LiveAccumulator(plan, window=W), Trials(frames, patterns)
        for _ in range(W + 8):
            lives[W].add_trial(*feeds[W].next())
    best = {W: np.inf for W in lives}
    cpu = {W: 0.0 for W in lives}
    block, blocks = 32, max(3, rounds // 5)
    for _ in range(blocks):
        for W, live in lives.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            for _ in range(block):
                live.add_trial(*feeds[W].next(), keep=True)
            best[W] = min(best[W], (time.perf_counter() - start) / block * 1e3)
            cpu[W] += (time.process_time() - start_cpu) / (block * blocks) * 1e3
    print("  sliding window cost per trial (best block, wall; mean CPU): " + ", ".join(
        f"W={W} {best[W]:.3f} ms, CPU {cpu[W]:.3f} ms = {1e3 / cpu[W]:.0f} trials per "
        f"CPU-second ({lives[W].ring_bytes / 2**20:.0f} MB ring)" for W in lives)
        + f"; W=256 / W=64 = {best[256] / best[64]:.2f}x (same operations on "
          f"{', '.join(sorted({str(live._A.dtype) for live in lives.values()}))} pattern sums; the "
          "ring's memory is what grows; W=16, one period, holds the frames by reference)")


def main(rounds: int = 60) -> None:
    import os
    from timing import load_average
    print(f"CPU: {cpu_model()}, {os.cpu_count()} cores; OpenCV threads {cv2.getNumThreads()}; "
          f"{load_average()} (other processes share the cores: wall times are theirs, CPU "
          "times the code's)")
    paper_rig(rounds)
    high_speed(rounds)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 60)
