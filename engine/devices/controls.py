"""Camera controls: exposure, gain, pixel format and trigger, the same for every camera.

The bench file and the GUI set a camera's controls through this protocol only, so an OpenCV
webcam, a Basler camera on pylon and the simulated camera are driven alike. A camera says what
it accepts (``control_ranges``); a value outside it is refused with the range named, before the
device is touched. A control a backend cannot apply (many UVC drivers ignore exposure) is
recorded and reported, never silently taken as applied.

Units: exposure in seconds; gain in the camera's own units (dB on pylon's ``Gain``, raw counts
on cameras that only have ``GainRaw``, the driver's value on OpenCV); pixel formats by their
GenICam names (``Mono8``, ``Mono12``, ``BayerRG8``...); triggers ``"software"`` (one frame per
capture), ``"free"`` (free-running, stale frames flushed) or a hardware line (``"line1"``...).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from engine.errors import SacError

TRIGGERS = ("software", "free")  # plus "lineN" on cameras with trigger inputs


@dataclass(frozen=True)
class ControlRanges:
    """What a camera accepts: (low, high) per numeric control (None: not settable), and the
    pixel formats and trigger modes it offers."""

    exposure_s: tuple[float, float] | None
    gain: tuple[float, float] | None
    pixel_formats: tuple[str, ...]
    triggers: tuple[str, ...]
    gain_unit: str = ""

    def to_dict(self) -> dict:
        return {"exposure_s": None if self.exposure_s is None else list(self.exposure_s),
                "gain": None if self.gain is None else list(self.gain),
                "gain_unit": self.gain_unit, "pixel_formats": list(self.pixel_formats),
                "triggers": list(self.triggers)}


@runtime_checkable
class CameraControls(Protocol):
    """The settable side of a ``Camera`` (see the module docstring for units)."""

    exposure_s: float
    gain: float
    pixel_format: str
    trigger: str

    def control_ranges(self) -> ControlRanges: ...

    def set_exposure_s(self, exposure_s: float) -> bool:
        """Apply ``exposure_s``; True when the device took it (``SacError`` outside the range)."""
        ...

    def set_gain(self, gain: float) -> bool: ...

    def set_pixel_format(self, name: str) -> None: ...

    def set_trigger(self, mode: str) -> None: ...


def check_value(name: str, value, allowed: tuple[float, float] | None, *, unit: str = "",
                device: str = "camera") -> float:
    """``value`` as float when inside ``allowed``; ``SacError`` naming the range otherwise."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise SacError(f"{device}: {name}={value!r} is not a number") from None
    if allowed is None:
        return value
    low, high = allowed
    if not low <= value <= high:
        raise SacError(f"{device}: {name}={value:g}{unit} is outside the camera's range "
                       f"{low:g}..{high:g}{unit}")
    return value


def check_choice(name: str, value: str, allowed, *, device: str = "camera") -> str:
    """``value`` when it is one of ``allowed``; ``SacError`` listing them otherwise."""
    if str(value) not in tuple(allowed):
        raise SacError(f"{device}: {name} {value!r} is not available; choose one of "
                       + ", ".join(allowed))
    return str(value)


def apply_controls(camera, settings: dict) -> list[str]:
    """Set the controls in ``settings`` (keys exposure_s, gain, pixel_format, trigger; None or
    missing: leave as is) on an opened camera. Returns notes on controls the backend did not
    apply. ``SacError`` when a value is outside the camera's range or the camera has no such
    control."""
    notes = []
    order = ("pixel_format", "trigger", "exposure_s", "gain")  # format first: ranges follow it
    unknown = sorted(set(settings) - set(order))
    if unknown:
        raise SacError(f"unknown camera control {unknown[0]!r}; expected one of "
                       + ", ".join(order))
    for name in order:
        value = settings.get(name)
        if value is None:
            continue
        setter = getattr(camera, f"set_{name}", None)
        if setter is None:
            raise SacError(f"camera {type(camera).__name__} has no {name} control")
        if setter(value) is False:
            notes.append(f"{name}={value} recorded but not applied by the camera")
    return notes
