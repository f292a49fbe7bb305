"""Bench files: which devices make up a bench, in the manner of Micro-Manager's hardware
configuration. A versioned JSON document::

    {"schema": "sac-bench", "schema_version": 1, "name": "lab bench 2",
     "rig": "demo",                      # shipped rig name or rig JSON (relative to the file)
     "calibration": "calib.json",        # measured calibration (relative); null on the simulator
     "projector": {"adapter": "fullscreen", "screen": "HDMI-1", "backend": "auto",
                   "response": {"gamma": 2.2}},   # optional; see engine.bench.response
     "camera": {"adapter": "pylon", "device": "40012345", "pixel_format": "Mono12",
                "exposure_s": 0.02, "gain": 0.0, "trigger": "software"},
     "timing": {"settle_s": 0.05, "capture_timeout_s": 5.0, "present_timeout_s": 5.0,
                "max_retries": 3},
     "verify": "auto"}                   # how captures are checked (optional, default auto)

Adapters: projector ``simulated | null | fullscreen`` (``screen`` = ``QScreen.name()``; any
of them takes a ``response``, which wins over the calibration's, see ``engine.bench.response``);
camera ``simulated | opencv`` (``source``) ``| folder`` (``path``, ``raw_mode``) ``| pylon``
(``device`` = serial or model, ``bayer_mode``). Camera controls (``exposure_s``, ``gain``,
``pixel_format``, ``trigger``; null: the camera's own) go through
``engine.devices.controls`` for every adapter alike. The simulated bench (both adapters
``simulated``, plus ``"simulation": {"scene", "seed"}``) is one such file, shipped as
``resources/benches/simulated.json`` (``sac bench show simulated``). ``verify`` is how an
acquisition checks each capture (``engine.acquisition.verify``: ``auto``, ``frame-id``,
``brightness`` for a camera that does not see the frame-id card, ``none``).

A wrong field is one line naming it (``SacError``); nothing is opened while reading.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from engine.acquisition.verify import MODES as VERIFY_MODES
from engine.devices.registry import adapters, parse_spec
from engine.errors import SacError
from engine.storage.fields import Fields
from engine.storage.json_reader import check_version, read_json
from engine.storage.limits import MAX_RETRIES, MAX_SETTLE_S, MAX_TIMEOUT_S

SCHEMA, VERSION = "sac-bench", 1
# The adapters and their settings are the device registry's (engine.devices.registry).
PROJECTOR_ADAPTERS = tuple(a.name for a in adapters("projector"))
CAMERA_ADAPTERS = tuple(a.name for a in adapters("camera"))
DEFAULT_BENCH = "simulated"  # resources/benches/simulated.json


def _shipped(name: str) -> Path:
    from engine.resources import resources_dir

    return resources_dir() / "benches" / f"{name}.json"

MAX_EXPOSURE_S = 3600.0  # as a rig's camera.exposure_s
MAX_GAIN = 1000.0        # dB or a factor, by adapter; beyond any camera

_CONTROLS = ("exposure_s", "gain", "pixel_format", "trigger")
_CAMERA_FIELDS = {a.name: a.fields for a in adapters("camera")}
_PROJECTOR_FIELDS = {a.name: a.fields for a in adapters("projector")}


@dataclass(frozen=True)
class Timing:
    settle_s: float = 0.0
    capture_timeout_s: float = 5.0
    present_timeout_s: float = 5.0
    max_retries: int = 3


@dataclass(frozen=True)
class DeviceEntry:
    """One device: its adapter and the adapter's settings (JSON values)."""

    adapter: str
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"adapter": self.adapter, **self.settings}


@dataclass(frozen=True)
class BenchSpec:
    """A parsed bench file. Paths are resolved against the file's folder (``base``)."""

    name: str
    rig: str
    calibration: str | None
    projector: DeviceEntry
    camera: DeviceEntry
    timing: Timing = Timing()
    simulation: dict = field(default_factory=dict)
    base: Path = Path(".")
    verify: str = "auto"  # how captures are checked (engine.acquisition.verify.MODES)

    @property
    def simulated(self) -> bool:
        return self.projector.adapter == "simulated"

    def resolve(self, relative: str | None) -> str | None:
        """A path of the file made absolute against its folder (shipped rig names stay)."""
        if relative is None:
            return None
        path = Path(relative)
        if path.suffix != ".json" and not (self.base / path).exists():
            return relative  # a shipped rig name such as "demo"
        # absolute against the working folder too: a bench from --camera folder:DIR has base
        # "." and its manifest record is reopened with base "/" (DIR became /DIR)
        return str(path if path.is_absolute() else (self.base / path).absolute())

    def beside(self, source: str) -> str:
        """A camera file or folder named in the bench, relative to the file; device indices,
        URLs and device nodes stay as they are."""
        if source.strip().isdigit() or "://" in source or source.startswith("/dev/"):
            return source
        return str(Path(source) if Path(source).is_absolute() else (self.base / source).absolute())

    @property
    def rig_path(self) -> str:
        return self.resolve(self.rig)

    @property
    def calibration_path(self) -> str | None:
        return self.resolve(self.calibration)

    def to_dict(self) -> dict:
        doc = {"schema": SCHEMA, "schema_version": VERSION, "name": self.name, "rig": self.rig,
               "calibration": self.calibration, "projector": self.projector.to_dict(),
               "camera": self.camera.to_dict(), "timing": asdict(self.timing)}
        if self.simulation:
            doc["simulation"] = dict(self.simulation)
        if self.verify != "auto":
            doc["verify"] = self.verify
        return doc

    def absolute(self) -> "BenchSpec":
        """The same bench with its paths made absolute (for a session manifest)."""
        settings = dict(self.camera.settings)
        for key in ("source", "path"):
            if key in settings:
                settings[key] = self.beside(settings[key])
        return replace(self, rig=self.rig_path, calibration=self.calibration_path,
                       camera=DeviceEntry(self.camera.adapter, settings), base=Path("/"))


def _device(fields: Fields, adapters, extra: dict[str, tuple[str, ...]], *, camera: bool):
    adapter = fields.string("adapter", choices=adapters)
    allowed = {"adapter", *extra[adapter], *(_CONTROLS if camera else ("response",))}
    Fields(fields.data, fields.prefix, known=allowed)  # unknown keys: one line naming them
    settings = {}
    for key in extra[adapter]:
        if fields.has(key):
            settings[key] = fields.string(key)
    if not camera and fields.raw("response", None) is not None:
        from engine.bench.response import check_response

        settings["response"] = check_response(fields.raw("response"),
                                              prefix=f"{fields.prefix}.response")
    if camera:
        for key in ("exposure_s", "gain"):
            if fields.raw(key, None) is not None:
                settings[key] = (fields.number(key, positive=True, high=MAX_EXPOSURE_S)
                                 if key == "exposure_s" else fields.number(key, low=0.0, high=MAX_GAIN))
        for key in ("pixel_format", "trigger"):
            if fields.raw(key, None) is not None:
                settings[key] = fields.string(key)
    required = {"opencv": "source", "folder": "path", "fullscreen": "screen"}.get(adapter)
    if required and not settings.get(required):
        raise SacError(f"field '{fields.prefix}.{required}' is missing (adapter {adapter!r})")
    return DeviceEntry(adapter, settings)


def bench_from_dict(data: dict, *, base: Path = Path("."), where: str = "bench") -> BenchSpec:
    """Validate a bench document; ``SacError`` naming the first wrong field."""
    data = check_version(data, schema=SCHEMA, version=VERSION, source=where)
    try:
        top = Fields(data, "", known={"schema", "schema_version", "name", "rig", "calibration",
                                      "projector", "camera", "timing", "simulation",
                                      "verify"})
        projector = _device(top.sub("projector"), PROJECTOR_ADAPTERS, _PROJECTOR_FIELDS, camera=False)
        camera = _device(top.sub("camera"), CAMERA_ADAPTERS, _CAMERA_FIELDS, camera=True)
        t = top.sub("timing", known=set(Timing.__dataclass_fields__), default={})
        # the command line's bounds (engine.storage.limits), so a bench file cannot make a
        # run wait or retry for ever where the same option on the command line is refused
        timing = Timing(t.number("settle_s", 0.0, low=0.0, high=MAX_SETTLE_S),
                        t.number("capture_timeout_s", 5.0, positive=True, high=MAX_TIMEOUT_S),
                        t.number("present_timeout_s", 5.0, positive=True, high=MAX_TIMEOUT_S),
                        t.integer("max_retries", 3, low=0, high=MAX_RETRIES))
        calibration = top.raw("calibration", None)
        if calibration is not None:
            calibration = top.string("calibration")
        sim = top.sub("simulation", known={"scene", "seed"}, default={})
        simulation = {}
        if sim.data:
            simulation = {"scene": sim.string("scene", "soldier"),
                          "seed": sim.integer("seed", 0, low=0, high=2**32 - 1)}
        spec = BenchSpec(top.string("name", "bench"), top.string("rig"), calibration,
                         projector, camera, timing, simulation, Path(base),
                         verify=top.string("verify", "auto", choices=VERIFY_MODES))
    except SacError as exc:
        raise SacError(f"{where}: {exc}") from None
    if (projector.adapter == "simulated") != (camera.adapter == "simulated"):
        raise SacError(f"{where}: the simulated bench provides both devices; 'projector.adapter'"
                       f" is {projector.adapter!r} but 'camera.adapter' is {camera.adapter!r}")
    if spec.simulated:
        spec = replace(spec, simulation={"scene": "soldier", "seed": 0, **simulation})
    elif simulation:
        raise SacError(f"{where}: field 'simulation' is only for the simulated bench")
    return spec


def load_bench(path=None) -> BenchSpec:
    """Read a bench file (None: the shipped simulated bench; a bare name: a shipped bench)."""
    path = Path(DEFAULT_BENCH if path is None else path)
    if path.suffix != ".json" and not path.exists() and _shipped(str(path)).is_file():
        path = _shipped(str(path))
    if not path.is_file():
        raise SacError(f"bench file {path} does not exist (sac bench new {path} writes one)")
    return bench_from_dict(read_json(path, what="bench"), base=path.resolve().parent,
                           where=f"bench file {str(path)!r}")


def save_bench(path, spec: BenchSpec) -> Path:
    """Write ``spec`` to ``path`` atomically (its paths as given, relative to the file)."""
    from engine.storage.atomic import write_json

    path = Path(path)
    if not path.resolve().parent.is_dir():
        raise SacError(f"folder {path.resolve().parent} does not exist")
    bench_from_dict(spec.to_dict(), base=path.resolve().parent, where=f"bench {path}")
    return write_json(path, spec.to_dict(), what="bench file")


def bench_from_specs(*, rig: str, calibration: str | None, projector: str | None,
                     camera: str | None, name: str = "bench", scene: str = "soldier",
                     seed: int = 0, **controls) -> BenchSpec:
    """A bench from the command line's ``kind:argument`` device specs; neither given: the
    shipped simulated bench with ``rig``, ``calibration``, ``scene`` and ``seed``."""
    if projector is None and camera is None:
        shipped = load_bench(None)
        settings = {k: v for k, v in controls.items() if v is not None}
        return replace(shipped, name=name if name != "bench" else shipped.name, rig=rig,
                       calibration=calibration, simulation={"scene": scene, "seed": seed},
                       camera=DeviceEntry("simulated", settings), base=Path.cwd())
    if projector is None or camera is None:
        raise SacError("give both a projector and a camera, or neither for the simulated bench")
    p_kind, p_settings = parse_spec(projector, "projector")
    c_kind, c_settings = parse_spec(camera, "camera")
    settings = {**c_settings, **{k: v for k, v in controls.items() if v is not None}}
    return BenchSpec(name, rig, calibration, DeviceEntry(p_kind, p_settings),
                     DeviceEntry(c_kind, settings))
