"""What a calibration station's captures show, for the operator to accept or retake.

At a real bench the screen may be tilted, the board half out of view or the exposure wrong;
the fits would fail minutes later, or worse, succeed on too few points. So after the captures
at each station the procedure summarises what it detected there (the mirror regions found,
the fraction of each region where the Gray code decoded, the checker corners found in each
view it looked at) and asks ``devices_at.review(detections)`` whether to go on or to take the
station again (``engine.calib.procedure.at_station``). ``sac calibrate`` prints
:meth:`StationDetections.lines` on the terminal, the lab's wizard shows :func:`overlay`
beside them. Thresholds below which a line says ``PROBLEM:`` are module constants. The
Gray code is shown on projector P0 only, whose light covers part of each view, less as the
screen moves off the focal plane: on the simulated demo bench the regions decode 52-97 % at
the focal plane, 34-98 % at 40 mm and down to 13 % at 80 mm, and the fits are good to 0.3
reference px all the same; a screen out of place or unlit decodes next to nothing. Every
searched view shows well over ``MIN_CORNERS`` corners. The radiometry stations (the exposure
bracket of the board, the projector ramp on the screen) are summarised by each region's median
level and clipped share.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import partial

import cv2
import numpy as np

from engine.calib.board import board_from_views
from engine.calib.regions import find_regions
from engine.calib.shots import flat_frame, shoot
from engine.errors import SacError

MIN_DECODED = 0.05  # fraction of a camera region where P0's Gray code must decode
MIN_CORNERS = 36  # checker corners a searched view needs (engine.calib.board.board_lattice)
MAX_CLIPPED = 0.01  # fraction of a region's pixels at the white level (radiometry stations)
MIN_LEVEL = 0.02  # a region's median code, as a share of the white level, below which it is dark


@dataclass(frozen=True)
class StationDetections:
    """The detections in one station's captures.

    Attributes
    ----------
    surface, depth_mm : the station ("screen" or "board", mm in front of the vergence point).
    image : (rows, cols) the capture they were found in (the flood, or the floodlit board).
    expected_regions : the rig's number of mirrors.
    regions : camera regions ``(row0, col0, rows, cols)`` found (or known from the first station).
    decoded : fraction of each region where the Gray code decoded (screen stations), or None.
    decoded_mask : (rows, cols) bool, where it decoded (shown tinted), or None.
    levels : ``(median share of white, clipped fraction)`` per region (the radiometry
        stations: the bracket's middle exposure, the ramp's top level), or None.
    corners : ``{region index: (N, 2) corner points (col, row)}`` for the views the board was
        searched in (board stations), or None.
    error : the step that failed at this station (the procedure cannot go on), or None.
    """

    surface: str
    depth_mm: float
    image: np.ndarray
    expected_regions: int
    regions: tuple = ()
    decoded: tuple | None = None
    corners: dict | None = None
    error: str | None = None
    decoded_mask: np.ndarray | None = None
    levels: tuple | None = None
    problems: tuple = field(init=False)

    def __post_init__(self):
        problems = []
        if len(self.regions) != self.expected_regions:
            problems.append(f"{len(self.regions)} of {self.expected_regions} mirror regions found")
        for k, fraction in enumerate(self.decoded or ()):
            if fraction < MIN_DECODED:
                problems.append(f"C{k}: Gray code decoded in {100 * fraction:.0f} % of the region "
                                f"(< {100 * MIN_DECODED:.0f} %)")
        for k, points in sorted((self.corners or {}).items()):
            if len(points) < MIN_CORNERS:
                problems.append(f"C{k}: {len(points)} checker corners (< {MIN_CORNERS})")
        for k, (share, clipped) in enumerate(self.levels or ()):
            if clipped > MAX_CLIPPED:
                problems.append(f"C{k}: {100 * clipped:.0f} % of the pixels at the white level "
                                "(lower the exposure)")
            elif share < MIN_LEVEL:
                problems.append(f"C{k}: dark, median {100 * share:.1f} % of white")
        if self.error and self.error not in problems:
            problems.append(self.error)
        object.__setattr__(self, "problems", tuple(problems))

    @property
    def station(self) -> str:
        what = "diffuse screen" if self.surface == "screen" else "checker board"
        return f"{what} at {self.depth_mm:g} mm"

    def lines(self) -> list[str]:
        """The summary as text: one line per kind of detection, then a PROBLEM line each."""
        out = [f"{self.station}: {len(self.regions)} of {self.expected_regions} mirror regions found"]
        if self.decoded is not None:
            out.append("Gray code decoded per region: " + ", ".join(
                f"C{k} {100 * f:.0f}%" for k, f in enumerate(self.decoded)))
        if self.corners is not None:
            out.append("checker corners per searched view: " + ", ".join(
                f"C{k} {len(p)}" for k, p in sorted(self.corners.items())))
        if self.levels is not None:
            out.append("median level per region (of white): " + ", ".join(
                f"C{k} {100 * share:.0f}%" for k, (share, _) in enumerate(self.levels)))
        return out + [f"PROBLEM: {p}" for p in self.problems]


def decoded_in(valid: np.ndarray, regions) -> dict:
    """``decoded`` (the fraction of each region ``(row0, col0, rows, cols)`` where ``valid``
    (rows, cols) holds) and ``decoded_mask``: the keywords of :class:`StationDetections`."""
    valid = np.asarray(valid, bool)
    return {"decoded": tuple(float(valid[r0:r0 + h, c0:c0 + w].mean()) for r0, c0, h, w in regions),
            "decoded_mask": valid}


def levels_in(image: np.ndarray, regions, *, white_level: int) -> dict:
    """``levels`` of :class:`StationDetections`: each region's median code as a share of
    ``white_level`` and the fraction of its pixels at or above it."""
    image = np.asarray(image)
    crops = [image[r0:r0 + h, c0:c0 + w] for r0, c0, h, w in regions]
    return {"levels": tuple((float(np.median(c)) / white_level, float(np.mean(c >= white_level)))
                            for c in crops)}


def overlay(detections: StationDetections, *, max_side_px: int = 720) -> np.ndarray:
    """(rows, cols, 3) uint8 RGB: the capture (auto levels) with the regions outlined (green,
    red where a problem was found), each labelled with its decoded fraction or corner count,
    and the corners found marked; scaled so that its longer side is at most ``max_side_px``."""
    image = np.asarray(detections.image, np.float32)
    lo, hi = np.percentile(image, (0.5, 99.5))
    grey = np.clip((image - lo) / max(float(hi - lo), 1e-6) * 255.0, 0, 255).astype(np.uint8)
    scale = min(1.0, max_side_px / max(grey.shape))
    if scale < 1.0:
        grey = cv2.resize(grey, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    rgb = np.ascontiguousarray(np.repeat(grey[..., None], 3, axis=2))
    if detections.decoded_mask is not None:  # decoded pixels tinted blue
        mask = cv2.resize(detections.decoded_mask.astype(np.uint8), rgb.shape[1::-1],
                          interpolation=cv2.INTER_NEAREST).astype(bool)
        rgb[mask] = (rgb[mask] * [0.55, 0.7, 1.0]).astype(np.uint8)
    for points in (detections.corners or {}).values():
        for c, r in np.asarray(points, float).reshape(-1, 2) * scale:
            cv2.circle(rgb, (int(round(c)), int(round(r))), 1, (255, 200, 0), -1)
    bad = {int(m.group(1)) for m in (re.match(r"C(\d+)\b", p) for p in detections.problems) if m}
    for k, (r0, c0, h, w) in enumerate(detections.regions):
        colour = (230, 40, 40) if k in bad else (40, 220, 60)
        p0 = (int(round(c0 * scale)), int(round(r0 * scale)))
        p1 = (int(round((c0 + w) * scale)) - 1, int(round((r0 + h) * scale)) - 1)
        cv2.rectangle(rgb, p0, p1, colour, 1)
        label = f"C{k}"
        if detections.decoded is not None and k < len(detections.decoded):
            label += f" {100 * detections.decoded[k]:.0f}%"
        if detections.corners is not None and k in detections.corners:
            label += f" {len(detections.corners[k])}"
        (tw, th), _ = cv2.getTextSize(label, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
        cv2.rectangle(rgb, (p0[0] + 1, p0[1] + 1), (p0[0] + tw + 5, p0[1] + th + 6), (0, 0, 0), -1)
        cv2.putText(rgb, label, (p0[0] + 3, p0[1] + th + 3), cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour,
                    1, cv2.LINE_AA)
    return rgb


def at_station(devices_at, surface: str, depth_mm: float, take):
    """Run ``take(projector, camera) -> (result, StationDetections)`` at a station.

    With an operator (``devices_at.review(detections) -> bool``, True to accept; ``sac
    calibrate`` and the lab's wizard give one on real devices) the station is taken again
    until accepted, each retake's captures replacing the last. A step that failed at the
    station raises once accepted (at once without an operator): the fits cannot go on.
    """
    review = getattr(devices_at, "review", None)
    while True:
        projector, camera = devices_at(surface, depth_mm)
        result, seen = take(projector, camera)
        if review is None or review(seen):
            break
    if seen.error:
        raise SacError(seen.error)
    return result


def regions_anyway(flood, black, card_c) -> tuple:
    """The lit regions however many there are (to show the operator what was found)."""
    try:
        return tuple(find_regions(flood, black, exclude_rc=[card_c], name="camera"))
    except SacError:
        return ()


def board_station(projector, camera, *, pf, ids, depth_mm, regions, cam_from_prov, square_mm, name):
    """The floodlit board at a station: ``board_from_prov`` and its figures, and what was seen."""
    view = shoot(projector, camera, flat_frame(pf, pf.max_value), ids)[0, 0]
    corners = {}
    seen = partial(StationDetections, "board", depth_mm, view, len(regions), tuple(regions))
    try:
        fit = board_from_views(view, regions, cam_from_prov, square_mm=square_mm, name=name, seen=corners)
    except SacError as exc:
        return None, seen(corners=corners, error=str(exc))
    return fit, seen(corners=corners)
