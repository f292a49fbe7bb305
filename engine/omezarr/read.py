"""Opening a volume store this program wrote; any other folder is refused in one line.

The store is data from outside like any input: every ``zarr.json`` on the way (root, image
groups, arrays) is read by the hardened JSON reader (``engine.storage``) and checked field by
field (schema and version, image names, shapes within the size limits, float32) before zarr
opens anything, and no file in the store may be a link (paths stay inside the store).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.storage.fields import Fields
from engine.storage.json_reader import check_version, read_json
from engine.storage.limits import MAX_SIDE_PX, check_image_shape

META = "zarr.json"
MAX_SLICES = 1000   # as many as a sweep may have depths (engine.sweep.depths.MAX_DEPTHS)
MAX_LEVELS = 16


@dataclass(frozen=True)
class VolumeImage:
    """One image of a store.

    Attributes
    ----------
    name : "" for the root image, else its group's name.
    label, values : its title and what a pixel holds ("C / F", "depth mm", ...).
    axes : ("z", "y", "x") or ("y", "x"), all in mm.
    levels : the multiscale arrays (zarr, read-only), full size first.
    scale, translation : of level 0, per axis, mm.
    """

    name: str
    label: str
    values: str
    axes: tuple[str, ...]
    levels: tuple
    scale: tuple[float, ...]
    translation: tuple[float, ...]

    def read(self, level: int = 0) -> np.ndarray:
        """The float32 array of ``level``."""
        return np.asarray(self.levels[level][...], np.float32)


@dataclass(frozen=True)
class Volume:
    """A store written by ``VolumeWriter``: ``kind`` ("sweep", "result"), the recorded
    ``attrs`` (the root's ``sac`` attributes) and its ``images`` by name ("" first)."""

    path: Path
    kind: str
    attrs: dict
    images: dict[str, VolumeImage]


def _no_links(path: Path) -> None:
    for folder, dirs, files in os.walk(path):
        for entry in dirs + files:
            if os.path.islink(os.path.join(folder, entry)):
                raise SacError(f"volume store {str(path)!r} holds a link "
                               f"({os.path.relpath(os.path.join(folder, entry), path)}); refused")


def _meta(path: Path, *, what: str) -> Fields:
    return Fields(read_json(path / META, what=what), str(path.name))


def _image(store: Path, name: str, recorded: Fields, limit_slices: int) -> VolumeImage:
    folder = store / name if name else store
    group = _meta(folder, what="volume image")
    ome = group.sub("attributes").sub("ome")
    multiscales = ome.items("multiscales", low=1, high=1)[0]
    axes = tuple(a.string("name", choices=("z", "y", "x")) for a in
                 multiscales.items("axes", low=2, high=3))
    if axes not in (("z", "y", "x"), ("y", "x")):
        raise SacError(f"volume image {name or 'root'!r}: axes must be z, y, x or y, x, got {axes}")
    datasets = multiscales.items("datasets", low=1, high=MAX_LEVELS)
    levels = []
    import zarr

    for level, dataset in enumerate(datasets):
        if dataset.string("path") != str(level):
            raise SacError(f"volume image {name or 'root'!r}: level {level} must be at path "
                           f"'{level}', got {dataset.raw('path')!r}")
        array = _meta(folder / str(level), what="volume array")
        shape = array.vector("shape", len(axes), integer=True, positive=True, high=MAX_SIDE_PX)
        check_image_shape(shape[-2:], name=f"volume image {name or 'root'!r} level {level}",
                          count=shape[0] if len(axes) == 3 else 1)
        if len(axes) == 3 and shape[0] > limit_slices:
            raise SacError(f"volume image {name or 'root'!r} has {shape[0]} slices, more than "
                           f"{limit_slices}")
        array.string("data_type", choices=("float32",))
        levels.append(zarr.open_array(str(folder / str(level)), mode="r"))
    transforms = datasets[0].items("coordinateTransformations", low=2, high=2)
    scale = transforms[0].vector("scale", len(axes), positive=True)
    translation = transforms[1].vector("translation", len(axes))
    return VolumeImage(name=name, label=recorded.string("label"), values=recorded.string("values"),
                       axes=axes, levels=tuple(levels), scale=scale, translation=translation)


def open_volume(path, *, max_slices: int = MAX_SLICES) -> Volume:
    """Open the volume store ``path`` read-only.

    Raises ``SacError`` (one line) for a folder that is not a store, a zarr or OME-Zarr store
    not written by sac, a newer schema version, a damaged or oversized image, or a link.
    """
    from engine.omezarr.write import SCHEMA, VERSION

    path = Path(path)
    if not path.is_dir():
        raise SacError(f"volume store {str(path)!r} is not a folder")
    if not (path / META).is_file():
        raise SacError(f"{str(path)!r} is not a zarr v3 store (no {META})")
    _no_links(path)
    root = _meta(path, what="volume store")
    attrs = root.sub("attributes", default={})
    if not attrs.has("sac"):
        raise SacError(f"{str(path)!r} is a zarr store but not one written by sac "
                       "(no 'sac' attributes); open it with napari-ome-zarr or zarr instead")
    sac = check_version(attrs.raw("sac"), schema=SCHEMA, version=VERSION,
                        source=f"volume store {str(path)!r}")
    sac_fields = Fields(sac, "sac")
    kind = sac_fields.string("kind", choices=("sweep", "result"))
    recorded = sac_fields.sub("images")
    if "" not in recorded.data:
        raise SacError(f"volume store {str(path)!r} records no root image")
    images = {}
    for name in sorted(recorded.data, key=lambda n: (n != "", n)):
        if name and ("/" in name or name.startswith(".") or name in (".", "..")):
            raise SacError(f"volume store {str(path)!r}: image name {name!r} is not a plain word")
        images[name] = _image(path, name, recorded.sub(name), max_slices)
    return Volume(path=path, kind=kind, attrs=sac, images=images)
