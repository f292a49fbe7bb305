"""Linear decoding of camera RAW files (rawpy / LibRaw), as the paper used them.

Linear signal of a sensor site = (value - black level of its colour channel) / (white - black):
no gamma, no auto-brightness, no white balance. ``mode="green"`` keeps only the green sites of
the 2x2 Bayer cell (two per cell, averaged) and gives a half-size image without demosaicing;
``mode="demosaic"`` lets LibRaw interpolate all three channels at full size, in the camera's own
colour space, with the same levels.

Files that are not a flat Bayer mosaic (film scanners, "stack" RAWs such as the Nikon Coolscan
NEF, Foveon, X-Trans) or whose data exceed their declared white level are refused: their levels
cannot be trusted, so a "linear" image of them would be wrong without any sign of it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.storage.images import open_raw

RAW_SUFFIXES = frozenset({
    ".3fr", ".arw", ".cr2", ".cr3", ".crw", ".dcr", ".dng", ".erf", ".iiq", ".kdc", ".mef",
    ".mos", ".mrw", ".nef", ".nrw", ".orf", ".pef", ".raf", ".raw", ".rw2", ".rwl", ".sr2",
    ".srf", ".srw", ".x3f",
})
MODES = ("green", "demosaic")


def is_raw_path(path) -> bool:
    """True when the file name has a camera-RAW suffix (case-insensitive)."""
    return Path(path).suffix.lower() in RAW_SUFFIXES


def decode_raw_linear(path, *, mode: str = "green", clip: bool = False) -> np.ndarray:
    """Decode a Bayer RAW file to a linear float32 image; see ``decode_raw_linear_with_levels``."""
    return decode_raw_linear_with_levels(path, mode=mode, clip=clip)[0]


def decode_raw_linear_with_levels(path, *, mode: str = "green",
                                  clip: bool = False) -> tuple[np.ndarray, dict]:
    """Decode a Bayer RAW file to a linear float32 image with its levels respected.

    Parameters
    ----------
    path : file to read.
    mode : "green" -> (rows // 2, cols // 2) float32, the mean of the two green sites of each
        2x2 cell of the visible mosaic; "demosaic" -> (rows, cols, 3) float32 RGB in the
        camera's raw colour space (LibRaw ``postprocess`` with gamma (1, 1), no auto-brightness,
        unit white balance, no orientation flip, no automatic white-level adjustment).
    clip : clip to [0, 1]. Off by default so that noise around the black level stays unbiased
        (averaging dark pixels would otherwise read too bright); "demosaic" is always >= 0.

    Returns
    -------
    image : float32 array; black maps to 0 and the file's white level to 1.
    levels : {"black_level_per_channel", "white_level", "color_desc", "raw_pattern"}, JSON-ready.

    Raises
    ------
    SacError when the file is missing, unreadable, not a flat Bayer mosaic, or its data exceed
    its white level.
    """
    if mode not in MODES:
        raise SacError(f"mode={mode!r} must be one of {', '.join(MODES)}")
    path = Path(path)
    if not path.is_file():
        raise SacError(f"RAW file {path} does not exist")
    with open_raw(path) as raw:
        mosaic, colours, desc, pattern = _flat_mosaic(raw, path.name)
        white = float(raw.white_level)
        black = np.asarray(raw.black_level_per_channel, np.float32)
        if float(mosaic.max()) > white:
            raise SacError(f"RAW file {path.name}: data reach {int(mosaic.max())} above the "
                           f"declared white level {int(white)}; levels cannot be trusted")
        if mode == "green":
            image = green_half(mosaic, colours, desc, black, white, path.name)
        else:
            image = _demosaic(raw)
        levels = {"black_level_per_channel": [int(b) for b in raw.black_level_per_channel],
                  "white_level": int(white), "color_desc": desc,
                  "raw_pattern": pattern.tolist()}
    if clip:
        np.clip(image, 0.0, 1.0, out=image)
    return image, levels


def _flat_mosaic(raw, name: str) -> tuple[np.ndarray, np.ndarray, str, np.ndarray]:
    """The visible mosaic, colour indices, colour names and 2x2 colour pattern, refusing
    anything but a 2x2 Bayer sensor."""
    import rawpy

    try:
        pattern = raw.raw_pattern
    except NotImplementedError:  # rawpy has no 2-D pattern for this LibRaw 'filters' code
        pattern = None  # (a damaged header gave 'filters: 97': a traceback before)
    if raw.raw_type != rawpy.RawType.Flat or pattern is None:
        raise SacError(f"RAW file {name} is not a Bayer mosaic (raw type "
                       f"{raw.raw_type.name}, no colour pattern); scanner or stacked RAWs "
                       "are not supported, convert it to a 16-bit TIFF")
    try:
        mosaic = raw.raw_image_visible
        colours = raw.raw_colors_visible
    except (RuntimeError, NotImplementedError) as exc:  # LibRaw: "RAW image is not flat"
        raise SacError(f"RAW file {name} is not a flat Bayer mosaic: {exc}") from exc
    desc = raw.color_desc.decode("ascii", "replace")
    pattern = np.asarray(pattern)
    greens = [desc[i] == "G" for i in pattern.ravel()] if pattern.shape == (2, 2) else []
    if sum(greens) != 2:
        raise SacError(f"RAW file {name} has colour pattern {pattern.tolist()} ({desc}); "
                       "expected a 2x2 Bayer cell with two green sites")
    return mosaic, colours, desc, pattern


def green_half(mosaic, colours, desc, black, white, name) -> np.ndarray:
    """(rows // 2, cols // 2) float32: the mean of the two linear green sites of each 2x2 cell.

    ``colours`` gives each site's index into ``desc`` (at least its top-left 2x2 cell);
    ``black`` a level per index; ``white`` the white level. Used for RAW files and for the
    Bayer frames of machine-vision cameras alike.
    """
    rows, cols = (mosaic.shape[0] // 2) * 2, (mosaic.shape[1] // 2) * 2
    if rows == 0 or cols == 0:
        raise SacError(f"RAW file {name} has an empty visible area {mosaic.shape}")
    # The cell phase of the visible area is read from the colour indices themselves, so crop
    # margins of odd size cannot shift the green sites.
    cell = colours[:2, :2]
    sites = [(r, c) for r in range(2) for c in range(2) if desc[cell[r, c]] == "G"]
    out = np.zeros((rows // 2, cols // 2), np.float32)
    for r, c in sites:
        b = black[cell[r, c]]
        site = mosaic[r:rows:2, c:cols:2].astype(np.float32)
        out += (site - b) / (white - b)
    out *= 0.5
    return out


def _demosaic(raw) -> np.ndarray:
    import rawpy

    rgb = raw.postprocess(gamma=(1, 1), no_auto_bright=True, output_bps=16, user_flip=0,
                          output_color=rawpy.ColorSpace.raw, user_wb=[1.0, 1.0, 1.0, 1.0],
                          # LibRaw otherwise lowers the white level to the data maximum.
                          adjust_maximum_thr=0.0)
    return rgb.astype(np.float32) / np.float32(65535.0)


def codes_from_linear(image: np.ndarray, *, white_level: int, dtype: str = "uint16") -> np.ndarray:
    """A linear RAW image (black 0, white 1) as the sensor codes of a camera format: black at
    0 and white at ``white_level``, rounded and clipped to [0, white_level]. Offline calibration
    reads RAW captures this way, so that its thresholds (Gray-code contrast, saturation, the
    black level it measures) are in the same codes as for a TIFF of the same exposure."""
    codes = np.rint(np.asarray(image, np.float64) * float(white_level))
    return np.clip(codes, 0, float(white_level)).astype(dtype)
