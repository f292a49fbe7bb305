"""Gray-code structured light: pattern stacks and a full-frame decoder.

The patterns are OpenCV's (``cv2.structured_light.GrayCodePattern``): for a projector of
``cols`` x ``rows`` pixels there are ``ceil(log2 cols)`` column bits then ``ceil(log2 rows)``
row bits, most significant first, each shown as the pattern followed by its inverse; then a
white and a black frame (``getImagesForShadowMasks``). OpenCV decodes one camera pixel per
``getProjPixel`` call (about 8 us, seconds for a frame); :func:`decode_gray_code` decodes the
whole frame at once with numpy and reproduces ``getProjPixel`` wherever both decode.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.calib.gray_noise import (MIN_READ_VAR, CaptureNoise, accept_at_error_rate, capture_noise,
                                    code_misread_probability, pair_confidence)
from engine.errors import SacError


def bit_counts(proj_shape_rc: tuple[int, int]) -> tuple[int, int]:
    """(column bits, row bits) OpenCV uses for a projector of ``proj_shape_rc`` (rows, cols)."""
    rows, cols = (int(v) for v in proj_shape_rc)
    if rows < 2 or cols < 2:
        raise SacError(f"proj_shape_rc={proj_shape_rc}: the projector must be at least 2x2 pixels")
    return int(np.ceil(np.log2(cols))), int(np.ceil(np.log2(rows)))


def pattern_count(proj_shape_rc: tuple[int, int]) -> int:
    """Number of coded frames (patterns and inverses, without the white/black pair)."""
    n_col, n_row = bit_counts(proj_shape_rc)
    return 2 * (n_col + n_row)


def gray_code_patterns(proj_shape_rc: tuple[int, int], *, dtype: str = "uint8") -> np.ndarray:
    """The Gray-code stack for one projector frame, white and black frames appended.

    Parameters
    ----------
    proj_shape_rc : (rows, cols) of the projector (or of the region the code covers).
    dtype : "uint8" or "uint16"; lit pixels take the dtype's maximum.

    Returns
    -------
    (pattern_count + 2, rows, cols) array of ``dtype``: patterns, then white, then black.
    """
    rows, cols = (int(v) for v in proj_shape_rc)
    bit_counts(proj_shape_rc)
    if dtype not in ("uint8", "uint16"):
        raise SacError(f"dtype={dtype!r}: expected 'uint8' or 'uint16'")
    coder = cv2.structured_light.GrayCodePattern.create(cols, rows)
    ok, patterns = coder.generate()
    if not ok:
        raise SacError(f"OpenCV could not generate Gray codes for a {cols}x{rows} projector")
    stack = np.empty((len(patterns) + 2, rows, cols), np.uint8)
    stack[:-2] = np.asarray(patterns)
    stack[-2] = 255
    stack[-1] = 0
    if dtype == "uint16":
        return stack.astype(np.uint16) * np.uint16(257)
    return stack


@dataclass(frozen=True)
class GrayCodeMap:
    """A dense camera-to-projector correspondence map.

    Attributes
    ----------
    col_map, row_map : (rows, cols) int32, projector column / row seen by each camera pixel
        (-1 where invalid).
    valid : (rows, cols) bool, every bit had enough contrast, the code lies inside the
        projector and (if a white/black pair was given) the pixel is lit.
    proj_shape_rc : (rows, cols) of the projector the code covers.
    confidence : (rows, cols) float32, the weakest decoded bit's pattern - inverse difference
        in standard deviations of a capture difference at the pixel's mid level
        (``engine.calib.gray_noise``): above ~3 a misread bit is a rare event.
    noise : the captures' noise the confidence is measured against.
    """

    col_map: np.ndarray
    row_map: np.ndarray
    valid: np.ndarray
    proj_shape_rc: tuple[int, int]
    confidence: np.ndarray | None = None
    noise: CaptureNoise | None = None

    @property
    def valid_fraction(self) -> float:
        return float(self.valid.mean())

    def correspondences(self, *, step: int = 1, mask: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Pairs (camera pixel, projector pixel), both (N, 2) float64 in (col, row).

        ``step`` subsamples the camera grid; ``mask`` (rows, cols) bool restricts it further.
        """
        keep = self.valid if mask is None else (self.valid & np.asarray(mask, bool))
        sub = np.zeros_like(keep)
        sub[::step, ::step] = keep[::step, ::step]
        rr, cc = np.nonzero(sub)
        cam = np.stack([cc, rr], axis=1).astype(float)
        proj = np.stack([self.col_map[rr, cc], self.row_map[rr, cc]], axis=1).astype(float)
        return cam, proj


    def centroids(self, *, min_count: int = 1, mask: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One correspondence per projector pixel: the centre of its camera footprint.

        Where the camera oversamples the projector every projector pixel covers several
        camera pixels; their mean position is a sub-pixel correspondence free of the
        integer codes' quantisation.

        Returns
        -------
        proj_cr : (K, 2) float64 projector pixels (col, row) seen at least ``min_count`` times.
        cam_cr : (K, 2) float64 mean camera position of each.
        counts : (K,) int camera pixels per projector pixel.
        """
        keep = self.valid if mask is None else (self.valid & np.asarray(mask, bool))
        rr, cc = np.nonzero(keep)
        index = self.row_map[rr, cc].astype(np.int64) * self.proj_shape_rc[1] + self.col_map[rr, cc]
        ids, inverse, counts = np.unique(index, return_inverse=True, return_counts=True)
        mean_c = np.bincount(inverse, weights=cc, minlength=len(ids)) / counts
        mean_r = np.bincount(inverse, weights=rr, minlength=len(ids)) / counts
        good = counts >= min_count
        proj = np.stack([ids % self.proj_shape_rc[1], ids // self.proj_shape_rc[1]], axis=1).astype(float)
        return proj[good], np.stack([mean_c, mean_r], axis=1)[good], counts[good]


def _as_stack(captures, name: str) -> np.ndarray:
    stack = np.asarray(captures) if not isinstance(captures, (list, tuple)) else np.stack(captures)
    if stack.ndim == 4 and stack.shape[-1] == 3:
        raise SacError(f"{name}: Gray-code captures must be grey (n, rows, cols), got colour {stack.shape}")
    if stack.ndim != 3 or stack.dtype not in (np.uint8, np.uint16):
        raise SacError(f"{name}: expected captures of shape (n, rows, cols) and dtype uint8 or "
                       f"uint16, got {stack.shape} {stack.dtype}")
    return stack


def gray_to_binary(bits) -> np.ndarray:
    """Integer codes from Gray-code bit planes.

    Parameters
    ----------
    bits : iterable of (rows, cols) bool bit planes, most significant first.

    Returns
    -------
    (rows, cols) int32: binary value, by the running XOR of the Gray bits.
    """
    value = binary = None
    for plane in bits:
        plane = np.asarray(plane, bool)
        if value is None:
            value = np.zeros(plane.shape, np.int32)
            binary = np.zeros(plane.shape, bool)
        np.logical_xor(binary, plane, out=binary)
        value <<= 1
        value |= binary
    if value is None:
        raise SacError("gray_to_binary: no bit planes given")
    return value


def _decode_axis(stack: np.ndarray, first: int, bits: int, min_contrast: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Binary value, contrast validity (every |pos - neg| >= ``min_contrast``) and the
    weakest bit's |pos - neg| of ``bits`` pattern/inverse pairs from ``first``."""
    good = np.ones(stack.shape[1:], bool)
    weakest = np.full(stack.shape[1:], np.iinfo(stack.dtype).max, stack.dtype)

    def planes():
        nonlocal good
        for k in range(bits):
            pos = stack[first + 2 * k]
            neg = stack[first + 2 * k + 1]
            # |pos - neg| without widening the frame to a signed type
            diff = np.maximum(pos, neg) - np.minimum(pos, neg)
            good &= diff >= min_contrast
            np.minimum(weakest, diff, out=weakest)
            yield pos > neg

    value = gray_to_binary(planes())
    return value, good, weakest


def _stack_noise(stack: np.ndarray, n_col: int, white, black) -> CaptureNoise:
    """The captures' noise from the coarsest column and row patterns (independent stripes),
    each pixel's off and on levels from the black and white frames (else the patterns')."""
    pos = stack[0:2 * n_col:2] if white is None else None
    lo = np.asarray(black) if black is not None else np.minimum(pos.min(axis=0), stack[1])
    hi = np.asarray(white) if white is not None else np.maximum(pos.max(axis=0), stack[1])
    try:
        return capture_noise(stack[0], stack[2 * n_col], lo=lo, hi=hi)
    except SacError:  # too few lit pixels to measure: quantisation noise, the least there is
        return CaptureNoise(MIN_READ_VAR, 0.0)


def decode_gray_code(captures, *, proj_shape_rc: tuple[int, int], min_contrast: int = 5,
                     white=None, black=None, min_lit: int = 40, name: str = "camera",
                     drop_bits: int = 0, noise: CaptureNoise | None = None,
                     min_confidence: float | None = None) -> GrayCodeMap:
    """Decode a whole captured Gray-code stack at once.

    Parameters
    ----------
    captures : (n, rows, cols) uint8 or uint16, the camera images of
        :func:`gray_code_patterns` in order; ``n`` is ``pattern_count`` (white and black
        frames, if present after the patterns, are used as ``white``/``black``).
    proj_shape_rc : (rows, cols) of the projector frame the code covered.
    min_contrast : a bit is trusted only where |pattern - inverse| >= this (OpenCV's
        ``whiteThreshold``, default 5), in capture units.
    white, black : optional (rows, cols) captures of the white and black frames; pixels with
        ``white - black < min_lit`` (OpenCV's ``blackThreshold``) are shadowed and invalid.
    name : the device, for error messages.
    drop_bits : leave out the finest bits (the first to wash out when the projector is
        defocused): the coordinates are then the centres of blocks of ``2**drop_bits`` px,
        all a phase-shift refinement needs (``engine.calib.phaseshift``).
    noise : the captures' noise (default: measured on them, ``engine.calib.gray_noise``).
    min_confidence : when given, the noise-aware rule replaces the fixed ones: every bit's
        |pattern - inverse| and the white - black difference must stand this many standard
        deviations of a capture difference above zero.

    Returns
    -------
    GrayCodeMap, with each pixel's confidence (its weakest bit, in noise standard deviations).
    """
    stack = _as_stack(captures, name)
    n_col, n_row = bit_counts(proj_shape_rc)
    needed = 2 * (n_col + n_row)
    if stack.shape[0] == needed + 2 and white is None and black is None:
        white, black = stack[needed], stack[needed + 1]
    if stack.shape[0] not in (needed, needed + 2):
        raise SacError(f"{name}: a {proj_shape_rc[1]}x{proj_shape_rc[0]} projector needs {needed} "
                       f"Gray-code captures (+2 white/black), got {stack.shape[0]}")
    if min_contrast < 1:
        raise SacError(f"min_contrast={min_contrast}: expected at least 1")
    drop = int(drop_bits)
    if not 0 <= drop < min(n_col, n_row):
        raise SacError(f"drop_bits={drop_bits}: expected 0..{min(n_col, n_row) - 1}")
    if noise is None:
        noise = _stack_noise(stack, n_col, white, black)
    cols, good_c, weak_c = _decode_axis(stack, 0, n_col - drop, min_contrast)
    rows, good_r, weak_r = _decode_axis(stack, 2 * n_col, n_row - drop, min_contrast)
    # complementary patterns sum to the pixel's white + black: the noise of each pair's
    # difference is the noise at that mid level (one sigma per pixel, not per bit)
    mid = (stack[0].astype(np.float32) + stack[1]) / 2 if white is None else \
        (np.asarray(white, np.float32) + np.asarray(black, np.float32)) / 2
    confidence = np.minimum(weak_c, weak_r).astype(np.float32) / noise.pair_sigma(mid)
    if min_confidence is not None:  # the noise-aware rule replaces the fixed contrast
        good_c = good_r = confidence >= min_confidence
    if drop:  # the most significant Gray bits are the binary value's: the block, at its centre
        cols = (cols << drop) + (1 << (drop - 1))
        rows = (rows << drop) + (1 << (drop - 1))
    valid = good_c & good_r & (cols < proj_shape_rc[1]) & (rows < proj_shape_rc[0])
    if white is not None or black is not None:
        if white is None or black is None:
            raise SacError(f"{name}: give both the white and the black capture, or neither")
        white = np.asarray(white)
        black = np.asarray(black)
        if white.shape != stack.shape[1:] or black.shape != stack.shape[1:]:
            raise SacError(f"{name}: white/black captures must be {stack.shape[1:]}, got "
                           f"{white.shape} and {black.shape}")
        if min_confidence is None:
            valid &= white.astype(np.int32) - black.astype(np.int32) >= min_lit
        else:
            valid &= (white > black) & (pair_confidence(white, black, noise) >= min_confidence)
    cols[~valid] = -1
    rows[~valid] = -1
    return GrayCodeMap(cols, rows, valid, (int(proj_shape_rc[0]), int(proj_shape_rc[1])),
                       confidence, noise)


def opencv_proj_pixels(captures, pixels_rc: np.ndarray, *, proj_shape_rc: tuple[int, int],
                       min_contrast: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """OpenCV's per-pixel decoder on selected camera pixels (reference for tests and bench).

    Parameters
    ----------
    captures : (n, rows, cols) uint8 Gray-code captures (patterns only are used).
    pixels_rc : (N, 2) int camera pixels (row, col).

    Returns
    -------
    proj_cr : (N, 2) int32 projector (col, row); ok : (N,) bool, OpenCV decoded it.
    """
    stack = _as_stack(captures, "captures")
    if stack.dtype != np.uint8:
        raise SacError("OpenCV's getProjPixel reads 8-bit captures only")
    coder = cv2.structured_light.GrayCodePattern.create(int(proj_shape_rc[1]), int(proj_shape_rc[0]))
    coder.setWhiteThreshold(int(min_contrast))
    images = list(stack[:pattern_count(proj_shape_rc)])
    pixels = np.asarray(pixels_rc, int)
    out = np.full((len(pixels), 2), -1, np.int32)
    ok = np.zeros(len(pixels), bool)
    for i, (r, c) in enumerate(pixels):
        error, proj = coder.getProjPixel(images, int(c), int(r))
        ok[i] = not error
        out[i] = proj
    return out, ok


def decode_gray_threshold(captures, *, threshold: float, name: str = "camera") -> np.ndarray:
    """Decode Gray codes captured without inverse patterns, against a fixed threshold.

    For captures made by other tools (no inverse frames); less robust than
    :func:`decode_gray_code` under uneven albedo.

    Parameters
    ----------
    captures : (bits, rows, cols) grey captures, most significant bit first.
    threshold : capture level above which a bit is 1.

    Returns
    -------
    (rows, cols) int32 codes.
    """
    stack = _as_stack(captures, name)
    return gray_to_binary(plane > threshold for plane in stack)


# Without inverses a pixel is accepted by the probability that its code is misread, derived from
# the measured noise (engine.calib.gray_noise: per bit Phi(-|d| / sigma_d), over the code's
# bits), not by a contrast fitted to some captures: the accepted pixels are the most certain
# ones while their expected share of wrong codes stays within GRAY_ERROR_RATE (issue 20's 1 %).
GRAY_ERROR_RATE = 0.01


def decode_gray_per_pixel(captures, *, noise: CaptureNoise, error_rate: float = GRAY_ERROR_RATE,
                          min_confidence: float | None = None, lo=None, hi=None, planes: int | None = None,
                          name: str = "camera") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Decode Gray codes captured without inverse patterns against each pixel's own threshold.

    The threshold is the pixel's mid level ``(lo + hi) / 2`` (its off and on levels: by
    default its min and max over these planes), so a dim surface decodes as well as a bright
    one. Without an inverse, the inverse a bit would have shown is ``lo + hi - value``: the
    bit's confidence is ``|2 value - (lo + hi)| / sigma_pair`` (``engine.calib.gray_noise``),
    its misread probability ``Phi(-confidence / scale)`` (``confidence_scale``: the mid level's
    own noise included), the code's ``1 - prod (1 - p_b)`` over its bits. The valid pixels are
    the most certain ones while the mean misread probability of those accepted stays within
    ``error_rate`` (``accept_at_error_rate``). With inverse patterns, :func:`decode_gray_code`
    is the better choice.

    Parameters
    ----------
    captures : (bits, rows, cols) grey captures, most significant bit first.
    noise : the captures' noise (:func:`decode_gray_positive` measures it).
    error_rate : expected share of wrong codes among the valid pixels.
    min_confidence : instead of ``error_rate``, accept the pixels whose weakest bit reaches this
        many noise standard deviations (the former rule, for comparisons).
    lo, hi : optional (rows, cols) off and on levels (e.g. over both axes' planes).
    planes : how many planes ``lo`` and ``hi`` were taken over (default ``bits``).

    Returns
    -------
    ((rows, cols) int32 codes, (rows, cols) bool valid, (rows, cols) float32 confidence of the
    weakest bit, (rows, cols) float32 misread probability of the code).
    """
    stack = _as_stack(captures, name)
    lo = stack.min(axis=0) if lo is None else np.asarray(lo)
    hi = stack.max(axis=0) if hi is None else np.asarray(hi)
    twice = lo.astype(np.float32) + hi  # 2 x the mid level, in a type that holds the sum
    sigma = noise.pair_sigma(twice / 2)
    bit_confidence = [np.abs(2 * plane.astype(np.float32) - twice) / sigma for plane in stack]
    confidence = np.minimum.reduce(bit_confidence)
    misread = code_misread_probability(bit_confidence, planes=planes or stack.shape[0])
    codes = gray_to_binary(2 * plane.astype(np.float32) > twice for plane in stack)
    if min_confidence is not None:
        return codes, confidence >= min_confidence, confidence, misread
    return codes, accept_at_error_rate(misread, error_rate)[0], confidence, misread


def decode_gray_positive(col_planes, row_planes, *, error_rate: float = GRAY_ERROR_RATE,
                         min_confidence: float | None = None, name: str = "camera"):
    """Both axes of a Gray code captured without inverses, with the noise measured on them.

    Each pixel's off and on levels are its min and max over both axes' planes; the noise comes
    from the two coarsest planes (independent stripes, ``capture_noise``).

    Returns
    -------
    dict with ``cols`` and ``rows`` (codes, valid, confidence, misread probability:
    :func:`decode_gray_per_pixel`, each axis at ``error_rate``) and ``noise``.
    """
    cols = _as_stack(col_planes, name)
    rows = _as_stack(row_planes, name)
    if cols.shape[1:] != rows.shape[1:]:
        raise SacError(f"{name}: column and row planes differ in size ({cols.shape[1:]} vs {rows.shape[1:]})")
    lo = np.minimum(cols.min(axis=0), rows.min(axis=0))
    hi = np.maximum(cols.max(axis=0), rows.max(axis=0))
    noise = capture_noise(cols[0], rows[0], lo=lo, hi=hi)
    rule = dict(noise=noise, error_rate=error_rate, min_confidence=min_confidence, lo=lo, hi=hi,
                planes=len(cols) + len(rows), name=name)
    return {"noise": noise, "cols": decode_gray_per_pixel(cols, **rule),
            "rows": decode_gray_per_pixel(rows, **rule)}
