"""A small binary frame-id code shown by the projector and read back in every camera frame.

A stale or mixed frame (the camera exposed while the projector still showed the previous
pattern) is the most common structured-light failure; software timestamps cannot see it
because they miss the projector's processing latency. So the projector stamps a few squares
into a patch of its physical frame 0 that lies outside the mirror regions, the camera sees the
patch in a known rectangle of its frame 0, and the sequencer compares the decoded id with the id
it showed.

Layout: a grid of ``grid_rc`` cells filling ``projector_rc`` row-major: a start marker
``ON ON OFF OFF``, then ``bits + 1`` Manchester pairs (bit, not bit) for the id's bits
(least significant first) and an even-parity bit, then padding pairs ``ON OFF``. Decoding
thresholds every pair against itself and every cell against the marker's own on and off levels,
so it does not depend on exposure or gain. The grid has an even number (at least 4) of columns, so in any
flipped view (a camera seeing the patch through a mirror, or upside down) the first two cells are
a complementary pair and never ``ON ON``: the decoder tries the four flips and keeps the one
whose start marker reads, so no orientation has to be configured.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from engine.errors import SacError

MARKER = (1, 1, 0, 0)
DEFAULT_BITS = 10
# A cell is "on" or "off" only when its level is this close to the marker's on or off level
# (as a fraction of the marker contrast): a cell exposed half on the old frame and half on the
# new one lands in between and makes the code unreadable instead of wrong.
CELL_TOLERANCE = 0.3


def _rect(value, what: str) -> tuple[int, int, int, int]:
    try:
        rect = tuple(int(v) for v in value)
    except (TypeError, ValueError):
        raise SacError(f"frame_id {what} must be [row0, col0, rows, cols], got {value!r}") from None
    if len(rect) != 4 or rect[0] < 0 or rect[1] < 0 or rect[2] < 1 or rect[3] < 1:
        raise SacError(f"frame_id {what} must be [row0, col0, rows, cols] with positive size, "
                       f"got {value!r}")
    return rect


def _overlaps(a, b) -> bool:
    return (a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3]
            and b[1] < a[1] + a[3])


def n_cells(bits: int) -> int:
    """Number of cells the code needs: marker + (bits + parity) Manchester pairs."""
    return len(MARKER) + 2 * (bits + 1)


def choose_grid(shape_rc: tuple[int, int], cells: int) -> tuple[int, int]:
    """(grid rows, grid cols) with an even column count that gives the squarest, largest cells.

    At least 4 columns: with 2, a left-right flipped view would start ``ON ON`` too.
    """
    rows, cols = shape_rc
    best = None
    for gc in range(4, cells + 2, 2):
        gr = -(-cells // gc)
        score = min(rows / gr, cols / gc)
        if best is None or score > best[0]:
            best = (score, (gr, gc))
    return best[1]


@dataclass(frozen=True)
class FrameIdSpec:
    """Where the code is shown and seen.

    Attributes
    ----------
    projector_rc : (row0, col0, rows, cols) in physical projector frame 0.
    camera_rc : (row0, col0, rows, cols) in camera frame 0 where the patch is seen (the
        patch fills it, possibly flipped).
    bits : id bits; ids are taken modulo ``2 ** bits``.
    grid_rc : (rows, cols) of the cell grid, derived from ``projector_rc`` and ``bits``.
    """

    projector_rc: tuple[int, int, int, int]
    camera_rc: tuple[int, int, int, int]
    bits: int = DEFAULT_BITS

    @property
    def grid_rc(self) -> tuple[int, int]:
        return choose_grid(self.projector_rc[2:], n_cells(self.bits))

    @property
    def modulus(self) -> int:
        return 2 ** self.bits

    @staticmethod
    def from_dict(data: dict) -> "FrameIdSpec":
        if "projector_rc" not in data or "camera_rc" not in data:
            raise SacError("frame_id needs 'projector_rc' and 'camera_rc'")
        bits = data.get("bits", DEFAULT_BITS)
        if not isinstance(bits, int) or not 1 <= bits <= 24:
            raise SacError(f"frame_id bits must be an integer in 1..24, got {bits!r}")
        return FrameIdSpec(_rect(data["projector_rc"], "projector_rc"),
                           _rect(data["camera_rc"], "camera_rc"), bits)


def spec_from_calibration(calibration) -> FrameIdSpec | None:
    """The rig's frame-id patch, validated against its frames and mirror regions.

    Returns None when ``calibration.frame_id`` is empty (the rig has no patch).
    Raises ``SacError`` when the patch leaves the frame, overlaps a device region of frame 0,
    or is too small for its cells (at least 2 px each way, projector and camera).
    """
    if not calibration.frame_id:
        return None
    spec = FrameIdSpec.from_dict(calibration.frame_id)
    gr, gc = spec.grid_rc
    for what, rect, fmt, devices in (
            ("projector_rc", spec.projector_rc, calibration.projector_format, calibration.projectors),
            ("camera_rc", spec.camera_rc, calibration.camera_format, calibration.cameras)):
        rows, cols = fmt.shape_rc
        if rect[0] + rect[2] > rows or rect[1] + rect[3] > cols:
            raise SacError(f"frame_id {what} {list(rect)} leaves the {rows}x{cols} frame")
        for dev in devices:
            if dev.physical_index == 0 and _overlaps(rect, dev.region_rc):
                raise SacError(f"frame_id {what} {list(rect)} overlaps the region of device "
                               f"{dev.name!r}; it must lie outside the mirror regions")
        if rect[2] < 2 * gr or rect[3] < 2 * gc:
            raise SacError(f"frame_id {what} {list(rect)} is too small for a {gr}x{gc} cell "
                           f"grid ({spec.bits} bits): it needs at least {2 * gr}x{2 * gc} px")
    return spec


def code_cells(frame_id: int, bits: int) -> np.ndarray:
    """The on/off value of every cell of the code for ``frame_id``, row-major, (cells,) bool."""
    value = int(frame_id) % (2 ** bits)
    data = [(value >> k) & 1 for k in range(bits)]
    data.append(sum(data) & 1)  # even parity over the data bits
    cells = list(MARKER)
    for b in data:
        cells += [b, 1 - b]
    return np.array(cells, bool)


def code_image(frame_id: int, spec: FrameIdSpec) -> np.ndarray:
    """The code as a (grid rows, grid cols) bool array, padded with ON OFF pairs."""
    gr, gc = spec.grid_rc
    cells = code_cells(frame_id, spec.bits)
    grid = np.tile(np.array([True, False]), gr * gc // 2)
    grid[:cells.size] = cells
    return grid.reshape(gr, gc)


@lru_cache(maxsize=16)
def _cell_index(spec: FrameIdSpec) -> np.ndarray:
    """(rows, cols) of the projector patch -> row-major cell number (cached: once per rig)."""
    rows, cols = spec.projector_rc[2:]
    gr, gc = spec.grid_rc
    r = np.minimum(np.arange(rows) * gr // rows, gr - 1)
    c = np.minimum(np.arange(cols) * gc // cols, gc - 1)
    index = r[:, None] * gc + c[None, :]
    index.setflags(write=False)
    return index


def stamp_frame_id(frame: np.ndarray, frame_id: int, spec: FrameIdSpec) -> np.ndarray:
    """Stamp the code for ``frame_id`` into physical projector frame 0 (in place).

    Parameters
    ----------
    frame : (count, rows, cols) or (count, rows, cols, channels), uint8/uint16.
    frame_id : the id; taken modulo ``2 ** spec.bits``.

    Returns
    -------
    The same array, for chaining.
    """
    r0, c0, rows, cols = spec.projector_rc
    if frame.ndim < 3 or r0 + rows > frame.shape[1] or c0 + cols > frame.shape[2]:
        raise SacError(f"frame_id projector_rc {list(spec.projector_rc)} does not fit a projector "
                       f"frame of shape {tuple(frame.shape)}")
    on = np.iinfo(frame.dtype).max if frame.dtype.kind in "ui" else 1.0
    levels = np.where(code_image(frame_id, spec).ravel(), on, 0).astype(frame.dtype)
    patch = levels[_cell_index(spec)]
    view = frame[0, r0:r0 + rows, c0:c0 + cols]
    view[...] = patch.reshape(patch.shape + (1,) * (view.ndim - 2))
    return frame


@lru_cache(maxsize=16)
def _windows(spec: FrameIdSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Row and column bounds (start, stop) of the middle half of every cell in the camera patch."""
    rows, cols = spec.camera_rc[2:]
    gr, gc = spec.grid_rc

    def bounds(length, count):
        edges = np.linspace(0, length, count + 1)
        lo = np.floor(edges[:-1] + 0.25 * np.diff(edges)).astype(int)
        hi = np.maximum(np.ceil(edges[:-1] + 0.75 * np.diff(edges)).astype(int), lo + 1)
        return lo, np.minimum(hi, length)

    return (*bounds(rows, gr), *bounds(cols, gc))


def cell_levels(image: np.ndarray, spec: FrameIdSpec) -> np.ndarray:
    """Mean level of the inner half of every cell as seen by the camera, (grid rows, grid cols).

    ``image`` is camera frame 0: (rows, cols) or (rows, cols, channels), any numeric dtype.
    Only the middle half of each cell is averaged so blur and a slightly misplaced rectangle
    do not mix neighbouring cells. One summed-area table gives every cell's sum at once (this
    runs once per captured frame, inside the acquisition loop).
    """
    r0, c0, rows, cols = spec.camera_rc
    patch = np.asarray(image[r0:r0 + rows, c0:c0 + cols], np.float32)
    if patch.shape[:2] != (rows, cols):
        raise SacError(f"frame_id camera_rc {list(spec.camera_rc)} does not fit a camera frame "
                       f"of shape {tuple(image.shape)}")
    if patch.ndim == 3:
        patch = patch.mean(axis=2)
    table = cv2.integral(np.ascontiguousarray(patch), sdepth=cv2.CV_64F)
    ra, rb, ca, cb = _windows(spec)
    sums = (table[rb][:, cb] - table[ra][:, cb] - table[rb][:, ca] + table[ra][:, ca])
    return (sums / ((rb - ra)[:, None] * (cb - ca)[None, :])).astype(np.float32)


def _decode_cells(cells: np.ndarray, bits: int, min_contrast: float) -> int | None:
    on, off = cells[:2].mean(), cells[2:4].mean()
    contrast = on - off
    if not contrast > min_contrast:
        return None
    level = (cells - off) / contrast
    if np.any((level > CELL_TOLERANCE) & (level < 1 - CELL_TOLERANCE)):
        return None  # an in-between cell: a mixed frame
    marker = level[:4] > 0.5
    if tuple(marker.astype(int)) != MARKER:
        return None
    pairs = level[4:4 + 2 * (bits + 1)].reshape(-1, 2) > 0.5
    if np.any(pairs[:, 0] == pairs[:, 1]):
        return None
    data = pairs[:, 0].astype(int)
    if int(data[:-1].sum()) & 1 != int(data[-1]):
        return None
    return int(sum(int(b) << k for k, b in enumerate(data[:-1])))


def decode_frame_id(image: np.ndarray, spec: FrameIdSpec, *,
                    min_contrast: float | None = None) -> int | None:
    """Read the frame id from camera frame 0, or None when the code is unreadable.

    Parameters
    ----------
    image : (rows, cols) or (rows, cols, channels) camera frame 0.
    min_contrast : the least on-minus-off marker level accepted, in image units; default 0.1 %
        of the dtype's maximum (0.001 for float images). Below it the patch is treated as dark.
        It is only a floor: the threshold itself is the marker's own mid level.

    Returns
    -------
    The id (``0 <= id < 2 ** bits``) or None (no patch lit, mixed or stale-blended cells,
    broken parity, unknown orientation).
    """
    if min_contrast is None:
        dtype = np.asarray(image).dtype
        min_contrast = 0.001 * (np.iinfo(dtype).max if dtype.kind in "ui" else 1.0)
    levels = cell_levels(image, spec)
    for grid in (levels, levels[::-1, :], levels[:, ::-1], levels[::-1, ::-1]):
        value = _decode_cells(grid.ravel(), spec.bits, min_contrast)
        if value is not None:
            return value
    return None


def patch_as_seen(projector_frame: np.ndarray, spec: FrameIdSpec, camera_image: np.ndarray, *,
                  gain: float = 1.0, flip_rows: bool = False, flip_cols: bool = False) -> np.ndarray:
    """Paint the projector's code patch into ``camera_image``'s ``camera_rc`` (in place).

    For simulated cameras and tests: the patch is resized (area averaging) onto the camera
    rectangle, scaled by ``gain`` and optionally flipped, as a camera looking straight at the
    patch would see it. ``camera_image`` is (rows, cols) of any dtype (values are clipped to it).
    """
    r0, c0, rows, cols = spec.projector_rc
    patch = np.asarray(projector_frame[0, r0:r0 + rows, c0:c0 + cols], np.float32)
    if patch.ndim == 3:
        patch = patch.mean(axis=2)
    cr0, cc0, crows, ccols = spec.camera_rc
    seen = cv2.resize(patch, (ccols, crows), interpolation=cv2.INTER_AREA) * float(gain)
    if flip_rows:
        seen = seen[::-1]
    if flip_cols:
        seen = seen[:, ::-1]
    if camera_image.dtype.kind in "ui":
        seen = np.clip(np.rint(seen), 0, np.iinfo(camera_image.dtype).max)
    camera_image[cr0:cr0 + crows, cc0:cc0 + ccols] = seen.astype(camera_image.dtype)
    return camera_image
