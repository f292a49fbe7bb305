"""The live confocal image of a moving scene against the static one (printed, no asserts).

For each scene pair (static, moving) on the demo rig: a window of 32 trials (16 patterns, tiles
16 px, margins 2 px) at 100 trials/s, then the NCC of the window's confocal + SAP with the
unoccluded target where it is at the last trial (the simulator's truth per trial), and the
ratio moving / static (goal >= 0.8 for the soldier).

    python bench/bench_live_motion.py
"""

from __future__ import annotations

from engine.demo.figures import ncc
from engine.live.session import LiveSession
from engine.live.simulated import SimulatedLiveSource
from engine.patterns.sequence import generate


def live_ncc(scene: str, *, window: int = 32) -> tuple[float, float]:
    source = SimulatedLiveSource("demo", scene, seed=2)
    cal = source.calibration
    patterns = generate("permuted", shape_rc=cal.ref_shape_rc, trials=16, tile_px=16, margin_px=2)
    session = LiveSession(cal, patterns, source, window=window, rate_hz=100.0)
    for _ in range(window):
        session.step()
    images = session.images()
    now = (session.trial - 1) / session.rate_hz
    truth = source.renderer.truth_at(now)
    moved_px = max((abs(v[0]) + abs(v[1])) * now / source.renderer.rig.reference.px_mm
                   for v in source.renderer.velocities.values()) if source.renderer.moving else 0.0
    return ncc(images.confocal_sap.image, truth.target_image, images.confocal_sap.valid), moved_px


def main() -> None:
    for static, moving in (("soldier", "soldier-walking"), ("murky", "murky-drift")):
        a, _ = live_ncc(static)
        b, moved = live_ncc(moving)
        print(f"{moving}: NCC with the target where it is now {b:.3f} (moved {moved:.1f} reference "
              f"px during the window) vs {static} {a:.3f}: ratio {b / a:.2f} (goal >= 0.8)")


if __name__ == "__main__":
    main()
