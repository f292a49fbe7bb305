"""``sac reprocess``: every depth of a sweep replayed again, with another estimator or a subset
of the trials, as independent Dask tasks, each writing its own chunk of an OME-Zarr store.

A task is ``engine.sweep.reconstruct.session_cross_sections`` (the serial replay of
``engine.pipeline.replay``) of one session, written with ``engine.omezarr.write.write_plane``
into the staged store; the client then computes the depth map from the store and moves it
into place. The result is the serial replay's bit for bit: each task is the same function on
the same files, in a worker process of its own with one thread (OpenCV's warps give the same
bytes only when one thread of a process calls them, see ``ConfocalListener``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.sessions.reader import open_session
from engine.sweep.acquire import session_name
from engine.sweep.depth_map import peak_depth
from engine.sweep.reconstruct import MIN_CONFIDENCE, read_sweep_json, session_cross_sections
from engine.sweep.volume import sweep_writer, write_depth_images

ESTIMATORS = ("normalized", "differential", "paper_eq")
CONNECT_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class SweepSessions:
    """A sweep folder's depths and their complete sessions, checked before any work."""

    folder: Path
    depths_mm: np.ndarray
    folders: tuple[Path, ...]
    trials: int          # trials of every session's plan
    calibration: object  # the first session's (every session records the sweep's)


def sweep_sessions(folder) -> SweepSessions:
    """Open every depth's session of sweep ``folder`` read-only (``open_session``: manifest,
    journal, every frame file named), refusing a missing or unfinished one in one line."""
    folder = Path(folder)
    record = read_sweep_json(folder)
    depths = np.asarray(record.get("depths_mm") or [], float)
    if depths.size < 3 or not np.all(np.isfinite(depths)):
        raise SacError(f"{folder / 'sweep.json'}: 'depths_mm' must list at least 3 depths")
    folders, trials, calibration = [], set(), None
    for index, depth in enumerate(depths):
        session_folder = folder / session_name(index, float(depth))
        if not session_folder.is_dir():
            raise SacError(f"sweep {str(folder)!r} has no session for depth {index + 1} "
                           f"({depth:g} mm): {session_folder.name} is missing")
        session = open_session(session_folder)  # refuses a session with a step missing
        if abs(session.plan.focal_plane.depth_mm - depth) > 1e-6:
            raise SacError(f"session {session_folder.name} was focused at "
                           f"{session.plan.focal_plane.depth_mm:g} mm, not {depth:g} mm")
        trials.add(session.plan.trials)
        calibration = calibration or session.calibration
        folders.append(session_folder)
    if len(trials) != 1:
        raise SacError(f"sweep {str(folder)!r}: its sessions have different trial counts {sorted(trials)}")
    return SweepSessions(folder, depths, tuple(folders), trials.pop(), calibration)


def parse_trials(text: str | None, total: int) -> range | None:
    """``"A:B"`` -> ``range(A, B)`` (trials A to B - 1, of ``total``); None for all."""
    if text is None:
        return None
    parts = str(text).split(":")
    try:
        start, stop = (int(p) for p in parts)
    except ValueError:
        raise SacError(f"--trials must be A:B, two whole numbers (trials A to B-1), got {text!r}") from None
    if not 0 <= start < stop <= total:
        raise SacError(f"--trials {text} must satisfy 0 <= A < B <= {total} (the sweep has "
                       f"{total} trials per depth)")
    return range(start, stop)


def depth_task(stage: str, index: int, folder: str, estimator: str,
               trials: tuple[int, int] | None) -> dict:
    """One depth, on a worker: the serial replay of its session, written as slice ``index``
    of the staged store ``stage``. Returns the facts the client needs for the depth map."""
    from engine.omezarr.write import write_plane

    single, sap, params = session_cross_sections(
        folder, estimator=estimator, trials=None if trials is None else range(*trials))
    write_plane(stage, "", index, single)
    write_plane(stage, "sap", index, sap)
    return {"index": int(index), "fill": float(params["fill"]), "camera": int(params["camera"])}


def _client(scheduler: str, workers: int):
    """(a ``distributed.Client``, the cluster this call started or None)."""
    from distributed import Client, LocalCluster

    if scheduler == "local":
        # processes, one thread each: every task is alone in its process (bit for bit)
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise SacError(f"--scheduler {scheduler}: no Dask scheduler answers there within "
                       f"{CONNECT_TIMEOUT_S:g} s ({reason[:120]})") from None


def reprocess(sweep: SweepSessions, out, *, estimator: str, trials: range | None = None,
              scheduler: str = "local", workers: int = 2,
              min_confidence: float = MIN_CONFIDENCE, on_depth=None) -> dict:
    """Replay every depth of ``sweep`` as Dask tasks into the OME-Zarr store ``out``.

    Parameters
    ----------
    out : the store to write (``.ome.zarr``); staged, moved into place when complete.
    estimator : one of ``ESTIMATORS``; trials : the trial indices to use (default all).
    scheduler : ``"local"`` (a cluster of ``workers`` processes started and stopped here) or
        the address of a running ``dask.distributed`` scheduler whose workers see the same
        files (``tcp://host:8786``).
    on_depth : ``(done, total)`` after each depth is written.

    Returns
    -------
    dict: the store, its depths, the estimator, trials, scheduler and the depth map's share
    of pixels with a depth.
    """
    if estimator not in ESTIMATORS:
        raise SacError(f"--estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    calibration = sweep.calibration
    span = None if trials is None else (trials.start, trials.stop)
    attrs = {"estimator": estimator, "trials": list(span) if span else None,
             "source": str(sweep.folder), "min_confidence": min_confidence}
    client, cluster = _client(scheduler, workers)
    try:
        with sweep_writer(out, sweep.depths_mm, px_mm=calibration.ref_px_mm,
                          shape_rc=calibration.ref_shape_rc, attrs=attrs) as writer:
            from distributed import as_completed

            futures = [client.submit(depth_task, str(writer.stage.resolve()), k, str(f.resolve()),
                                     estimator, span, pure=False)
                       for k, f in enumerate(sweep.folders)]
            facts = []
            for done, future in enumerate(as_completed(futures), start=1):
                facts.append(future.result())
                if on_depth is not None:
                    on_depth(done, len(futures))
            stack = writer.root["0"][...]
            fill = facts[0]["fill"]
            depth_map = peak_depth(stack, sweep.depths_mm, on_plane=1.0 - fill,
                                   min_confidence=min_confidence)
            write_depth_images(writer, depth_map)
            writer.sac.update(fill=fill, camera=facts[0]["camera"])
            path = writer.commit()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return {"store": str(path), "depths": int(sweep.depths_mm.size), "estimator": estimator,
            "trials": list(span) if span else [0, sweep.trials], "scheduler": scheduler,
            "confident_fraction": float(np.isfinite(depth_map.depth_mm).mean())}
