"""Geometric targets: chessboard and ChArUco detection, and ChArUco rendering for display.

All point arrays are (N, 2) float64 pixel coordinates (col, row), pixel centres at integers
(OpenCV's convention). A target that is not found raises ``SacError`` naming the device or
image and how many corners were found.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.errors import SacError

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)


def _grey(image: np.ndarray, name: str) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise SacError(f"{name}: expected a grey (rows, cols) or colour image, got shape {img.shape}")
    if img.dtype == np.uint16:  # detectors want 8 bits; keep the relative levels
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = cv2.normalize(img.astype(np.float32), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return img


def detect_chessboard(image: np.ndarray, *, inner_corners_cr: tuple[int, int] = (9, 6),
                      name: str = "image", refine: bool = True) -> np.ndarray:
    """Inner corners of a chessboard.

    Parameters
    ----------
    image : (rows, cols) or (rows, cols, 3) uint8/uint16.
    inner_corners_cr : (corners per row, corners per column), OpenCV's ``patternSize``.
    name : the device or file, for error messages.

    Returns
    -------
    (N, 2) float64 corners (col, row), N = cols * rows, in OpenCV's order.
    """
    grey = _grey(image, name)
    size = tuple(int(v) for v in inner_corners_cr)
    found, corners = cv2.findChessboardCorners(
        grey, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    n_found = 0 if corners is None else len(corners)
    if not found:
        raise SacError(f"{name}: chessboard {size[0]}x{size[1]} not found "
                       f"({n_found} of {size[0] * size[1]} corners found)")
    corners = np.asarray(corners, np.float32).reshape(-1, 2)  # (N, 2) in OpenCV 5, (N,1,2) in 4
    if refine:
        corners = cv2.cornerSubPix(grey, corners.reshape(-1, 1, 2), (5, 5), (-1, -1),
                                   _SUBPIX).reshape(-1, 2)
    return corners.astype(np.float64)


def chessboard_points_mm(inner_corners_cr: tuple[int, int], *, square_mm: float) -> np.ndarray:
    """Board-plane coordinates (N, 2) mm of the inner corners, in OpenCV's detection order."""
    cols, rows = inner_corners_cr
    return np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(float) * float(square_mm)


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board: ``squares_cr`` (squares across, down), sizes, ArUco dictionary name."""

    squares_cr: tuple[int, int] = (5, 7)
    square_mm: float = 40.0
    marker_mm: float = 20.0
    dictionary: str = "DICT_6X6_250"

    def board(self) -> "cv2.aruco.CharucoBoard":
        try:
            dict_id = getattr(cv2.aruco, self.dictionary)
        except AttributeError:
            raise SacError(f"dictionary={self.dictionary!r} is not an ArUco dictionary "
                           f"(e.g. 'DICT_6X6_250')") from None
        if not 0 < self.marker_mm < self.square_mm:
            raise SacError(f"marker_mm={self.marker_mm} must be positive and smaller than "
                           f"square_mm={self.square_mm}")
        if min(self.squares_cr) < 2:
            raise SacError(f"squares_cr={self.squares_cr}: need at least 2x2 squares")
        return cv2.aruco.CharucoBoard(tuple(int(v) for v in self.squares_cr), float(self.square_mm),
                                      float(self.marker_mm),
                                      cv2.aruco.getPredefinedDictionary(dict_id))

    @property
    def corner_count(self) -> int:
        return (self.squares_cr[0] - 1) * (self.squares_cr[1] - 1)

    def corner_points_mm(self) -> np.ndarray:
        """(corner_count, 2) board-plane coordinates (mm) of every ChArUco corner, by id."""
        return np.asarray(self.board().getChessboardCorners(), float)[:, :2]


@dataclass(frozen=True)
class CharucoDetection:
    """Detected ChArUco corners: ``corners_cr`` (N, 2) float64, ``ids`` (N,) int, ``markers``."""

    corners_cr: np.ndarray
    ids: np.ndarray
    markers: int


def detect_charuco(image: np.ndarray, spec: CharucoSpec = CharucoSpec(), *, min_corners: int = 6,
                   name: str = "image") -> CharucoDetection:
    """Find a ChArUco board's corners (with ids) in an image.

    Raises ``SacError`` naming ``name`` and the number of corners found if fewer than
    ``min_corners`` are (a homography needs at least 4 well-spread points).
    """
    grey = _grey(image, name)
    detector = cv2.aruco.CharucoDetector(spec.board())
    corners, ids, marker_corners, marker_ids = detector.detectBoard(grey)
    n = 0 if ids is None else len(ids)
    markers = 0 if marker_ids is None else len(marker_ids)
    if n < min_corners:
        raise SacError(f"{name}: ChArUco board {spec.squares_cr[0]}x{spec.squares_cr[1]} not found "
                       f"({n} of {spec.corner_count} corners, {markers} markers found; "
                       f"need {min_corners} corners)")
    return CharucoDetection(np.asarray(corners, float).reshape(-1, 2),
                            np.asarray(ids, int).ravel(), markers)


@dataclass(frozen=True)
class RenderedTarget:
    """A target image for display and where its corners are.

    Attributes
    ----------
    image : (rows, cols) uint8.
    corners_cr : (corner_count, 2) float64, exact pixel position of ChArUco corner ``id``
        (row ``id``) in ``image``.
    square_px : side of one square in pixels.
    """

    image: np.ndarray
    corners_cr: np.ndarray
    square_px: int


def render_charuco(shape_rc: tuple[int, int], spec: CharucoSpec = CharucoSpec(), *,
                   margin_px: int = 10) -> RenderedTarget:
    """Render a ChArUco board as large as fits in ``shape_rc``, centred, on white.

    The board is drawn with an integer square size so that the corner positions are exact
    (a corner between pixels sits at a half-integer coordinate).
    """
    rows, cols = (int(v) for v in shape_rc)
    sx, sy = spec.squares_cr
    square_px = int(min((cols - 2 * margin_px) // sx, (rows - 2 * margin_px) // sy))
    if square_px < 8:
        raise SacError(f"shape_rc={shape_rc}: too small for a {sx}x{sy} ChArUco board "
                       f"(squares would be {square_px} px; need at least 8)")
    board = spec.board()
    width, height = sx * square_px, sy * square_px
    tile = board.generateImage((width, height), marginSize=0)
    image = np.full((rows, cols), 255, np.uint8)
    col0, row0 = (cols - width) // 2, (rows - height) // 2
    image[row0:row0 + height, col0:col0 + width] = tile
    corners = spec.corner_points_mm() / spec.square_mm * square_px + np.array([col0, row0]) - 0.5
    return RenderedTarget(image, corners, square_px)


def match_ids(detection: CharucoDetection, reference_cr: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (reference point, detected point) for the detected ids.

    ``reference_cr`` (corner_count, 2) is indexed by id: board mm coordinates
    (``CharucoSpec.corner_points_mm``) or a rendered target's ``corners_cr``.
    """
    ref = np.asarray(reference_cr, float)
    if detection.ids.max(initial=-1) >= len(ref):
        raise SacError(f"detected ChArUco id {detection.ids.max()} outside the reference's "
                       f"{len(ref)} corners: wrong board spec?")
    return ref[detection.ids], detection.corners_cr
