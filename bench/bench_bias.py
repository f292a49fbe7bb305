"""Off-plane bias of the normalised estimator on the design note's idealised bench (no noise):
nominal fill vs the lit fraction realised at each pixel, and the Hadamard design's overlap.

    PYTHONPATH=. python bench/bench_bias.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from engine.patterns.designs import s_matrix_row  # noqa: E402
from engine.recon.accumulator import ConfocalAccumulator  # noqa: E402
from tests.recon.idealised import accumulate, make_bench  # noqa: E402

M, T, N = 16, 300, 32


def bias(bench, **kw) -> float:
    acc = accumulate(bench, ConfocalAccumulator(bench.trials.shape[1:], projector_count=M,
                                                coaxial=[False, True], **kw))
    C = acc.normalized()
    off = ~bench.on_plane & C.valid[0]
    return float(C.image[0][off].mean() / M)


def main() -> None:
    rng = np.random.default_rng(11)
    patterns = np.zeros((N, T), bool)
    for t, f in enumerate(rng.uniform(0.45, 0.65, N)):
        patterns[t, rng.permutation(T)[:round(f * T)]] = True
    bench = make_bench(patterns, M=M, shape_rc=(100, 200))
    print(f"trials lighting {patterns.mean():.4f} on average for a nominal 0.5: off-plane bias "
          f"{100 * bias(bench, fill_fraction=0.5):+.3f}% of W with the nominal fill, "
          f"{100 * bias(bench):+.3f}% with the realised one")
    order = 31
    had = np.array([s_matrix_row(t, order=order, n_tiles=order) for t in range(order)])
    bench = make_bench(had, M=M, shape_rc=(100, 200))
    own = bench.lit[0].size / order
    print(f"Hadamard S-matrix N={order}: off-plane bias {100 * bias(bench):+.3f}% of W counting the "
          f"own tile (-1/(2N) = {-100 / (2 * order):+.3f}%), {100 * bias(bench, own_area_px=own):+.3f}% "
          "leaving it out")


if __name__ == "__main__":
    main()
