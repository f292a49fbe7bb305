"""The camera sensor: electrons -> digital numbers.

Model (each step switchable through ``SensorOptions``): expected photo-electrons ``e`` are
clipped at the full well; photon shot noise has variance equal to the mean in electrons
(drawn as Gaussian with that variance above 20 e-, Poisson below, for speed); read noise is
Gaussian in electrons; the signal is normalised by the full well, passed through the response
curve (linear, gamma, or a supplied curve), scaled to the ADC range above the black level,
rounded and clipped to ``bit_depth`` bits. Deterministic for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.rigs.schema import CameraSpec

GAUSSIAN_SHOT_NOISE_ABOVE_E = 20.0


@dataclass(frozen=True)
class SensorOptions:
    shot_noise: bool = True
    read_noise: bool = True
    quantize: bool = True


def max_dn(spec: CameraSpec) -> int:
    return (1 << spec.bit_depth) - 1


def response_curve(spec: CameraSpec, normalised: np.ndarray, curve: np.ndarray | None = None) -> np.ndarray:
    """Apply the camera response to signal normalised to [0, 1] of the full well."""
    x = np.clip(normalised, 0.0, 1.0)
    if curve is not None:
        grid = np.linspace(0.0, 1.0, len(curve))
        return np.interp(x, grid, curve).astype(np.float32)
    if spec.response == "gamma":
        return np.power(x, 1.0 / spec.response_gamma, dtype=np.float32)
    return x


def electrons_to_dn(electrons: np.ndarray, spec: CameraSpec, rng: np.random.Generator,
                    *, options: SensorOptions = SensorOptions(), curve: np.ndarray | None = None) -> np.ndarray:
    """Digital numbers from expected electrons: uint16, or float32 when ``quantize`` is off."""
    # Every frame of every simulated run passes here (a 1152x1152 frame is 1.3 Mpx): the
    # arithmetic works in place on one float32 buffer, in the order a plain expression would.
    e = np.maximum(electrons.astype(np.float32, copy=False), 0.0)
    shot = options.shot_noise and spec.shot_noise
    read = spec.read_noise_e if options.read_noise else 0.0
    if shot or read > 0:
        # One Gaussian draw carries both noises where the shot noise is Gaussian enough.
        normal = rng.standard_normal(e.shape, dtype=np.float32)
        noisy = (e + np.float32(read * read)) if shot else np.full_like(e, read * read)
        np.sqrt(noisy, out=noisy)
        noisy *= normal
        noisy += e
        if shot:
            small = (e > 0) & (e < GAUSSIAN_SHOT_NOISE_ABOVE_E)
            if small.any():
                noisy[small] = rng.poisson(e[small]).astype(np.float32) + read * normal[small]
            np.multiply(normal, np.float32(read), out=noisy, where=e == 0)  # read noise only
        e = noisy
    # A full well reads as the white level whatever the read noise did (ADC saturation).
    np.minimum(e, spec.full_well_e, out=e)
    if spec.response == "linear" and curve is None:
        # Read noise may take a dark pixel below the black level; the offset keeps it.
        e /= np.float32(spec.full_well_e)
        signal = e
    else:
        signal = response_curve(spec, e / spec.full_well_e, curve)
    top = max_dn(spec)
    if signal.dtype == np.float32:  # this function's own buffer: scaled in place
        dn = np.multiply(signal, np.float32(top - spec.black_level_dn), out=signal)
    else:
        dn = signal * (top - spec.black_level_dn)
    dn += np.asarray(spec.black_level_dn, dn.dtype)
    if not options.quantize:
        return np.clip(dn, 0, top).astype(np.float32)  # an ideal, continuous ADC
    # clipping to the integers 0 and top before rounding gives what rounding first did; the
    # rounding writes the uint16 codes directly (one pass less over the frame)
    np.clip(dn, 0, top, out=dn)
    return np.rint(dn, out=np.empty(dn.shape, np.uint16), casting="unsafe")


def dn_to_electrons(dn: np.ndarray, spec: CameraSpec) -> np.ndarray:
    """Inverse of the linear response (for tests and for the linear simulated camera)."""
    top = max_dn(spec)
    return (dn.astype(np.float32) - spec.black_level_dn) / (top - spec.black_level_dn) * spec.full_well_e


def bayer_mosaic(colour: np.ndarray) -> np.ndarray:
    """RGGB mosaic (rows, cols) of a colour image (rows, cols, 3)."""
    out = np.empty(colour.shape[:2], colour.dtype)
    out[0::2, 0::2] = colour[0::2, 0::2, 0]
    out[0::2, 1::2] = colour[0::2, 1::2, 1]
    out[1::2, 0::2] = colour[1::2, 0::2, 1]
    out[1::2, 1::2] = colour[1::2, 1::2, 2]
    return out
