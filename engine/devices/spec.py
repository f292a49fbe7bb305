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
from engine.devices.registry import adapters, build_camera, build_projector, parse_spec

PROJECTOR_KINDS = tuple(a.name for a in adapters("projector", simulated=False))
CAMERA_KINDS = tuple(a.name for a in adapters("camera", simulated=False))


def projector_from_spec(spec: str, *, frame_format: FrameFormat, present_timeout_s: float = 5.0,
                        backend: str = "auto"):
    """A ``Projector`` for ``spec`` taking frames of ``frame_format`` (not opened yet)."""
    name, settings = parse_spec(spec, "projector")
    if name == "fullscreen":
        settings["backend"] = backend
    return build_projector(name, settings, frame_format=frame_format,
                           present_timeout_s=present_timeout_s)


def camera_from_spec(spec: str, *, frame_format: FrameFormat | None = None,
                     raw_mode: str = "green", exposure_s: float | None = None,
                     gain: float | None = None, flush_frames: int = 0):
    """A ``Camera`` for ``spec`` (not opened yet).

    ``frame_format`` fixes the frame shape (and, for OpenCV, dtype and colour); ``raw_mode`` is
    the folder camera's RAW decoding ("green" half-size or "demosaic").
    """
    name, settings = parse_spec(spec, "camera")
    if name == "folder":
        settings["raw_mode"] = raw_mode
    return build_camera(name, settings, frame_format=frame_format, exposure_s=exposure_s,
                        gain=gain, flush_frames=flush_frames)
