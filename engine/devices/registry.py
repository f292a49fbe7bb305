"""The device registry: adapter name -> what it is (projector or camera), its settings, the
setting a command-line spec's argument fills, and how to build its port (the Micro-Manager
way: one table of device adapters).

The command line's ``kind:argument`` specs (``engine.devices.spec``) and bench files
(``engine.bench.schema``, ``engine.bench.devices``) both parse into ``(adapter, settings)``
here and build their ports with :func:`build_projector` / :func:`build_camera`, so an adapter
is described and built in one place. The simulated bench's ports come from
``engine.devices.simulated`` (one ``SimulatedBench`` gives both) and are not built here.
"""

from __future__ import annotations

from dataclasses import dataclass

from engine.base.frames import FrameFormat
from engine.errors import SacError


@dataclass(frozen=True)
class Adapter:
    """name : the adapter's name in specs and bench files. role : "projector" or "camera".
    fields : its own settings (besides the camera controls or the projector response).
    argument : the setting a ``kind:argument`` spec fills (None: the spec takes none), and
    whether the spec must give it. placeholder : how the spec writes it (help texts)."""

    name: str
    role: str
    fields: tuple[str, ...] = ()
    argument: str | None = None
    argument_required: bool = False
    placeholder: str = ""


ADAPTERS = (
    Adapter("simulated", "projector"),
    Adapter("null", "projector"),
    Adapter("fullscreen", "projector", ("screen", "backend"), "screen", True, "SCREEN_NAME"),
    Adapter("simulated", "camera"),
    Adapter("opencv", "camera", ("source",), "source", True, "SOURCE"),
    Adapter("folder", "camera", ("path", "raw_mode"), "path", True, "PATH"),
    Adapter("pylon", "camera", ("device", "bayer_mode"), "device", False, "SERIAL"),
)


def adapters(role: str, *, simulated: bool = True) -> tuple[Adapter, ...]:
    """The adapters of ``role`` ("projector" or "camera"), the simulated one first."""
    return tuple(a for a in ADAPTERS if a.role == role and (simulated or a.name != "simulated"))


def adapter(role: str, name: str) -> Adapter:
    for a in adapters(role):
        if a.name == name:
            return a
    raise SacError(f"{role} adapter {name!r}: expected one of "
                   + ", ".join(a.name for a in adapters(role)))


def parse_spec(spec: str, role: str) -> tuple[str, dict]:
    """A command-line ``kind:argument`` spec as ``(adapter, settings)`` (the simulated bench
    is not written as a spec); ``SacError`` naming what it expects."""
    kind, _, argument = str(spec).partition(":")
    kind, argument = kind.strip().lower(), argument.strip()
    choices = adapters(role, simulated=False)
    found = next((a for a in choices if a.name == kind), None)
    if found is None:
        raise SacError(f"{role} spec {spec!r}: expected one of "
                       + ", ".join(f"{a.name}:{a.placeholder}" if a.argument else a.name
                                   for a in choices))
    if found.argument is None:
        return found.name, {}
    if found.argument_required and not argument:
        raise SacError(f"{role} spec {spec!r}: expected {found.name}:{found.placeholder}")
    return found.name, {found.argument: argument}


def build_projector(name: str, settings: dict, *, frame_format: FrameFormat,
                    present_timeout_s: float = 5.0):
    """The ``Projector`` port of adapter ``name`` taking frames of ``frame_format`` (not
    opened yet)."""
    adapter("projector", name)
    if name == "null":
        from engine.devices.null_projector import NullProjector
        return NullProjector(frame_format.array_shape, frame_format.dtype)
    if name == "fullscreen":
        from engine.devices.fullscreen import FullscreenProjector  # does not import Qt yet
        return FullscreenProjector(settings["screen"], frame_shape=frame_format.array_shape,
                                   frame_dtype=frame_format.dtype,
                                   present_timeout_s=present_timeout_s,
                                   backend=settings.get("backend", "auto"))
    raise SacError("the simulated projector comes with the simulated bench (SimulatedBench)")


def build_camera(name: str, settings: dict, *, frame_format: FrameFormat | None = None,
                 exposure_s: float | None = None, gain: float | None = None,
                 flush_frames: int = 0):
    """The ``Camera`` port of adapter ``name`` (not opened yet).

    ``frame_format`` fixes the frame shape (and, for OpenCV, dtype and colour; for pylon the
    pixel format when ``settings`` has no ``pixel_format`` key; a None value keeps the
    camera's own); settings as the registry lists them, plus pylon's ``pixel_format`` and
    ``trigger``.
    """
    adapter("camera", name)
    shape = None if frame_format is None else frame_format.array_shape
    if frame_format is not None and frame_format.count != 1:
        raise SacError(f"camera {name} drives one camera; the rig has "
                       f"{frame_format.count} physical cameras")
    if name == "opencv":
        from engine.devices.opencv_camera import OpenCVCamera
        return OpenCVCamera(settings["source"], frame_shape=shape,
                            colour=frame_format is not None and frame_format.channels == 3,
                            dtype=frame_format.dtype if frame_format is not None else "uint8",
                            exposure_s=exposure_s, gain=gain, flush_frames=flush_frames)
    if name == "pylon":
        from engine.devices.pylon_camera import PylonCamera
        pixel_format = settings.get("pixel_format")
        if "pixel_format" not in settings and frame_format is not None:  # None: the camera's
            pixel_format = "Mono8" if frame_format.dtype == "uint8" else \
                f"Mono{(frame_format.white_level or 65535).bit_length()}"
        return PylonCamera(settings.get("device", ""), pixel_format=pixel_format,
                           exposure_s=exposure_s, gain=gain, frame_shape=shape,
                           trigger=settings.get("trigger") or "software",
                           bayer_mode=settings.get("bayer_mode", "green"))
    if name == "folder":
        from engine.devices.folder_camera import FolderCamera
        return FolderCamera(settings["path"], mode=settings.get("raw_mode", "green"),
                            frame_shape=shape, exposure_s=exposure_s or 0.0,
                            gain=1.0 if gain is None else gain)
    raise SacError("the simulated camera comes with the simulated bench (SimulatedBench)")
