"""The calibration structure: what acquisition and reconstruction know about a rig.

Everything downstream of calibration (projector-frame composition, rectification, refocusing,
linearisation) reads only this structure. On the simulated bench it can be filled from the
simulator's true geometry (``engine.sim.truth.calibration_from_truth``) or measured from
images (``engine.calib``); both go through the same type, so nothing takes a shortcut.

Conventions: homographies act on homogeneous pixel coordinates (col, row, 1) and map
reference-plane pixels to *full physical frame* pixels of the device's physical projector or
camera (not region-local ones). ``region_rc = (row0, col0, rows, cols)`` is the part of that
physical frame the virtual device owns.

Plane + parallax: device ``k``'s aperture position ``aperture_ref_px`` (col, row) is the foot
of its centre on the reference plane, in reference pixels, and ``focal_distance_mm`` is the
distance from the aperture plane to the reference plane. A surface ``depth_mm`` in front of the
reference plane (towards the devices) has relative depth ``mu = depth / (Z - depth)`` and is
seen by device ``k`` displaced by ``shift_k = -mu * (c_k - c_ref)`` reference pixels from where
the reference viewpoint ``c_ref`` (the mean of the projectors' positions) sees it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

import numpy as np

from engine.base.frames import FrameFormat
from engine.errors import SacError
from engine.storage.fields import Fields
from engine.storage.limits import MAX_LENGTH_MM, MAX_SIDE_PX, check_image_shape

SCHEMA_VERSION = 1
_CALIBRATION_FIELDS = {"schema", "schema_version", "rig_name", "ref_shape_rc", "ref_px_mm",
                       "focal_distance_mm", "source", "projector_format", "camera_format",
                       "projectors", "cameras", "errors", "radiometry", "frame_id"}
_DEVICE_FIELDS = {"name", "physical_index", "region_rc", "frame_from_ref", "aperture_ref_px",
                  "coaxial_with", "height_mm"}
_DEPTH_CACHE_SIZE = 8  # depths kept per calibration (a sweep revisits few at a time)
_DEPTH_CACHE_LOCK = threading.Lock()  # guards the eviction, not the (per-calibration) caches
# On a symmetric rig devices tie for "nearest" or "farthest" (the demo rig's 4 x 4 mirrors put
# cameras 9 and 10 both 525.3359 px from the aperture centre); their distances differ only in
# the last bits, which depend on the BLAS kernel that did the calibration's arithmetic (OpenBLAS
# Haswell on AMD EPYC picked 9, SkylakeX on AVX-512 Xeons 10). Ties this close go to the first.
TIE_PX = 1e-6


def first_extreme(values, *, largest: bool = False, tie: float = TIE_PX) -> int:
    """Index of the smallest (or ``largest``) of ``values``; values within ``tie`` of it count
    as equal and the lowest index among them wins, so the choice does not depend on rounding."""
    values = np.asarray(values, float)
    if values.ndim != 1 or values.size == 0:
        raise SacError(f"first_extreme needs a non-empty list of values, got shape {values.shape}")
    best = values.max() if largest else values.min()
    return int(np.flatnonzero(np.abs(values - best) <= tie)[0])


@dataclass(frozen=True)
class VirtualDevice:
    """One virtual projector or camera, registered to the reference plane.

    Attributes
    ----------
    name : str
    physical_index : int, which physical device's frame it lives in.
    region_rc : (row0, col0, rows, cols) in that physical frame.
    frame_from_ref : (3, 3) homography, reference pixels -> physical frame pixels.
    aperture_ref_px : (2,) its position on the aperture plane in reference pixels (col, row).
    coaxial_with : for a camera, the index of the projector sharing its centre, else None.
    height_mm : distance of its centre from the reference plane (towards the devices), or None
        for the calibration's ``focal_distance_mm`` (every centre on one aperture plane).
    """

    name: str
    physical_index: int
    region_rc: tuple[int, int, int, int]
    frame_from_ref: np.ndarray
    aperture_ref_px: np.ndarray
    coaxial_with: int | None = None
    height_mm: float | None = None

    @property
    def ref_from_frame(self) -> np.ndarray:
        return np.linalg.inv(self.frame_from_ref)

    def region_from_ref(self) -> np.ndarray:
        """Homography reference pixels -> pixels of this device's region crop."""
        row0, col0 = self.region_rc[:2]
        shift = np.array([[1.0, 0.0, -col0], [0.0, 1.0, -row0], [0.0, 0.0, 1.0]])
        return shift @ self.frame_from_ref


@dataclass(frozen=True)
class Calibration:
    """Geometry (and, when measured, radiometry) of a rig, as the engine uses it.

    Attributes
    ----------
    rig_name : name of the rig this calibration belongs to.
    ref_shape_rc : (rows, cols) of the reference grid.
    ref_px_mm : size of one reference pixel on the focal plane, in mm.
    focal_distance_mm : distance from the aperture plane to the reference plane.
    projectors, cameras : the virtual devices.
    projector_format, camera_format : physical frame formats.
    source : "simulator-truth" or "measured".
    errors : per-device figures from the fit (e.g. reprojection error in reference px).
    radiometry : optional response data (see ``engine.calib.radiometric``), JSON-ready.
    frame_id : where a frame-id code can be shown and seen, outside the mirror regions:
        ``{"projector_rc": [row0, col0, rows, cols], "camera_rc": [...], "bits": int}``
        in physical frame 0 of each; empty when the rig has none.
    """

    rig_name: str
    ref_shape_rc: tuple[int, int]
    ref_px_mm: float
    focal_distance_mm: float
    projectors: tuple[VirtualDevice, ...]
    cameras: tuple[VirtualDevice, ...]
    projector_format: FrameFormat
    camera_format: FrameFormat
    source: str = "measured"
    errors: dict = field(default_factory=dict)
    radiometry: dict = field(default_factory=dict)
    frame_id: dict = field(default_factory=dict)
    # at_plane results by FocalPlane, owned by this (immutable) calibration: a copy made by
    # ``replace`` starts empty, and nothing keyed by id() can outlive it.
    _depth_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def reference_aperture_px(self) -> np.ndarray:
        """c_ref: the mean aperture position of the projectors (col, row)."""
        return np.mean([p.aperture_ref_px for p in self.projectors], axis=0)

    def central_camera(self) -> int:
        """Index of the camera nearest the aperture centre (the single view of figures); of
        cameras equally near (within ``TIE_PX``), the first."""
        centre = self.reference_aperture_px
        return first_extreme([np.hypot(*(np.asarray(c.aperture_ref_px, float) - centre))
                              for c in self.cameras])

    def center_px(self, device: VirtualDevice) -> np.ndarray:
        """(3,) the device's centre (col, row, height) in reference pixels."""
        height = self.focal_distance_mm if device.height_mm is None else device.height_mm
        return np.array([*np.asarray(device.aperture_ref_px, float), height / self.ref_px_mm])

    def relative_depth(self, depth_mm: float) -> float:
        """mu = d / (Z - d) for a plane ``depth_mm`` in front of the reference plane."""
        if depth_mm >= self.focal_distance_mm:
            raise SacError(f"depth_mm={depth_mm} must be less than the focal distance "
                           f"{self.focal_distance_mm:.1f} mm")
        return float(depth_mm) / (self.focal_distance_mm - float(depth_mm))

    def parallax_shift_px(self, device: VirtualDevice, depth_mm: float) -> np.ndarray:
        """Where device sees a plane at ``depth_mm``, relative to the reference viewpoint.

        Returns (2,) shift (d_col, d_row) in reference pixels: ``-mu * (c_k - c_ref)``.
        """
        mu = self.relative_depth(depth_mm)
        return -mu * (np.asarray(device.aperture_ref_px, float) - self.reference_aperture_px)

    def at_depth(self, depth_mm: float) -> "Calibration":
        """``at_plane`` of the untilted plane ``depth_mm`` in front of the reference plane."""
        from engine.geometry.plane_induced import FocalPlane

        return self.at_plane(FocalPlane(depth_mm))

    def at_plane(self, plane) -> "Calibration":
        """The calibration of the focal plane ``plane`` (an
        ``engine.geometry.plane_induced.FocalPlane``: depth in front of the reference plane,
        tilt, pivot), the one way a focal plane becomes the devices' homographies.

        Device k sees that plane's reference pixel x (where the reference viewpoint sees it)
        where it sees the reference plane's pixel ``H_k x``, the exact plane-induced map of
        its centre (``ref_from_plane_view``), so its homography becomes ``frame_from_ref @
        H_k``. With every centre on one aperture plane and no tilt, ``H_k`` is the plane +
        parallax translation ``T(shift_k)``. Composition, rectification and refocusing then
        work on the result unchanged. The result is kept on this calibration (a few planes),
        so callers that refocus every frame get the same object back.
        """
        from engine.geometry.plane_induced import FocalPlane

        if not isinstance(plane, FocalPlane):  # a bare depth would drop the tilt silently
            raise TypeError(f"at_plane takes a FocalPlane, got {type(plane).__name__}")
        if not plane.depth_mm and not plane.tilted:
            return self
        hit = self._depth_cache.get(plane)
        if hit is None:
            hit = self._moved_to(plane)
            with _DEPTH_CACHE_LOCK:  # the GUI's workers refocus the same calibration at once
                if len(self._depth_cache) >= _DEPTH_CACHE_SIZE:
                    self._depth_cache.pop(next(iter(self._depth_cache)), None)
                self._depth_cache[plane] = hit
        return hit

    def _moved_to(self, plane) -> "Calibration":
        from engine.geometry.plane_induced import check_plane_in_front, ref_from_plane_view

        if not plane.tilted:
            self.relative_depth(plane.depth_mm)  # the plain message for a plane at or behind the devices
        n, e = plane.plane_px(ref_px_mm=self.ref_px_mm, ref_shape_rc=self.ref_shape_rc)
        c_ref = np.mean([self.center_px(p) for p in self.projectors], axis=0)
        devices = self.projectors + self.cameras
        check_plane_in_front([self.center_px(d) for d in devices], c_ref, n, e,
                             ref_shape_rc=self.ref_shape_rc, names=[d.name for d in devices])

        def moved(device: VirtualDevice) -> VirtualDevice:
            H = ref_from_plane_view(self.center_px(device), c_ref, n, e)
            return replace(device, frame_from_ref=np.asarray(device.frame_from_ref, float) @ H)

        return replace(self, projectors=tuple(moved(p) for p in self.projectors),
                       cameras=tuple(moved(c) for c in self.cameras))

    def with_errors(self, **errors) -> "Calibration":
        return replace(self, errors={**self.errors, **errors})

    # JSON ------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        def dev(d: VirtualDevice) -> dict:
            return {"name": d.name, "physical_index": d.physical_index,
                    "region_rc": list(d.region_rc),
                    "frame_from_ref": np.asarray(d.frame_from_ref, float).tolist(),
                    "aperture_ref_px": np.asarray(d.aperture_ref_px, float).tolist(),
                    "coaxial_with": d.coaxial_with,
                    **({} if d.height_mm is None else {"height_mm": float(d.height_mm)})}

        def fmt(f: FrameFormat) -> dict:
            return {"count": f.count, "shape_rc": list(f.shape_rc), "dtype": f.dtype,
                    "channels": f.channels, "white_level": f.white_level}

        return {"schema": "sac-calibration", "schema_version": SCHEMA_VERSION,
                "rig_name": self.rig_name, "ref_shape_rc": list(self.ref_shape_rc),
                "ref_px_mm": self.ref_px_mm, "focal_distance_mm": self.focal_distance_mm,
                "source": self.source,
                "projector_format": fmt(self.projector_format),
                "camera_format": fmt(self.camera_format),
                "projectors": [dev(p) for p in self.projectors],
                "cameras": [dev(c) for c in self.cameras],
                "errors": self.errors, "radiometry": self.radiometry,
                "frame_id": self.frame_id}

    @staticmethod
    def from_dict(data: dict) -> "Calibration":
        """Validate a calibration document field by field (errors name the field)."""
        top = Fields(data, "", known=_CALIBRATION_FIELDS)
        if top.raw("schema", None) != "sac-calibration":
            raise SacError("not a sac calibration file (field 'schema' must be 'sac-calibration')")
        version = top.integer("schema_version")
        if version != SCHEMA_VERSION:
            raise SacError(f"calibration schema_version {version!r} is not supported "
                           f"(expected {SCHEMA_VERSION})")

        def fmt(key: str) -> FrameFormat:
            f = top.sub(key, known={"count", "shape_rc", "dtype", "channels", "white_level"})
            count = f.integer("count", low=1, high=256)
            shape = f.vector("shape_rc", 2, integer=True, positive=True, high=MAX_SIDE_PX)
            check_image_shape(shape, name=f"field '{key}.shape_rc'", count=count)
            return FrameFormat(count, shape, f.string("dtype", choices=("uint8", "uint16")),
                               f.integer("channels", 1, low=1, high=3),
                               f.optional("white_level", "integer", low=1, high=65535))

        def dev(d: Fields) -> VirtualDevice:
            return VirtualDevice(d.string("name"), d.integer("physical_index", low=0, high=255),
                                 d.vector("region_rc", 4, integer=True, low=0, high=MAX_SIDE_PX),
                                 d.matrix("frame_from_ref", (3, 3)),
                                 np.array(d.vector("aperture_ref_px", 2, low=-1e7, high=1e7)),
                                 d.optional("coaxial_with", "integer", low=0, high=4095),
                                 d.optional("height_mm", "number", positive=True,
                                            high=MAX_LENGTH_MM))

        ref_shape = top.vector("ref_shape_rc", 2, integer=True, positive=True, high=MAX_SIDE_PX)
        check_image_shape(ref_shape, name="field 'ref_shape_rc'")
        devices = {key: tuple(dev(d) for d in top.items(key, known=_DEVICE_FIELDS, low=1, high=4096))
                   for key in ("projectors", "cameras")}
        return Calibration(
            rig_name=top.string("rig_name"), ref_shape_rc=ref_shape,
            ref_px_mm=top.number("ref_px_mm", positive=True, high=100.0),
            focal_distance_mm=top.number("focal_distance_mm", positive=True, high=MAX_LENGTH_MM),
            projectors=devices["projectors"], cameras=devices["cameras"],
            projector_format=fmt("projector_format"), camera_format=fmt("camera_format"),
            source=top.string("source", "measured"),
            errors=dict(top.sub("errors", default={}).data),
            radiometry=dict(top.sub("radiometry", default={}).data),
            frame_id=dict(top.sub("frame_id", default={}).data))
