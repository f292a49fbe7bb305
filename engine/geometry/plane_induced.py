"""Exact plane-induced maps on the reference plane: where a device sees a focal plane.

Coordinates are reference pixels: ``(col, row)`` on the reference plane and the height above it
(towards the devices) in reference pixels too (``height_mm / ref_px_mm``). A device is a centre
``(col, row, height)``; the reference viewpoint ``C_ref`` is the mean of the projectors' centres.

A focal plane (depth in front of the reference plane, optionally tilted) is parametrised by the
reference pixel ``x`` through which ``C_ref`` sees each of its points. Device ``k`` sees that
point where it sees the reference plane's pixel ``H_k x``; ``H_k`` is a homography (two central
projections between planes), so a device's homography at the plane is ``frame_from_ref @ H_k``.

Special cases: when every centre has the same height and the plane is parallel to the reference
plane, ``H_k`` is the translation ``-mu (c_k - c_ref)`` of plane + parallax; when heights differ
it is a homology toward the device's epipole (the foot of the line ``C_ref C_k`` on the reference
plane) with its own scale; a tilted plane adds a perspective part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from engine.errors import SacError


#: A focal plane's tilt must stay inside +-MAX_TILT_DEG (at 90 degrees it would contain the
#: viewing direction; well before that no rig focuses it over its reference grid).
MAX_TILT_DEG = 80.0


@dataclass(frozen=True)
class FocalPlane:
    """A focal plane ``depth_mm`` in front of the reference plane at ``pivot_cr``, tilted.

    The one carrier of a focal plane: the GUI's controls, the plan (``Plan.focal_plane``), the
    products, sessions, live mode and the sweep pass this, and ``Calibration.at_plane`` turns it
    into the devices' homographies.

    ``tilt_rows_deg`` turns it about the reference grid's horizontal axis (its depth grows down
    the rows by ``tan(tilt_rows_deg)`` mm per mm), ``tilt_cols_deg`` about the vertical axis (its
    depth grows along the columns). ``pivot_cr`` (col, row) is where the tilt leaves the depth
    unchanged; None means the centre of the reference grid. A non-finite value or a tilt
    outside +-``MAX_TILT_DEG`` is refused when the plane is made (``SacError`` naming the field).
    """

    depth_mm: float = 0.0
    tilt_rows_deg: float = 0.0
    tilt_cols_deg: float = 0.0
    pivot_cr: tuple[float, float] | None = None

    def __post_init__(self):
        check_focal_values(self.depth_mm, self.tilt_rows_deg, self.tilt_cols_deg)
        for name in ("depth_mm", "tilt_rows_deg", "tilt_cols_deg"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def tilted(self) -> bool:
        return bool(self.tilt_rows_deg or self.tilt_cols_deg)

    def at_depth(self, depth_mm: float) -> "FocalPlane":
        """The same tilt (and pivot) at another depth (a sweep's planes)."""
        return replace(self, depth_mm=depth_mm)

    def to_dict(self) -> dict:
        """``{"depth_mm", "tilt_rows_deg", "tilt_cols_deg"}`` (JSON; the pivot is the grid's)."""
        return {"depth_mm": self.depth_mm, "tilt_rows_deg": self.tilt_rows_deg,
                "tilt_cols_deg": self.tilt_cols_deg}

    def describe(self) -> str:
        """``"12 mm"`` or ``"12 mm tilted 8,0 deg"``: what status lines show."""
        tilt = f" tilted {self.tilt_rows_deg:g},{self.tilt_cols_deg:g} deg" if self.tilted else ""
        return f"{self.depth_mm:g} mm{tilt}"

    def plane_px(self, *, ref_px_mm: float, ref_shape_rc) -> tuple[np.ndarray, float]:
        """``(n, e)``: the plane is ``n . X = e`` for X = (col, row, height) in reference px."""
        rows, cols = ref_shape_rc
        pc, pr = ((cols - 1) / 2.0, (rows - 1) / 2.0) if self.pivot_cr is None else self.pivot_cr
        tc, tr = np.tan(np.deg2rad(self.tilt_cols_deg)), np.tan(np.deg2rad(self.tilt_rows_deg))
        # height = d + tc (col - pc) + tr (row - pr)
        n = np.array([-tc, -tr, 1.0])
        return n, float(self.depth_mm / ref_px_mm - tc * pc - tr * pr)


def check_focal_values(depth_mm, tilt_rows_deg, tilt_cols_deg, *, names=None) -> None:
    """``SacError`` naming the field (or ``names``: the options a user typed) unless the depth
    and the tilts are finite numbers and each tilt lies within +-``MAX_TILT_DEG``."""
    names = names or ("depth_mm", "tilt_rows_deg", "tilt_cols_deg")
    for name, value in zip(names, (depth_mm, tilt_rows_deg, tilt_cols_deg)):
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise SacError(f"{name}={value!r} must be a number") from None
        if not math.isfinite(value):
            raise SacError(f"{name}={value} must be a finite number")
    for name, value in zip(names[1:], (tilt_rows_deg, tilt_cols_deg)):
        if abs(float(value)) >= MAX_TILT_DEG:
            raise SacError(f"{name}={float(value):g}: a focal plane's tilt must lie within "
                           f"+-{MAX_TILT_DEG:g} degrees")


def ref_from_plane_view(center_k, center_ref, plane_n, plane_e) -> np.ndarray:
    """(3, 3) homography: reference pixel ``x`` as ``C_ref`` sees the plane -> the reference
    pixel at which device ``k`` (centre ``center_k``) sees the same plane point.

    Parameters
    ----------
    center_k, center_ref : (3,) (col, row, height) in reference pixels, heights > 0.
    plane_n, plane_e : the focal plane ``n . X = e`` (see :meth:`FocalPlane.plane_px`).
    """
    C = np.asarray(center_ref, float)
    Ck = np.asarray(center_k, float)
    n = np.asarray(plane_n, float)
    a = float(plane_e - n @ C)
    # Back-projection from C_ref: X = C + t (q - C) with q = (x, y, 0), t = a / (n . (q - C)).
    # Homogeneously X ~ (b - a) C + a q with b = n . (q - C) = beta . (x, y, 1).
    beta = np.array([n[0], n[1], -float(n @ C)])
    M = np.zeros((4, 3))
    M[:3] = np.outer(C, beta - np.array([0.0, 0.0, a]))
    M[0, 0] += a
    M[1, 1] += a
    M[3] = beta
    # Central projection from C_k onto height 0: x = (Ckz X - Ckx Z) / (Ckz - Z), same for y.
    P = np.array([[Ck[2], 0.0, -Ck[0], 0.0], [0.0, Ck[2], -Ck[1], 0.0], [0.0, 0.0, -1.0, Ck[2]]])
    H = P @ M
    return H / H[2, 2]


def check_plane_in_front(centers_px: np.ndarray, center_ref, plane_n, plane_e, *, ref_shape_rc,
                         names) -> None:
    """SacError unless every device and the reference viewpoint lie strictly in front of the
    plane (on the side away from the reference plane) over the whole reference grid."""
    n = np.asarray(plane_n, float)
    C = np.asarray(center_ref, float)
    rows, cols = ref_shape_rc
    corners = np.array([[0, 0, 0], [cols - 1, 0, 0], [0, rows - 1, 0], [cols - 1, rows - 1, 0]], float)
    # where C_ref's rays through the corners meet the plane: t > 0 in front of C_ref
    # (t > 1 is behind the reference plane, which a sweep may reach)
    t = (plane_e - n @ C) / ((corners - C) @ n)
    if not np.all(t > 0) or not n @ C > plane_e:
        raise SacError("the focal plane (depth and tilt) reaches the devices or passes behind "
                       "the reference plane's viewpoint somewhere over the reference grid; "
                       "use a smaller depth or tilt")
    for name, Ck in zip(names, np.asarray(centers_px, float)):
        if not n @ Ck > plane_e:
            raise SacError(f"the focal plane (depth and tilt) lies at or behind device {name!r}; "
                           "use a smaller depth or tilt")


# [rows, cols] degrees, next to "depth_mm" in the pattern parameters of plans written before the
# focal plane was the plan's own field (``engine.base.plan.Plan.focal_plane``)
TILT_KEY = "tilt_deg"


def pop_focal_plane(params: dict, *, what: str = "plan") -> FocalPlane:
    """Remove the focal plane from the pattern parameters of an older plan (``Plan.from_dict``
    reads those: ``depth_mm`` and ``tilt_deg`` [rows, cols]) and return it."""
    depth = params.pop("depth_mm", 0.0)
    tilt = params.pop(TILT_KEY, (0.0, 0.0))
    try:
        depth = float(depth)
        rows, cols = (float(v) for v in tilt)
    except (TypeError, ValueError):
        raise SacError(f"{what}: depth_mm {depth!r} / {TILT_KEY} {tilt!r} must be a number and "
                       "two numbers (degrees)") from None
    if not all(np.isfinite(v) for v in (depth, rows, cols)):
        raise SacError(f"{what}: the focal plane's depth and tilt must be finite")
    return FocalPlane(depth, rows, cols)


def parse_tilt(text: str | None) -> tuple[float, float]:
    """``"ROWS,COLS"`` degrees -> (tilt_rows_deg, tilt_cols_deg), each within +-MAX_TILT_DEG."""
    if not text:
        return 0.0, 0.0
    parts = str(text).split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise SacError(f"--tilt must be ROWS,COLS in degrees (e.g. --tilt 5,0), got {text!r}")
    if max(abs(v) for v in values) >= MAX_TILT_DEG:
        raise SacError(f"--tilt {text}: each tilt must lie within +-{MAX_TILT_DEG:g} degrees")
    return values


def focal_plane_option(depth_mm, tilt_text: str | None, *, depth_option: str = "--depth-mm") -> FocalPlane:
    """The ``FocalPlane`` of a command's depth option and its ``--tilt ROWS,COLS`` (errors name
    the option)."""
    rows, cols = parse_tilt(tilt_text)
    check_focal_values(depth_mm, rows, cols, names=(depth_option, "--tilt", "--tilt"))
    return FocalPlane(float(depth_mm), rows, cols)
