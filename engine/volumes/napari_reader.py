"""The napari reader of sac's folders (npe2 manifest ``napari.yaml`` beside this file).

Dropping a folder on napari opens the right layers at physical scale:

| folder | layers |
|---|---|
| a sweep (``sweep.json``) or a volume store (``*.ome.zarr`` written by sac) | the cross-sections (z, y, x in mm, multiscale), the confocal + SAP stack, the depth map (turbo, NaN transparent), the confidence |
| a result (``report.json``: ``sac demo``, ``sac reconstruct``) | every float image in mm; the mattes as labels (1 where the matte is >= 0.5) |
| a session (``manifest.json``) | the camera frames of every step, per physical camera (camera pixels) |
| a live folder (``live.json``) | the video frames (trial, y, x) in mm, or a saved ring's camera frames |

Everything is read through the engine's hardened readers (``open_volume``, ``open_session`` and
``iter_frames``, ``read_json``, ``read_tiff``); napari is never imported here: a reader returns
napari's layer data tuples ``(data, kwargs, layer_type)`` of plain arrays and dicts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from engine.errors import SacError

MM = "mm"
STACK_COLORMAP = "magma"
DEPTH_COLORMAP = "turbo"
MATTE_THRESHOLD = 0.5   # a matte's middle: the pixel is more on the focal plane than not


def folder_kind(path) -> str | None:
    """``"volume"``, ``"sweep"``, ``"result"``, ``"session"``, ``"live"`` or None (not ours)."""
    path = Path(path)
    if not path.is_dir():
        return None
    if path.name.endswith(".ome.zarr"):
        return "volume" if _is_our_store(path) else None
    for name, kind in (("sweep.json", "sweep"), ("manifest.json", "session"),
                       ("live.json", "live"), ("report.json", "result")):
        if (path / name).is_file():
            return kind
    return None


def get_reader(path):
    """npe2 ``reader`` hook: ``read_folder`` for a folder of ours, else None (napari asks the
    next reader)."""
    if isinstance(path, (list, tuple)):
        if len(path) != 1:
            return None
        path = path[0]
    return read_folder if folder_kind(path) else None


def read_folder(path) -> list[tuple]:
    """Layer data tuples for one folder (see the module's table)."""
    if isinstance(path, (list, tuple)):
        return [layer for p in path for layer in read_folder(p)]
    path = Path(path)
    kind = folder_kind(path)
    if kind is None:
        raise SacError(f"{str(path)!r} is not a sac folder (sweep, result, session, live or "
                       "volume store)")
    return {"volume": _volume_folder, "sweep": _sweep_layers, "result": _result_layers,
            "session": _session_layers, "live": _live_layers}[kind](path)


def _is_our_store(path: Path) -> bool:
    from engine.storage.json_reader import read_json

    try:
        attrs = read_json(path / "zarr.json", what="volume store").get("attributes") or {}
    except SacError:
        return False
    return isinstance(attrs, dict) and isinstance(attrs.get("sac"), dict)


def _limits(data: np.ndarray, low: float = 1.0, high: float = 99.5) -> tuple[float, float]:
    finite = np.asarray(data)[np.isfinite(data)]
    if finite.size == 0:
        return 0.0, 1.0
    lo, hi = (float(v) for v in np.percentile(finite, [low, high]))
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def _centred(shape_rc, px_mm: float) -> tuple[float, float]:
    """The translation putting 0 mm at the grid's centre, as the volume stores do."""
    return tuple(-(n - 1) / 2 * px_mm for n in shape_rc)


def depth_layer(depth_mm: np.ndarray, *, scale, translate, name: str = "depth map",
                limits: tuple[float, float] | None = None) -> tuple:
    """The depth map as an image layer: turbo over ``limits`` (default its range), NaN
    transparent (napari draws a NaN pixel with no colour: checked in tests/volumes)."""
    limits = limits or _limits(depth_mm, 0.0, 100.0)
    return (depth_mm, {"name": name, "colormap": DEPTH_COLORMAP, "contrast_limits": limits,
                       "scale": tuple(scale), "translate": tuple(translate),
                       "units": (MM,) * len(scale), "metadata": {"values": "depth mm"}}, "image")


def volume_layers(volume) -> list[tuple]:
    """Layers of an opened volume store (``engine.omezarr.read.Volume``)."""
    layers = []
    depths = volume.attrs.get("depths_mm")
    for name, image in volume.images.items():
        data = list(image.levels) if len(image.levels) > 1 else image.levels[0]
        common = {"scale": image.scale, "translate": image.translation,
                  "units": (MM,) * len(image.axes), "axis_labels": image.axes,
                  "metadata": {"values": image.values, "store": str(volume.path)}}
        if name == "depth-map":
            limits = (float(depths[0]), float(depths[-1])) if depths else None
            layer = depth_layer(image.read(), scale=image.scale, translate=image.translation,
                                name=image.label, limits=limits)
            layer[1]["axis_labels"] = image.axes
            layers.append(layer)
            continue
        fill = volume.attrs.get("fill")
        if volume.kind == "sweep" and name in ("", "sap") and isinstance(fill, (int, float)):
            # half to all of an on-plane surface's response: bright inside the band's FWHM
            limits = (0.5 * (1.0 - fill), 1.0 - fill)
        else:
            limits = _limits(image.read(len(image.levels) - 1))
        layers.append((data, {**common, "name": image.label, "multiscale": len(image.levels) > 1,
                              "colormap": "gray" if name == "confidence" else STACK_COLORMAP,
                              "contrast_limits": limits,
                              "visible": name in ("", "depth-map")}, "image"))
    # the depth map over the cross-sections: drawn last
    return sorted(layers, key=lambda layer: layer[1]["name"] == "depth map")


def _volume_folder(path: Path) -> list[tuple]:
    from engine.omezarr.read import open_volume

    return volume_layers(open_volume(path))


def _tiff_layer(path: Path, *, name: str, **kwargs) -> tuple:
    from engine.tiffio import read_tiff, read_tiff_info

    info = read_tiff_info(path)
    data = read_tiff(path, what=name)
    px = info.pixel_mm or 1.0
    scale, translate = [px, px], list(_centred(data.shape[-2:], px))
    if data.ndim == 3:
        scale.insert(0, info.z_spacing_mm or 1.0)
        translate.insert(0, info.z_origin_mm or 0.0)
    meta = {"name": name, "scale": tuple(scale), "translate": tuple(translate)}
    if info.pixel_mm:
        meta["units"] = (MM,) * data.ndim
    return data, {**meta, **kwargs}


def _sweep_layers(path: Path) -> list[tuple]:
    from engine.sweep.reconstruct import read_sweep_json
    from engine.sweep.volume import STORE_NAME

    record = read_sweep_json(path)
    if (path / STORE_NAME).is_dir():
        return _volume_folder(path / STORE_NAME)
    if record.get("state") != "done":
        raise SacError(f"sweep {str(path)!r} is not finished (state {record.get('state')!r}): "
                       f"sac sweep --resume --out {path}")
    depths = record["depths_mm"]
    stack, meta = _tiff_layer(path / "stack.tif", name="cross-sections", colormap=STACK_COLORMAP)
    depth, dmeta = _tiff_layer(path / "depth-map.tif", name="depth map")
    return [(stack, {**meta, "contrast_limits": _limits(stack)}, "image"),
            depth_layer(depth, scale=dmeta["scale"], translate=dmeta["translate"],
                        limits=(float(depths[0]), float(depths[-1])))]


def _result_layers(path: Path) -> list[tuple]:
    store = path / "images.ome.zarr"
    if store.is_dir():
        layers = _volume_folder(store)
    else:
        layers = []
        for tif in sorted(path.glob("*.tif")):
            data, meta = _tiff_layer(tif, name=tif.stem.replace("-", " "))
            if data.dtype != np.float32:
                continue
            layers.append((data, {**meta, "contrast_limits": _limits(data),
                                  "visible": "confocal" in tif.stem}, "image"))
    out = []
    for data, meta, kind in layers:
        if "matte" in meta["name"]:
            level0 = np.asarray(data[0] if isinstance(data, list) else data)
            labels = (np.nan_to_num(level0, nan=0.0) >= MATTE_THRESHOLD).astype(np.uint8)
            out.append((labels, {k: meta[k] for k in ("name", "scale", "translate", "units")
                                 if k in meta} | {"opacity": 0.4}, "labels"))
        else:
            out.append((data, meta, kind))
    return out


def _session_layers(path: Path) -> list[tuple]:
    from engine.sessions.reader import iter_frames, open_session
    from engine.storage.limits import check_memory

    session = open_session(path)
    fmt = session.calibration.camera_format
    steps = len(session.plan)
    check_memory(steps * int(np.prod(fmt.array_shape)) * np.dtype(fmt.dtype).itemsize,
                 what=f"the {steps} frames of session {path.name}")
    names, frames = [], []
    for step, frame in iter_frames(session):
        names.append(step.name)
        frames.append(frame)
    stack = np.stack(frames)                        # (steps, cameras, rows, cols[, 3])
    white = fmt.white_level or fmt.max_value
    return [(stack[:, k], {"name": f"frames camera {k}" if stack.shape[1] > 1 else "frames",
                           "contrast_limits": (0, white), "rgb": fmt.channels == 3,
                           "axis_labels": ("step", "row px", "col px")[:3],
                           "metadata": {"steps": names, "units": "camera pixels"}}, "image")
            for k in range(stack.shape[1])]


def _live_layers(path: Path) -> list[tuple]:
    from engine.imageio import read_image
    from engine.sessions.manifest import inside
    from engine.storage.fields import Fields
    from engine.storage.json_reader import read_json
    from engine.tiffio import read_tiff

    doc = Fields(read_json(path / "live.json", what="live report"), "live")
    schema = doc.string("schema", choices=("sac-live-report", "sac-live-ring"))
    key = "images" if schema == "sac-live-report" else "frames"
    entries = doc.items(key, low=1, high=100_000)
    files = [inside(path, e.string("file"), what=f"live.json {key}") for e in entries]
    read = read_image if schema == "sac-live-report" else read_tiff
    data = np.stack([read(f, what="live frame") for f in files])
    trials = [e.integer("trial", low=0) for e in entries]
    if schema == "sac-live-ring":
        return [(data, {"name": "ring frames", "axis_labels": ("trial", "row px", "col px"),
                        "metadata": {"trials": trials, "units": "camera pixels"}}, "image")]
    px = doc.optional("ref_px_mm", "number", positive=True)
    meta = {"name": "live video", "metadata": {"trials": trials}, "axis_labels": ("frame", "y", "x")}
    if px:
        meta.update(scale=(1.0, px, px), translate=(0.0, *_centred(data.shape[1:3], px)),
                    units=("", MM, MM))
    return [(data, meta, "image")]


def sample_relief() -> list[tuple]:
    """Sample data: the true depth map (mm, from the aperture centre) of the simulated bench's
    ``relief`` scene on the ``demo`` rig, on its reference grid."""
    from engine.sim.load import make_renderer
    from engine.sim.truth import calibration_from_truth, ground_truth

    renderer = make_renderer("demo", "relief", seed=0)
    px = calibration_from_truth(renderer.rig).ref_px_mm
    depth = ground_truth(renderer).depth_mm.astype(np.float32)
    return [depth_layer(depth, scale=(px, px), translate=_centred(depth.shape, px),
                        name="true depth (relief)")]


def sample_camera_frame() -> list[tuple]:
    """Sample data: one floodlit physical camera frame of the ``demo`` rig looking at the
    ``soldier`` scene (every mirror's sub-view; camera pixels, the sensor's codes)."""
    from engine.sim.load import make_renderer

    renderer = make_renderer("demo", "soldier", seed=0)
    fmt = renderer.rig.projector_format
    frame = renderer.render(np.full(fmt.array_shape, fmt.max_value, fmt.dtype))[0]
    white = (1 << renderer.rig.spec.camera.bit_depth) - 1
    return [(frame, {"name": "floodlit camera frame (soldier)", "contrast_limits": (0, white),
                     "metadata": {"units": "camera pixels"}}, "image")]
