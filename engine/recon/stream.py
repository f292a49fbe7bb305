"""Physical frames in, estimator sums updated: rectification fused with accumulation.

:meth:`ConfocalAccumulator.add_trial` takes views already rectified. At the rig's rates the
cost that matters is memory traffic, so :class:`TrialStream` rectifies one view and adds it to
the sums while it is still in cache, and spreads the views over a small thread pool (OpenCV
and NumPy release the GIL; different views touch different arrays).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import numpy as np

from engine.errors import SacError
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.rectify import (Linearize, RectifyPlan, check_frames, rectify_view,
                                  saturated_view)


class TrialStream:
    """Feeds raw camera frames through rectification into a :class:`ConfocalAccumulator`.

    Parameters
    ----------
    plan : the rectification plan of the rig.
    accumulator : its views_shape must equal ``plan.views_shape``.
    linearize : optional callable ``frames -> float array`` (inverse camera response),
        applied to the raw frame before warping; saturation is judged on the raw frame.
    workers : threads over which the views are spread (1 = serial).
    keep_views : if False, coded trials are rectified through per-worker scratch buffers and
        ``views`` is not filled (less memory traffic); floodlit and probe trials always fill it.

    Attributes
    ----------
    views : (V, rows, cols) float32, the last frame's rectified views (overwritten by the
        next call: copy it to keep it).
    """

    def __init__(self, plan: RectifyPlan, accumulator: ConfocalAccumulator, *,
                 linearize: Linearize | None = None, workers: int = 2, keep_views: bool = True):
        if tuple(accumulator.shape) != plan.views_shape:
            raise SacError(f"accumulator views_shape {accumulator.shape} does not match the "
                           f"rectification plan {plan.views_shape}")
        if int(workers) < 1:
            raise SacError(f"workers={workers} must be at least 1")
        self.plan = plan
        self.accumulator = accumulator
        self.linearize = linearize
        self.views = np.empty(plan.views_shape, np.float32)
        self._saturated = np.zeros(plan.views_shape, bool)
        self._sat_dirty = np.zeros(plan.view_count, bool)
        self._pool = ThreadPoolExecutor(int(workers)) if int(workers) > 1 else None
        self._workers = int(workers)
        self.keep_views = bool(keep_views)
        # one cache-sized scratch view per worker when the views need not be kept
        self._scratch = np.empty((self._workers, *plan.ref_shape_rc), np.float32)
        self._native = np.empty((self._workers, *plan.ref_shape_rc), np.uint16)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)

    def __enter__(self) -> "TrialStream":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _run(self, raw: np.ndarray, frames: np.ndarray, per_view, what: str, *,
             keep: bool = True) -> np.ndarray | None:
        """Rectify every view (and apply ``per_view(k, view)``); returns the saturation mask.

        With ``keep`` False the views go through per-worker scratch buffers, not ``views``."""
        level = self.plan.saturation_level
        check_finite = frames.dtype.kind == "f"
        any_hot = np.zeros(self.plan.view_count, bool)
        # a contiguous max over the whole frame is ~10x cheaper than strided maxima per region
        hot_frame = [bool(raw[i].max() >= level) for i in range(raw.shape[0])]

        def work(slot: int, ks: Sequence[int]) -> None:
            for k in ks:
                # uint16 frames are warped as uint16 (cv2.accumulate adds them to float sums);
                # the float32 copy is made only when the views are kept
                out = self.views[k] if keep else self._scratch[slot]
                view = rectify_view(frames, self.plan, k, out=out, native=self._native[slot])
                if keep and view is not out:
                    np.copyto(out, view)
                if check_finite and not np.isfinite(view.sum()):
                    raise SacError(f"{what}: view {k} ({self.plan.names[k]}) holds non-finite "
                                   "values after linearisation")
                hot = (saturated_view(raw, self.plan, k, level)
                       if hot_frame[self.plan.physical_index[k]] else None)
                any_hot[k] = hot is not None
                if hot is not None or self._sat_dirty[k]:
                    self._saturated[k] = False if hot is None else hot
                    self._sat_dirty[k] = hot is not None
                if per_view is not None:
                    per_view(k, view)

        V = self.plan.view_count
        if self._pool is None:
            work(0, range(V))
        else:
            # interleaved halves: neighbouring views cost the same
            futures = [self._pool.submit(work, i, range(i, V, self._workers))
                       for i in range(self._workers)]
            for future in futures:
                future.result()
        return self._saturated if any_hot.any() else None

    def _frames(self, frames: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
        raw = check_frames(frames, self.plan, what)
        if self.linearize is None:
            return raw, raw
        lin = np.asarray(self.linearize(raw))
        if lin.shape != self.plan.frame_shape:
            raise SacError(f"{what}: linearize returned shape {lin.shape}, expected "
                           f"{self.plan.frame_shape}")
        return raw, lin.astype(np.float32, copy=False)

    def add_trial(self, frames: np.ndarray, *, lit: np.ndarray, extract: np.ndarray) -> np.ndarray:
        """Rectify one coded trial's frames and add them. Returns ``self.views`` (not filled
        for integer frames when ``keep_views`` is False).

        frames : (count, rows, cols) raw camera frames; lit, extract : (rows, cols) bool.
        """
        acc = self.accumulator
        what = acc.next_trial_name
        masks = acc.prepare_trial(lit=lit, extract=extract)
        raw, frames = self._frames(frames, what)
        if frames.dtype.kind == "f":
            # linearised frames could hold NaN: check every view before any sum changes
            sat = self._run(raw, frames, None, what)
            for k in range(self.plan.view_count):
                acc.accumulate_view(k, self.views[k], masks)
        else:
            sat = self._run(raw, frames, lambda k, v: acc.accumulate_view(k, v, masks), what,
                            keep=self.keep_views)
        acc.finish_trial(masks, saturated=None if sat is None else sat.copy())
        return self.views

    def add_floodlit(self, frames: np.ndarray) -> np.ndarray:
        """Rectify and add the floodlit trial. Returns ``self.views``."""
        raw, frames = self._frames(frames, "floodlit trial")
        sat = self._run(raw, frames, None, "floodlit trial")
        self.accumulator.add_floodlit(self.views, saturated=None if sat is None else sat.copy())
        return self.views

    def add_coaxial_probe(self, frames: np.ndarray, *, views: Sequence[int] | None = None
                          ) -> np.ndarray:
        """Rectify and add a coaxial probe trial (only the coaxial projector lit)."""
        raw, frames = self._frames(frames, "coaxial probe")
        sat = self._run(raw, frames, None, "coaxial probe")
        self.accumulator.add_coaxial_probe(self.views, views=views,
                                           saturated=None if sat is None else sat.copy())
        return self.views

    def add_coaxial_pattern_probe(self, frames: np.ndarray, pattern: np.ndarray, *,
                                  views: Sequence[int]) -> np.ndarray:
        """Rectify and add a coaxial pattern probe (the coaxial projector lit with ``pattern``)."""
        raw, frames = self._frames(frames, "coaxial pattern probe")
        self._run(raw, frames, None, "coaxial pattern probe")
        self.accumulator.add_coaxial_pattern_probe(self.views, pattern, views=views)
        return self.views
