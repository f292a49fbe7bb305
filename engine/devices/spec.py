"""Device specs as the command line writes them: ``kind:argument``.

Projectors: ``null`` (bring your own frames), ``fullscreen:SCREEN_NAME`` (``QScreen.name()``,
see ``sac``'s screen listing / ``engine.devices.fullscreen.available_screens``).
Cameras: ``opencv:SOURCE`` (device index, video file, ``frames/%04d.png`` or URL),
``folder:PATH`` (files written by tethering software), ``pylon:SERIAL_OR_MODEL`` (a Basler
camera; ``pylon:`` alone takes the only one; needs the ``sac-confocal[pylon]`` extra).
The simulated bench's devices come from ``engine.devices.simulated`` and are not built here.
"""

from __future__ import annotations

from engine.base.frames import FrameFormat
from engine.errors import SacError

PROJECTOR_KINDS = ("null", "fullscreen")
CAMERA_KINDS = ("opencv", "folder", "pylon")


def _split(spec: str, kinds: tuple[str, ...], what: str) -> tuple[str, str]:
    kind, _, argument = str(spec).partition(":")
    kind = kind.strip().lower()
    if kind not in kinds:
        raise SacError(f"{what} spec {spec!r}: expected one of "
                       + ", ".join(f"{k}:..." if k != "null" else k for k in kinds))
    return kind, argument.strip()


def projector_from_spec(spec: str, *, frame_format: FrameFormat, present_timeout_s: float = 5.0,
                        backend: str = "auto"):
    """A ``Projector`` for ``spec`` taking frames of ``frame_format`` (not opened yet)."""
    kind, argument = _split(spec, PROJECTOR_KINDS, "projector")
    if kind == "null":
        from engine.devices.null_projector import NullProjector
        return NullProjector(frame_format.array_shape, frame_format.dtype)
    if not argument:
        raise SacError(f"projector spec {spec!r}: expected fullscreen:SCREEN_NAME")
    from engine.devices.fullscreen import FullscreenProjector  # does not import Qt yet
    return FullscreenProjector(argument, frame_shape=frame_format.array_shape,
                               frame_dtype=frame_format.dtype,
                               present_timeout_s=present_timeout_s, backend=backend)


def camera_from_spec(spec: str, *, frame_format: FrameFormat | None = None,
                     raw_mode: str = "green", exposure_s: float | None = None,
                     gain: float | None = None, flush_frames: int = 0):
    """A ``Camera`` for ``spec`` (not opened yet).

    ``frame_format`` fixes the frame shape (and, for OpenCV, dtype and colour); ``raw_mode`` is
    the folder camera's RAW decoding ("green" half-size or "demosaic").
    """
    kind, argument = _split(spec, CAMERA_KINDS, "camera")
    if not argument and kind != "pylon":
        raise SacError(f"camera spec {spec!r}: expected {kind}:"
                       + ("SOURCE" if kind == "opencv" else "PATH"))
    shape = None if frame_format is None else frame_format.array_shape
    if frame_format is not None and frame_format.count != 1:
        raise SacError(f"camera spec {spec!r} drives one camera; the rig has "
                       f"{frame_format.count} physical cameras")
    if kind == "opencv":
        from engine.devices.opencv_camera import OpenCVCamera
        return OpenCVCamera(argument, frame_shape=shape,
                            colour=frame_format is not None and frame_format.channels == 3,
                            dtype=frame_format.dtype if frame_format is not None else "uint8",
                            exposure_s=exposure_s, gain=gain, flush_frames=flush_frames)
    if kind == "pylon":
        from engine.devices.pylon_camera import PylonCamera
        pixel_format = None
        if frame_format is not None:
            pixel_format = "Mono8" if frame_format.dtype == "uint8" else \
                f"Mono{(frame_format.white_level or 65535).bit_length()}"
        return PylonCamera(argument, pixel_format=pixel_format, exposure_s=exposure_s,
                           gain=gain, frame_shape=shape)
    from engine.devices.folder_camera import FolderCamera
    return FolderCamera(argument, mode=raw_mode, frame_shape=shape,
                        exposure_s=exposure_s or 0.0, gain=1.0 if gain is None else gain)
