"""Writing a volume store: staged beside its target, moved into place only when complete.

A store is one OME-Zarr image (NGFF 0.5, zarr v3) at its root, the primary image (the sweep's
cross-sections, a result's confocal image), and further images in child groups (``sap``,
``depth-map``, ...), each with multiscale levels ``0, 1, ...`` halving rows and columns.
Axes are ``z, y, x`` (or ``y, x``) in millimetres: ``y, x`` on the reference plane with 0 at
the reference grid's centre (the rig's vergence point), ``z`` the focal depth in front of the
reference plane. The root's attributes carry ``sac`` (schema ``sac-volume``), which is how
``read.open_volume`` tells our stores from others.

Level-0 arrays are chunked one depth per chunk, so independent workers can each write their
own depth (``write_plane``) into the staged store.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.omezarr.pyramid import level_count, pyramid
from engine.storage.atomic import fsync_folder, write_error

SCHEMA = "sac-volume"
VERSION = 1
SUFFIX = ".ome.zarr"
STAGING = ".staging"
UNIT = "millimeter"
# Blosc's zstd over byte-shuffled floats: 1.23x on a noisy 5-depth stack where zarr's default
# (plain zstd) gave 1.09x, in 61 ms instead of 17 ms for 1.3 MB (docs/files.md).
BLOSC = {"cname": "zstd", "clevel": 5, "shuffle": "shuffle"}


@dataclass(frozen=True)
class Grid:
    """Where an image's pixels lie, in mm.

    Attributes
    ----------
    px_mm : size of one reference pixel on the reference plane (``Calibration.ref_px_mm``).
    shape_rc : (rows, cols) of the full-size image.
    depths_mm : (K,) evenly spaced focal depths of the slices, or None for a 2-D image.
    """

    px_mm: float
    shape_rc: tuple[int, int]
    depths_mm: tuple[float, ...] | None = None

    @property
    def axes(self) -> list[str]:
        return ["z", "y", "x"] if self.depths_mm is not None else ["y", "x"]

    @property
    def shape(self) -> tuple[int, ...]:
        z = () if self.depths_mm is None else (len(self.depths_mm),)
        return (*z, *self.shape_rc)

    def transforms(self, level: int) -> list[dict]:
        """The scale and translation of ``level`` (pixel centres of a 2^level block)."""
        factor = 2 ** int(level)
        scale, shift = [], []
        if self.depths_mm is not None:
            depths = np.asarray(self.depths_mm, float)
            scale.append(float(depths[1] - depths[0]) if depths.size > 1 else 1.0)
            shift.append(float(depths[0]))
        for n in self.shape_rc:
            scale.append(factor * self.px_mm)
            shift.append(((factor - 1) / 2 - (n - 1) / 2) * self.px_mm)
        return [{"type": "scale", "scale": scale}, {"type": "translation", "translation": shift}]


def check_target(path) -> Path:
    """``path`` if a store may be written there: its name ends in ``.ome.zarr`` and nothing
    or a store of ours is there (``SacError`` otherwise, before any work)."""
    path = Path(path)
    if not path.name.endswith(SUFFIX):
        raise SacError(f"a volume store's name must end in {SUFFIX}, got {path.name!r}")
    if (path.exists() or path.is_symlink()) and not _is_ours(path):
        raise SacError(f"{str(path)!r} exists and is not a volume store written by sac; "
                       "choose another output")
    return path


def staging_path(path: Path) -> Path:
    """The folder a store is written into before it is moved to ``path``."""
    path = Path(path)
    return path.with_name(f".{path.name}{STAGING}")


def _axes(names: list[str]) -> list[dict]:
    return [{"name": n, "type": "space", "unit": UNIT} for n in names]


class VolumeWriter:
    """Write a volume store at ``path`` (ending in ``.ome.zarr``) through a staging folder.

    Parameters
    ----------
    path : the store to make; an existing store of ours there is replaced on ``commit``,
        anything else there is refused.
    kind : what the store holds: ``"sweep"`` or ``"result"``.
    attrs : JSON-ready facts recorded under the root's ``sac`` attributes (depths, estimator,
        trials, the command, ...).

    Use as a context manager: leaving the block by an exception removes the staging folder,
    so nothing half-written stays; ``commit()`` moves the complete store into place.
    """

    def __init__(self, path, *, kind: str, attrs: dict | None = None):
        import zarr

        self.path = check_target(path)
        self.stage = staging_path(self.path)
        shutil.rmtree(self.stage, ignore_errors=True)  # a crash's leftover: never a result
        try:
            self.root = zarr.open_group(str(self.stage), mode="w-")
        except OSError as exc:
            raise write_error(self.stage, exc, what="volume store") from exc
        self.images: dict[str, dict] = {}
        self.sac = {"schema": SCHEMA, "schema_version": VERSION, "kind": str(kind),
                    **(attrs or {}), "images": {}}

    def __enter__(self) -> "VolumeWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.abort()

    def create(self, name: str, grid: Grid, *, values: str, label: str | None = None) -> None:
        """Make image ``name`` ("" = the root image) of ``grid``'s shape, all NaN until written.

        ``values`` says what a pixel holds ("C / F", "depth mm", ...), ``label`` its title."""
        group = self.root if name == "" else self.root.create_group(_checked_name(name))
        chunks = (1, *grid.shape_rc) if grid.depths_mm is not None else grid.shape_rc
        _array(group, "0", grid.shape, chunks, grid.axes)
        self.images[name] = {"grid": grid, "group": group}
        self.sac["images"][name] = {"label": label or name or "image", "values": values,
                                    "px_mm": grid.px_mm}

    def write(self, name: str, data: np.ndarray) -> None:
        """Write the whole full-size image ``name``."""
        grid = self.images[name]["grid"]
        data = np.asarray(data, np.float32)
        if data.shape != grid.shape:
            raise SacError(f"image {name or 'root'!r} is {grid.shape}, got data of shape {data.shape}")
        self.images[name]["group"]["0"][...] = data

    def finish(self) -> None:
        """Build every image's multiscale levels from its full-size array and write the
        OME-Zarr metadata (``ome_zarr.writer``), then the ``sac`` attributes."""
        from ome_zarr.writer import write_multiscales_metadata

        for name, entry in self.images.items():
            grid, group = entry["grid"], entry["group"]
            levels = pyramid(group["0"][...], levels=level_count(grid.shape_rc))
            for level, data in enumerate(levels[1:], start=1):
                chunks = (1, *data.shape[-2:]) if grid.depths_mm is not None else data.shape
                _array(group, str(level), data.shape, chunks, grid.axes)[...] = data
            datasets = [{"path": str(level), "coordinateTransformations": grid.transforms(level)}
                        for level in range(len(levels))]
            write_multiscales_metadata(group, datasets, axes=_axes(grid.axes),
                                       name=self.sac["images"][name]["label"])
        self.root.attrs["sac"] = self.sac

    def commit(self) -> Path:
        """``finish`` and move the staged store to ``path`` (replacing an older store of ours)."""
        self.finish()
        old = self.path.with_name(f".{self.path.name}.old")
        try:
            shutil.rmtree(old, ignore_errors=True)
            if self.path.exists():
                os.replace(self.path, old)
            os.replace(self.stage, self.path)
            fsync_folder(self.path.parent)
        except OSError as exc:
            self.abort()
            raise write_error(self.path, exc, what="volume store") from exc
        shutil.rmtree(old, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Remove the staging folder (the target, if any, is left as it was)."""
        shutil.rmtree(self.stage, ignore_errors=True)


def write_plane(stage, name: str, index: int, plane: np.ndarray) -> None:
    """Write slice ``index`` of image ``name`` into the staged store ``stage`` (from any
    process: each slice is its own chunk)."""
    import zarr

    array = zarr.open_array(str(Path(stage) / name / "0") if name else str(Path(stage) / "0"),
                            mode="r+")
    plane = np.asarray(plane, np.float32)
    if plane.shape != array.shape[1:]:
        raise SacError(f"slice of image {name or 'root'!r} must be {array.shape[1:]}, got {plane.shape}")
    array[int(index)] = plane


def _array(group, path: str, shape, chunks, axes):
    from zarr.codecs import BloscCodec

    return group.create_array(path, shape=shape, chunks=chunks, dtype="float32",
                              fill_value=np.nan, dimension_names=axes,
                              compressors=[BloscCodec(**BLOSC)])


def _checked_name(name: str) -> str:
    if not name or "/" in name or name.startswith(".") or name.isdigit():
        raise SacError(f"image name {name!r} must be a plain word (no '/', not a level number)")
    return name


def _is_ours(path: Path) -> bool:
    from engine.omezarr.read import open_volume

    try:
        open_volume(path)
    except SacError:
        return False
    return True
