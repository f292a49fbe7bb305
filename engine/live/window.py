"""Live confocal sums over all trials or over a sliding window of the last W trials.

A trial adds its (binned) camera frame to the sum of the frames lit by its own pattern, ``A_p``
(one unmasked pass over the pixels the views own). The estimator sums are masked sums of these,
``S1 = sum_p m_p A_p``, ``S0 = sum_p (1 - L_p) A_p``, ``Sa = sum_p A_p``, formed only when an
image is made (3 P passes then, none per trial): a trial costs one pass instead of three. With
a window, the trial that leaves is subtracted from its pattern's sum (one pass more): its frame
waits in a ring of W frames, the only memory that grows with W; the P pattern sums take
P frames of float32, or of uint16 when a window of integer frames cannot overflow them (at most
ceil(W / P) frames per pattern of values up to the white level: half the memory traffic).

``sums="class"`` keeps the three estimator sums themselves instead (three masked passes per
trial, none per image; with a window, one difference image when the leaving trial had the same
pattern): cheaper when images are wanted more often than every 3 P / 2 trials (the GUI
replaying frames), dearer at camera rates.

Exactness: integer frames make integer sums, which float32 holds exactly below 2**24 (W x the
largest camera value), so a window's sums equal the batch sums of the same W trials bit for
bit; linearised (float) frames agree to float rounding.
"""

from __future__ import annotations

from typing import Callable

import cv2
import numpy as np

from engine.errors import SacError
from engine.live.camera_space import (CameraSpacePlan, bin_frames, count_weights, rectify_sums,
                                      saturated_tiles)
from engine.recon.accumulator import ConfocalAccumulator
from engine.recon.estimators import ConfocalSums, trial_fills
from engine.recon.rectify import Linearize

#: The pattern sums live in memory: a bound against plans too large for live mode.
MAX_PATTERN_SUMS_BYTES = 4 * 2**30


class LiveAccumulator:
    """Camera-space confocal sums, per trial, optionally over the last ``window`` trials.

    Parameters
    ----------
    plan : from :func:`engine.live.camera_space.plan_camera_space`.
    window : W, the number of trials kept (None: every trial since the start).
    linearize : optional inverse camera response, ``frames -> float array`` (per trial; it
        costs a pass over the frame and makes the sums float).
    fill_fraction : the estimators' f (default: the mean lit fraction of the trials summed).
    response : optional ``(offset, gain)``: an affine camera response ``light = offset + gain
        code`` (a linear sensor with a black level), applied to the sums when an image is
        made instead of to every frame (sums of codes are affine in the sums of light).
    """

    def __init__(self, plan: CameraSpacePlan, *, window: int | None = None,
                 linearize: Linearize | None = None, fill_fraction: float | None = None,
                 response: tuple[float, float] | None = None, sums: str = "pattern"):
        if window is not None and int(window) < 1:
            raise SacError(f"window={window}: a sliding window holds at least one trial")
        self.plan = plan
        self.window = None if window is None else int(window)
        self.linearize: Callable | None = linearize
        if response is not None and linearize is not None:
            raise SacError("give either linearize (per frame) or an affine response, not both")
        self.response = None if response is None else (float(response[0]), float(response[1]))
        if sums not in ("pattern", "class"):
            raise SacError(f"sums={sums!r} must be 'pattern' or 'class'")
        self.sums = sums
        shape = plan.binned_shape
        P = plan.pattern_count
        if sums == "pattern" and P * int(np.prod(shape)) * 4 > MAX_PATTERN_SUMS_BYTES:
            raise SacError(f"{P} patterns of {shape[1]}x{shape[2]} camera pixels need "
                           f"{P * int(np.prod(shape)) * 4 / 2**30:.1f} GiB of pattern sums: use "
                           "fewer patterns in the live plan, or bin 2")
        # frames summed per pattern (sums "pattern"), or the estimator sums kept (sums "class")
        integer = linearize is None and np.dtype(plan.calibration.camera_format.dtype).kind in "ui"
        per_pattern_max = None if self.window is None else -(-self.window // P)
        narrow = integer and per_pattern_max is not None \
            and per_pattern_max * plan.saturation_level <= np.iinfo(np.uint16).max
        self._A = (np.zeros((P, *shape), np.uint16 if narrow else np.float32)
                   if sums == "pattern" else None)
        self._A_max_count = per_pattern_max if narrow else None
        self._alias: dict[int, np.ndarray] = {}   # pattern -> the one frame its sum equals
        self._S = {name: np.zeros(shape, np.float32) for name in ("Sa", "S1", "S0")}
        self._n1 = np.zeros(plan.ref_shape_rc, np.int32)
        self._n0 = np.zeros(plan.ref_shape_rc, np.int32)
        self._lit_sum = 0.0
        self._count = 0          # trials in the sums
        self._per_pattern = np.zeros(P, int)   # of which, lit by each pattern
        self.trials_seen = 0     # trials ever added
        self._sat = np.zeros(shape, np.uint16)
        self._sat_trials = 0     # trials in the sums with a saturated pixel
        self._ring: list[np.ndarray | None] = [None] * (self.window or 0)
        self._ring_pattern = np.full(self.window or 0, -1, int)
        self._ring_hot: dict[int, np.ndarray] = {}
        self._spare: np.ndarray | None = None
        self._ring_ours = np.zeros(self.window or 0, bool)   # ring buffers we may reuse
        self._diff: np.ndarray | None = None
        self._weights: dict | None = None   # count_weights of the current counts
        self._pattern_sums: dict = {}         # fx_sum, gx_sum of the current counts
        self._fill = None if fill_fraction is None else float(fill_fraction)
        self._acc = ConfocalAccumulator.for_calibration(plan.calibration, camera_valid=plan.ref_valid,
                                                        fill_fraction=fill_fraction,
                                                        fill_model=plan.fill_model)
        size = int(np.prod(plan.ref_shape_rc))
        # each pattern's f_t as the realised fill counts it (``ConfocalAccumulator``)
        self._others, self._dark_others = np.array(
            [trial_fills(plan.fill_model, f * size, size) for f in plan.lit_fraction]).T.reshape(2, -1)

    @property
    def trial_count(self) -> int:
        """Trials in the sums now (at most ``window``)."""
        return self._count

    @property
    def ring_bytes(self) -> int:
        """Memory held for the window (W binned frames)."""
        return sum(a.nbytes for a in self._ring if a is not None)

    def _prepared(self, frames: np.ndarray, keep: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Binned (and linearised) frames, in the spare buffer when a window keeps them;
        and the binned saturation mask or None."""
        frames = original = np.asarray(frames)
        if frames.shape != self.plan.frame_shape:
            raise SacError(f"trial {self.trials_seen}: camera frame array has shape {frames.shape}, "
                           f"expected {self.plan.frame_shape} (count, rows, cols)")
        hot = None
        if frames.dtype.kind != "f":
            hot, peak = saturated_tiles(frames, self.plan)
            if peak > self.plan.saturation_level:
                self._widen()   # values above the white level: uint16 sums could overflow
        if self.linearize is not None:
            frames = np.asarray(self.linearize(frames), np.float32)
        elif frames.dtype.kind == "f":
            frames = frames.astype(np.float32, copy=False)
        if frames.dtype.kind == "f" and not np.isfinite(frames.sum()):
            raise SacError(f"trial {self.trials_seen}: frame holds non-finite values")
        if self.window is None or (keep and self.plan.bin_factor == 1 and frames is original):
            return bin_frames(frames, self.plan), hot
        if self._spare is None or self._spare.dtype != frames.dtype:
            self._spare = np.empty(self.plan.binned_shape, frames.dtype)
        return bin_frames(frames, self.plan, out=self._spare), hot

    def _widen(self) -> None:
        """Pattern sums to float32 (when uint16 could no longer hold them)."""
        if self._A is not None and self._A.dtype != np.float32:
            self._A = self._A.astype(np.float32)
            self._A_max_count = None

    def _apply(self, frames: np.ndarray, p: int, sign: int, *, counts: bool = True) -> None:
        """Add (sign +1) or subtract (-1) ``frames`` to pattern ``p``'s sum; ``counts`` False
        when a trial of the same pattern leaves as this one arrives (counts unchanged)."""
        if self._A is not None:
            self._materialised(p)
            if (self._A_max_count is not None and sign > 0 and counts
                    and self._per_pattern[p] + 1 > self._A_max_count) or frames.dtype.kind == "f":
                self._widen()   # more trials of one pattern than a cyclic window holds
            targets = ((self._A[p], None),)
        else:
            targets = ((self._S["Sa"], None), (self._S["S1"], self.plan.extract_u8[p]),
                       (self._S["S0"], self.plan.dark_u8[p]))
        for i, rows, cols in self.plan.tiles:
            f = frames[i, rows, cols]
            for target, mask in targets:
                t, m = target[i, rows, cols], None if mask is None else mask[i, rows, cols]
                if t.dtype == np.uint16:    # exact: the sum never exceeds 65535 (see __init__)
                    (cv2.add if sign > 0 else cv2.subtract)(t, f, dst=t)
                elif sign > 0:
                    cv2.accumulate(f, t, mask=m)
                else:
                    cv2.subtract(t, f, dst=t, mask=m, dtype=cv2.CV_32F)
        if counts:
            self._n1 += sign * self.plan.ref_extract[p]
            self._n0 += sign * self.plan.ref_dark[p]
            self._lit_sum += sign * float(self.plan.lit_fraction[p])
            self._count += sign
            self._per_pattern[p] += sign
            self._weights = None

    def add_trial(self, frames: np.ndarray, pattern: int, *, keep: bool = False) -> None:
        """Add one trial's raw camera frames (count, rows, cols), lit by pattern ``pattern``
        of the plan; with a full window, the oldest trial leaves. ``keep`` True lets the window
        hold ``frames`` itself instead of a copy (the caller never writes into it again)."""
        p = int(pattern)
        if not 0 <= p < self.plan.pattern_count:
            raise SacError(f"trial {self.trials_seen}: pattern {pattern} is not one of the "
                           f"plan's {self.plan.pattern_count} patterns")
        new, hot = self._prepared(frames, keep)
        ours = new is not frames
        if new is self._spare:
            self._spare = None        # it joins the ring below
        if self.window is None:
            self._apply(new, p, +1)
        else:
            slot = self.trials_seen % self.window
            old, p_old = self._ring[slot], int(self._ring_pattern[slot])
            same = old is not None and p_old == p   # a cyclic schedule whose period divides W
            if same and new is old and new.dtype.kind in "ui":
                # the very frame leaves as it arrives again (recorded frames replayed, held by
                # reference, as the GUI's live confocal does): the integer sums are exactly what
                # they were, nothing to add or subtract
                pass
            elif same and self._A is None:
                self._class_difference(new, old, p)
            elif same and self._per_pattern[p] == 1 and new.dtype.kind in "ui":
                # the pattern's sum is its one frame in the window (one period of a cyclic
                # schedule), which leaves as this one arrives: the sum is the arriving frame,
                # exactly, so it is held by reference (the ring holds the frame) and nothing
                # is added, subtracted or copied
                self._alias[p] = new
            else:
                self._apply(new, p, +1, counts=not same)
                if old is not None:
                    self._apply(old, p_old, -1, counts=not same)
            old_hot = self._ring_hot.pop(slot, None)
            if old is not None and old_hot is not None:
                self._sat -= old_hot
                self._sat_trials -= 1
            if hot is not None:
                self._ring_hot[slot] = hot
            # the arriving frame's buffer joins the ring; the leaving one becomes the spare
            self._ring[slot] = new
            if old is not None and self._ring_ours[slot]:
                self._spare = old     # only a buffer of ours is written into again
            self._ring_ours[slot] = ours
            self._ring_pattern[slot] = p
        if hot is not None:
            self._sat += hot
            self._sat_trials += 1
        self.trials_seen += 1

    def _materialised(self, p: int) -> None:
        """Pattern ``p``'s sum written out, where it was an alias of its one frame."""
        frame = self._alias.pop(p, None)
        if frame is not None:
            for i, rows, cols in self.plan.tiles:
                self._A[p][i, rows, cols] = frame[i, rows, cols]

    def _class_difference(self, new: np.ndarray, old: np.ndarray, p: int) -> None:
        """Class sums, same pattern in and out: one difference image, three masked passes."""
        ext, dark, S = self.plan.extract_u8[p], self.plan.dark_u8[p], self._S
        if self._diff is None:
            self._diff = np.empty(self.plan.binned_shape, np.float32)
        for i, rows, cols in self.plan.tiles:
            diff = self._diff[i, rows, cols]
            cv2.subtract(new[i, rows, cols], old[i, rows, cols], dst=diff, dtype=cv2.CV_32F)
            cv2.accumulate(diff, S["Sa"][i, rows, cols])
            cv2.accumulate(diff, S["S1"][i, rows, cols], mask=ext[i, rows, cols])
            cv2.accumulate(diff, S["S0"][i, rows, cols], mask=dark[i, rows, cols])

    def camera_sums(self) -> dict:
        """The estimator sums in camera space, formed now from the pattern sums (3 passes per
        pattern), and the reference-space counts. The arrays are reused by the next call."""
        S = self._S
        if self._A is None:
            return {**S, "n1": self._n1, "n0": self._n0, "N": self._count}
        for arr in S.values():
            arr.fill(0)
        for p in np.flatnonzero(self._per_pattern):
            A, ext, dark = self._alias.get(p, self._A[p]), self.plan.extract_u8[p], self.plan.dark_u8[p]
            for i, rows, cols in self.plan.tiles:
                a = A[i, rows, cols]
                cv2.accumulate(a, S["Sa"][i, rows, cols])
                cv2.accumulate(a, S["S1"][i, rows, cols], mask=ext[i, rows, cols])
                cv2.accumulate(a, S["S0"][i, rows, cols], mask=dark[i, rows, cols])
        return {**S, "n1": self._n1, "n0": self._n0, "N": self._count}

    def rectified(self, *, sa_views=None) -> dict:
        """The window rectified now: ``E1, E0`` class means and ``Sa`` sum (:func:`rectify_sums`,
        camera response applied), ``valid``, ``saturated`` (V, rows, cols), the counts ``n1, n0``,
        ``N`` and ``lit_sum``. Costs three warps per view (two where ``sa_views``, the views
        whose ``Sa`` is wanted, leaves it out)."""
        if self._count == 0:
            raise SacError("no trials in the live window yet: nothing to reconstruct")
        sat = self._sat > 0 if self._sat_trials else None
        counts = {"n1": self._n1, "n0": self._n0}
        if self._weights is None:
            self._weights = count_weights(self.plan, counts)
        identity = self.response is None or self.response == (0.0, 1.0)   # light = code
        r = rectify_sums(self.plan, self.camera_sums(), self._weights, saturated_cam=sat,
                         sa_views=sa_views, response=None if identity else self.response,
                         trials=self._count)
        return {**r, **counts, "N": self._count, "lit_sum": self._lit_sum, "fx_sum": self.fx_sum(),
                "gx_sum": self.gx_sum()}

    @property
    def coaxial(self) -> np.ndarray:
        """(V,) bool: the views that share a centre with a projector."""
        return self._acc.coaxial

    def estimator_sums(self, r: dict) -> ConfocalSums:
        """The estimators' record of a rectified window ``r`` (:meth:`rectified`), float32."""
        return ConfocalSums(r["E1"], r["E0"], r["n1"], r["n0"], r["N"], r["lit_sum"], r["fx_sum"],
                            self._acc.coaxial, self._acc.projector_count, self.fill_fraction,
                            r["Sa"], r["gx_sum"])

    @property
    def fill_fraction(self) -> float | None:
        """The lit fraction given to the estimators, or None (measured from the trials)."""
        return self._fill

    def fx_sum(self) -> np.ndarray:
        """(rows, cols) float64 ``sum_t m_t f_t`` over the trials in the sums (the realised
        fill's numerator), formed from the per-pattern trial counts: exact in a sliding window.
        Kept until the counts change (never, in a full window of a cyclic schedule)."""
        return self._per_pattern_sum("fx", self._others, self.plan.ref_extract)

    def gx_sum(self) -> np.ndarray:
        """(rows, cols) float64 ``sum_t (1 - L_t) g_t``, the dark trials' realised fill's
        numerator, as :meth:`fx_sum`."""
        return self._per_pattern_sum("gx", self._dark_others, self.plan.ref_dark)

    def _per_pattern_sum(self, name: str, per_trial: np.ndarray, masks: np.ndarray) -> np.ndarray:
        key = (name, self._per_pattern.tobytes())
        held = self._pattern_sums.get(name)
        if held is None or held[0] != key:
            total = np.zeros(self.plan.ref_shape_rc, np.float64)
            for p in np.flatnonzero(self._per_pattern):
                total += (self._per_pattern[p] * per_trial[p]) * masks[p]
            total.setflags(write=False)
            held = self._pattern_sums[name] = (key, total)
        return held[1]

    def accumulator(self) -> ConfocalAccumulator:
        """A :class:`ConfocalAccumulator` holding the window's sums rectified now (every
        estimator of the engine applies)."""
        r = self.rectified()
        acc = self._acc
        acc.camera_valid = r["valid"]
        acc.load_sums(S1=r["E1"] * self._n1, S0=r["E0"] * self._n0, Sa=r["Sa"], n1=self._n1,
                      n0=self._n0, trials=self._count, lit_sum=self._lit_sum,
                      saturated=r["saturated"], fx_sum=r["fx_sum"], gx_sum=r["gx_sum"])
        return acc

def affine_response(calibration) -> tuple[float, float] | None:
    """``(offset, gain)`` when the calibration's camera response is affine (two points, or
    collinear points), else None (then frames must be linearised one by one)."""
    entry = calibration.radiometry.get("camera")
    if entry is None:
        return (0.0, 1.0)
    from engine.calib.radiometric import Response
    response = Response.from_json(entry[0] if isinstance(entry, list) else entry)
    codes = np.asarray(response.codes, float)
    light = np.asarray(response.linear, float)[:, 0]
    gain = (light[-1] - light[0]) / (codes[-1] - codes[0])
    offset = light[0] - gain * codes[0]
    if np.allclose(offset + gain * codes, light, rtol=1e-6, atol=1e-9):
        return float(offset), float(gain)
    return None
