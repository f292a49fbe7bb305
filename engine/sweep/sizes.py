"""What a sweep will write, planned before it starts (``sac sweep`` says it and refuses a disk
that cannot hold it)."""

from __future__ import annotations

from pathlib import Path

from engine.sessions.frames import step_file_bytes
from engine.storage.json_reader import human_bytes
from engine.storage.limits import check_disk

# A session's manifest embeds the calibration; its journal has a line per step.
JOURNAL_LINE_BYTES = 600
# The OME-Zarr store at most holds its arrays uncompressed, plus the halved levels (1/4 + 1/16
# + ... < 1/3 more); compression only makes it smaller.
PYRAMID_FACTOR = 4 / 3


def sweep_bytes(calibration, *, depths: int, steps_per_depth: int) -> dict:
    """Planned bytes of a sweep of ``depths`` sessions of ``steps_per_depth`` steps each.

    Returns
    -------
    dict: ``frames`` (every camera frame, uncompressed TIFF, as the session writer stores
    them), ``sessions`` (manifests and journals), ``outputs`` (the TIFF stacks and maps, the
    preview, the OME-Zarr store at its uncompressed bound) and ``total``.
    """
    frames = depths * steps_per_depth * step_file_bytes(calibration.camera_format)
    manifest = len(str(calibration.to_dict())) + 8192
    sessions = depths * (manifest + steps_per_depth * JOURNAL_LINE_BYTES)
    rows, cols = calibration.ref_shape_rc
    image = rows * cols * 4
    stacks = 2 * depths * image                 # stack.tif, stack-sap.tif
    maps = 2 * image                            # depth map, confidence
    outputs = stacks + maps + rows * (cols + 200) * 3 + (stacks + maps) * PYRAMID_FACTOR
    total = frames + sessions + outputs
    return {"frames": int(frames), "sessions": int(sessions), "outputs": int(outputs),
            "total": int(total)}


def folder_bytes(folder) -> int:
    """Bytes already in ``folder`` (a resumed sweep needs only the rest)."""
    folder = Path(folder)
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) if folder.is_dir() else 0


def plan_disk(out, calibration, *, depths: int, steps_per_depth: int) -> str:
    """The sentence saying what the sweep will write into ``out``, after checking that the
    disk can hold what is still to be written (``SacError`` otherwise)."""
    planned = sweep_bytes(calibration, depths=depths, steps_per_depth=steps_per_depth)
    have = folder_bytes(out)
    still = max(0, planned["total"] - have)
    check_disk(out, still, what=f"the sweep ({depths} depths x {steps_per_depth} frames)")
    frame = step_file_bytes(calibration.camera_format)
    resumed = f", {human_bytes(have)} of it already there" if have else ""
    return (f"sweep: will write about {human_bytes(planned['total'])} into {out} "
            f"({depths} depths x {steps_per_depth} frames of {human_bytes(frame)}: "
            f"{human_bytes(planned['frames'])} of frames; {human_bytes(planned['outputs'])} of "
            f"stacks, maps and sweep.ome.zarr at most){resumed}")
