"""Radiometric calibration: camera and projector responses, linearisation, pre-distortion.

The estimators (paper eqs. 1 and 2) assume frames linear in light. A camera response is
recovered from an exposure bracket (``cv2.createCalibrateDebevec`` / ``Robertson``) and its
inverse applied to every captured frame; a projector response is measured through a linear
(or linearised) camera from a ramp of projector levels and inverted, so that patterns can be
pre-distorted to be linear in light. RAW frames are already linear after black and white
levels (the device adapters do that): they use :func:`linear_response`.

A :class:`Response` maps device codes to relative linear light: ``codes`` (K,) increasing
and ``linear`` (K, C) with C = 1 (grey, or one curve for all channels) or 3 (BGR, OpenCV's
order). For 8-bit frames with K = 256 the inverse is a table look-up; otherwise (uint16)
it is interpolated.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.calib.monotone import monotone_curve
from engine.errors import SacError


@dataclass(frozen=True)
class Response:
    """Device codes -> relative linear light.

    Attributes
    ----------
    kind : "linear", "gamma", "debevec", "robertson" or "projector-ramp".
    codes : (K,) float64, increasing device codes.
    linear : (K, C) float64, light for each code (non-decreasing down each column).
    max_code : 255 or 65535.
    """

    kind: str
    codes: np.ndarray
    linear: np.ndarray
    max_code: int

    @property
    def channels(self) -> int:
        return int(self.linear.shape[1])

    def to_json(self) -> dict:
        """JSON-ready dict (lists only), for ``Calibration.radiometry``."""
        return {"kind": self.kind, "max_code": int(self.max_code),
                "codes": np.asarray(self.codes, float).tolist(),
                "linear": np.asarray(self.linear, float).tolist()}

    @staticmethod
    def from_json(data: dict) -> "Response":
        try:
            codes = np.asarray(data["codes"], float)
            linear = np.asarray(data["linear"], float)
            resp = Response(str(data["kind"]), codes, linear.reshape(len(codes), -1),
                            int(data["max_code"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise SacError(f"radiometry: malformed response ({exc})") from None
        if codes.ndim != 1 or len(codes) < 2 or np.any(np.diff(codes) <= 0) \
                or not np.all(np.isfinite(resp.linear)):
            raise SacError("radiometry: response 'codes' must increase and 'linear' be finite")
        return resp


def linear_response(*, max_code: int = 255) -> Response:
    """The response of a linear device (RAW after black/white levels): light = code / max."""
    codes = np.array([0.0, float(max_code)])
    return Response("linear", codes, (codes / max_code)[:, None], int(max_code))


def gamma_response(gamma: float, *, max_code: int = 255, knots: int = 256) -> Response:
    """A device whose codes encode light as ``code = max * light ** (1 / gamma)``."""
    if not gamma > 0:
        raise SacError(f"gamma={gamma}: expected a positive exponent")
    codes = np.linspace(0.0, float(max_code), int(knots))
    return Response("gamma", codes, ((codes / max_code) ** float(gamma))[:, None], int(max_code))


def _check_brackets(images: list[np.ndarray], exposure_s, name: str) -> np.ndarray:
    if len(images) < 2:
        raise SacError(f"{name}: an exposure bracket needs at least 2 images, got {len(images)}")
    times = np.asarray(exposure_s, np.float64).ravel()
    if len(times) != len(images):
        raise SacError(f"{name}: {len(images)} images but {len(times)} exposure times")
    if np.any(~np.isfinite(times)) or np.any(times <= 0) or len(np.unique(times)) != len(times):
        raise SacError(f"{name}: exposure_s must be distinct positive times, got {times.tolist()}")
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise SacError(f"{name}: bracket images differ in shape: {sorted(shapes)}")
    # a response is only seen through mid-tones: refuse brackets that have none
    lo, hi = 0.04 * 255, 0.96 * 255
    under = np.array([np.mean(im <= lo) for im in images])
    over = np.array([np.mean(im >= hi) for im in images])
    if np.all(under > 0.95):
        raise SacError(f"{name}: all {len(images)} brackets are under-exposed (over 95% of pixels "
                       f"near black in every image); lengthen the exposures")
    if np.all(over > 0.95):
        raise SacError(f"{name}: all {len(images)} brackets are over-exposed (over 95% of pixels "
                       f"saturated in every image); shorten the exposures")
    if np.all(under + over > 0.95):
        raise SacError(f"{name}: no bracket has mid-tones (every image is over 95% black or "
                       f"saturated); use exposures one stop apart across the scene's range")
    return times.astype(np.float32)


def camera_response_from_brackets(images, exposure_s, *, method: str = "debevec", samples: int = 70,
                                  smoothness: float = 10.0, white_level: int | None = None,
                                  black_level: float | None = None, name: str = "camera") -> Response:
    """Camera response from an exposure bracket of a static scene.

    Parameters
    ----------
    images : sequence of (rows, cols) or (rows, cols, 3) uint8 or uint16 (uint16 is scaled
        to 8 bits for OpenCV's fit by ``white_level``; the curve is stated on the original
        codes and interpolated).
    exposure_s : exposure time of each image, seconds.
    method : "debevec" (``cv2.createCalibrateDebevec``) or "robertson".
    samples, smoothness : Debevec's sample count and lambda.
    white_level : the largest code the sensor gives (e.g. 4095 for 12-bit data in uint16);
        default the dtype's maximum.
    black_level : the code of no light, if the sensor has an offset; the curve is then
        shifted to 0 there (the log-domain fit never reaches zero light, and the estimators
        need it: E1 - f F). Default: the curve as fitted.

    Returns
    -------
    Response with 256 knots, normalised to 1 at the white level, non-decreasing.
    """
    imgs = [np.asarray(im) for im in images]
    dtypes = {im.dtype for im in imgs}
    if dtypes - {np.dtype(np.uint8), np.dtype(np.uint16)} or len(dtypes) != 1:
        raise SacError(f"{name}: bracket images must all be uint8 or all uint16, got {sorted(map(str, dtypes))}")
    sixteen = imgs[0].dtype == np.uint16
    white = float(white_level if white_level is not None else (65535 if sixteen else 255))
    if not 0 <= (black_level or 0.0) < white <= (65535 if sixteen else 255):
        raise SacError(f"{name}: need 0 <= black_level < white_level <= the dtype maximum, got "
                       f"{black_level} and {white_level}")
    if white != 255:
        imgs = [np.clip(np.rint(im.astype(np.float32) * (255.0 / white)), 0, 255).astype(np.uint8)
                for im in imgs]
    grey = imgs[0].ndim == 2
    imgs = [cv2.merge([im, im, im]) if im.ndim == 2 else im for im in imgs]
    times = _check_brackets(imgs, exposure_s, name)
    if method == "debevec":
        calibrator = cv2.createCalibrateDebevec(samples=int(samples), lambda_=float(smoothness))
    elif method == "robertson":
        calibrator = cv2.createCalibrateRobertson()
    else:
        raise SacError(f"method={method!r}: expected 'debevec' or 'robertson'")
    curve = np.asarray(calibrator.process(imgs, times), np.float64).reshape(256, 3)
    for c in range(3):  # codes no pixel ever took come back NaN (Robertson): interpolate
        seen = np.isfinite(curve[:, c]) & (curve[:, c] > 0)
        if seen.sum() < 2:
            raise SacError(f"{name}: the bracket constrains too few codes to recover a response")
        curve[:, c] = np.exp(np.interp(np.arange(256), np.flatnonzero(seen), np.log(curve[seen, c])))
    counts = np.stack([np.bincount(np.concatenate([im[..., c].ravel() for im in imgs]),
                                   minlength=256) for c in range(3)], axis=1).astype(np.float64)
    if grey:
        curve, counts = curve.mean(axis=1, keepdims=True), counts[:, :1]
    curve = _monotone_response(curve, counts, name)
    codes = np.arange(256, dtype=float) * (white / 255.0)
    if black_level is not None:
        at_black = np.array([np.interp(black_level, codes, curve[:, c]) for c in range(curve.shape[1])])
        curve = np.where(codes[:, None] <= black_level, 0.0, curve - at_black)
    if not np.all(curve[-1] > 0):
        raise SacError(f"{name}: the recovered response is flat (no usable variation in the bracket)")
    curve /= curve[-1]
    max_code = 65535 if sixteen else 255
    if white < max_code:  # codes above the white level do not occur: hold the last value
        codes = np.append(codes, float(max_code))
        curve = np.vstack([curve, curve[-1:]])
    return Response(method, codes, curve, max_code)


def _monotone_response(curve: np.ndarray, counts: np.ndarray, name: str) -> np.ndarray:
    """(256, C) strictly increasing smooth response from OpenCV's (256, C) positive curve:
    ``engine.calib.monotone`` on log light, each code weighted by the square root of the
    pixels that show it, plus one (so unseen codes follow their neighbours; the square root
    because OpenCV's solve sees only its 70 samples, not every pixel: a code shown by many
    pixels is better known, but not in proportion). On the memorial bracket this weighting
    gave the best merged-HDR log r of n + 1, sqrt(n) + 1, n + 100 and uniform weights
    (0.9891, 0.9854 for n + 1; bench/bench_crf.py)."""
    out = np.empty_like(curve)
    for c in range(curve.shape[1]):
        fit = monotone_curve(np.log(curve[:, c]), np.sqrt(counts[:, c]) + 1.0)
        if fit is None:
            raise SacError(f"{name}: the recovered response is flat (no usable variation in the bracket)")
        out[:, c] = np.exp(fit)
    return out


def linearise(frames: np.ndarray, response: Response) -> np.ndarray:
    """Frames in relative linear light (float32), through the response's inverse.

    ``frames`` are uint8 or uint16 codes of any shape; with a 3-channel response the last
    axis must be the 3 colour channels (BGR).
    """
    frames = np.asarray(frames)
    if frames.dtype not in (np.uint8, np.uint16):
        raise SacError(f"linearise: frames must be uint8 or uint16 codes, got {frames.dtype}")
    if np.iinfo(frames.dtype).max != response.max_code:
        raise SacError(f"camera frames are {frames.dtype} (codes up to "
                       f"{np.iinfo(frames.dtype).max}) but the calibration's response (field "
                       f"'radiometry.camera') is for codes up to {response.max_code}; calibrate "
                       f"the radiometry with this camera format or drop it")
    C = response.channels
    if C == 3 and (frames.ndim < 1 or frames.shape[-1] != 3):
        raise SacError(f"linearise: a colour response needs (..., 3) frames, got {frames.shape}")
    out = np.empty(frames.shape, np.float32)
    exact = frames.dtype == np.uint8 and len(response.codes) == 256 and \
        np.array_equal(response.codes, np.arange(256.0))
    # A camera frame has far more pixels than there are codes (1.3 Mpx against 4096 or 65536):
    # the curve is interpolated once at every code and the pixels look it up, the same float64
    # interpolation of the same code, so the same values (10 ms a 1152 x 1152 frame -> 2 ms)
    per_code = frames.size > response.max_code + 1
    for c in range(C):
        sel = (Ellipsis, c) if C == 3 else Ellipsis
        curve = response.linear[:, c]
        if exact:
            out[sel] = curve.astype(np.float32)[frames[sel]]
        elif per_code:
            every_code = np.arange(response.max_code + 1, dtype=np.float64)
            out[sel] = np.interp(every_code, response.codes, curve).astype(np.float32)[frames[sel]]
        else:
            out[sel] = np.interp(frames[sel], response.codes, curve).astype(np.float32)
    return out


def projector_ramp_levels(count: int = 17, *, dtype: str = "uint8") -> np.ndarray:
    """(count,) evenly spaced projector codes from 0 to the dtype's maximum."""
    if count < 3:
        raise SacError(f"count={count}: a projector ramp needs at least 3 levels")
    top = np.iinfo(dtype).max
    return np.round(np.linspace(0, top, int(count))).astype(dtype)


def projector_response_from_ramp(levels, light, *, name: str = "projector") -> Response:
    """Projector response from a ramp imaged by a linear (or linearised) camera.

    Parameters
    ----------
    levels : (K,) projector codes shown, increasing (see :func:`projector_ramp_levels`).
    light : (K,) or (K, P) linear camera values for each level (P pixels or regions are
        averaged), e.g. the mean of a linearised frame over the projector's region.

    Returns
    -------
    Response normalised to 0 at the lowest level and 1 at the highest.
    """
    lv = np.asarray(levels, float).ravel()
    y = np.asarray(light, float)
    y = y.reshape(len(lv), -1).mean(axis=1) if y.size != len(lv) else y.ravel()
    if len(lv) < 3 or np.any(np.diff(lv) <= 0):
        raise SacError(f"{name}: ramp levels must be at least 3 increasing codes")
    span = y[-1] - y[0]
    if not span > 1e-6 * max(abs(y[-1]), 1e-12):
        raise SacError(f"{name}: the camera saw no change over the ramp ({y[0]:.4g} -> {y[-1]:.4g}); "
                       f"is the projector lighting the camera's view?")
    norm = (y - y[0]) / span
    if np.any(np.diff(norm) < -0.05):
        raise SacError(f"{name}: the measured ramp is not monotonic (drops by "
                       f"{-np.diff(norm).min():.1%}); check for auto-exposure or flicker")
    norm = np.clip(np.maximum.accumulate(norm), 0.0, 1.0)
    max_code = 65535 if lv[-1] > 255 else 255
    return Response("projector-ramp", lv, norm[:, None], max_code)


def predistort(pattern_light: np.ndarray, response: Response, *, dtype: str = "uint8") -> np.ndarray:
    """Projector codes that produce the requested relative light.

    Parameters
    ----------
    pattern_light : array of target light in [0, 1] (0 = the projector's black, 1 = its
        full white), any shape.
    response : the projector's (single-channel) response.

    Returns
    -------
    codes of ``dtype`` (same shape), the inverse response interpolated.
    """
    if response.channels != 1:
        raise SacError("predistort: expected a single-channel projector response")
    target = np.clip(np.asarray(pattern_light, float), 0.0, 1.0)
    light = response.linear[:, 0]
    # a flat start (light equal over several codes) would make the inverse ambiguous:
    # keep the last code of each plateau so black stays black and ramps start moving
    keep = np.append(np.diff(light) > 0, True)
    codes = np.interp(target, light[keep], response.codes[keep])
    top = np.iinfo(dtype).max
    return np.clip(np.round(codes * (top / response.max_code)), 0, top).astype(dtype)


def _entry(radiometry: dict, key: str, index: int):
    entry = radiometry.get(key)
    if isinstance(entry, list):
        if not 0 <= index < len(entry):
            raise SacError(f"radiometry: no {key} response for physical device {index} "
                           f"({len(entry)} stored)")
        entry = entry[index]
    return entry


def camera_response_of(calibration, index: int = 0) -> Response:
    """The response to linearise physical camera ``index``'s frames with.

    ``calibration.radiometry["camera"]`` is one response dict or a list (one per physical
    camera); without one the camera is taken as linear up to its format's white level.
    """
    entry = _entry(calibration.radiometry, "camera", index)
    if entry is not None:
        return Response.from_json(entry)
    fmt = calibration.camera_format
    top = int(np.iinfo(fmt.dtype).max)
    white = getattr(fmt, "white_level", None) or top
    codes = np.array([0.0, float(white)] + ([float(top)] if white < top else []))
    return Response("linear", codes, np.minimum(codes / white, 1.0)[:, None], top)


def projector_response_of(calibration, index: int = 0) -> Response | None:
    """Physical projector ``index``'s response, or None if it is linear (nothing to undo)."""
    entry = _entry(calibration.radiometry, "projector", index)
    return None if entry is None else Response.from_json(entry)


def camera_linearizer(calibration):
    """``frames -> linear light`` from the calibration's camera response (the first physical
    camera's when it stores one per camera), or None if it has none (frames are used as they
    are: the camera is linear)."""
    entry = calibration.radiometry.get("camera")
    if entry is None:
        return None
    response = Response.from_json(entry[0] if isinstance(entry, list) else entry)
    codes, light = response.codes, response.linear[:, 0].astype(np.float32)

    def linearize(frames: np.ndarray) -> np.ndarray:
        if frames.dtype.kind == "f":  # an ideal (unquantised) sensor: same curve, continuous codes
            return np.interp(frames, codes, light).astype(np.float32)
        return linearise(frames, response)

    return linearize
