"""``sac reprocess``: every depth of a sweep (and every session of a list) replayed again, with
another estimator or a subset of the trials, as independent Dask tasks, each depth writing its
own chunk of an OME-Zarr store.

A task is ``engine.sweep.reconstruct.session_cross_sections`` (the serial replay of
``engine.pipeline.replay``) of one session, written with ``engine.omezarr.write.write_plane``
into the staged store; the client then computes the depth map from the store and moves it
into place. A plain session's task is ``sac reconstruct``'s replay of it; the client writes
its images as the store ``sac reconstruct --format ome-zarr`` writes. Every store is written
only after every task of the list has finished, so a failed task leaves no output at all.
The result is the serial replay's bit for bit: each task is the same function on
the same files, in a worker process of its own with one thread (OpenCV's warps give the same
bytes only when one thread of a process calls them, see ``ConfocalListener``).
"""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.errors import SacError
from engine.sessions.manifest import MANIFEST_NAME
from engine.sessions.reader import open_session
from engine.sweep.acquire import session_name
from engine.sweep.depth_map import peak_depth
from engine.sweep.reconstruct import (MIN_CONFIDENCE, SWEEP_NAME, read_sweep_json,
                                      session_cross_sections)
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


@dataclass(frozen=True)
class SessionInput:
    """A plain session folder to reprocess, checked (``open_session``) before any work."""

    folder: Path
    trials: int          # trials of its plan
    calibration: object


def reprocess_input(folder) -> SweepSessions | SessionInput:
    """A folder of ``sac reprocess``'s list: a sweep (it has ``sweep.json``) or a session
    (``manifest.json``), every session opened read-only; ``SacError`` in one line otherwise."""
    folder = Path(folder)
    if not folder.is_dir():
        raise SacError(f"{str(folder)!r} is not a folder")
    if (folder / SWEEP_NAME).is_file():
        return sweep_sessions(folder)
    if not (folder / MANIFEST_NAME).is_file():
        raise SacError(f"{str(folder)!r} is neither a sweep folder (no {SWEEP_NAME}) nor a "
                       f"session folder (no {MANIFEST_NAME})")
    session = open_session(folder)
    return SessionInput(folder, session.plan.trials, session.calibration)


@dataclass(frozen=True)
class Job:
    """One folder of the list, the store it is written to and the trials it uses (None: all)."""

    source: SweepSessions | SessionInput
    out: Path
    trials: range | None = None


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


def session_task(folder: str, estimator: str, trials: tuple[int, int] | None) -> dict:
    """One plain session, on a worker: ``sac reconstruct``'s replay and images (the default
    mattes), returned as float32 arrays for the client to write (``write_result_store``)."""
    from engine.demo.outputs import measured, product_images
    from engine.pipeline.products import make_products, result_mattes
    from engine.pipeline.replay import replay_session

    listener = replay_session(folder, trials=None if trials is None else range(*trials))
    products = make_products(listener, estimator=estimator)
    images = product_images(products, result_mattes(products))
    return {"images": [(label, measured(image)) for label, image in images],
            "ref_px_mm": listener.calibration.ref_px_mm,
            "trials": int(listener.accumulator.trial_count)}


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
    """Replay every depth of ``sweep`` as Dask tasks into the OME-Zarr store ``out``
    (``reprocess_all`` of that one sweep; ``on_depth(done, total)`` after each depth)."""
    return reprocess_all([Job(sweep, Path(out), trials)], estimator=estimator,
                         scheduler=scheduler, workers=workers, min_confidence=min_confidence,
                         on_task=on_depth)[0]


def reprocess_all(jobs: list[Job], *, estimator: str, scheduler: str = "local", workers: int = 2,
                  min_confidence: float = MIN_CONFIDENCE, on_task=None) -> list[dict]:
    """Replay every depth of every sweep and every session of ``jobs`` as independent Dask tasks.

    Parameters
    ----------
    jobs : the folders (checked: ``reprocess_input``), each with its own store (``.ome.zarr``;
        staged, moved into place when every task of the list is done) and trials.
    estimator : one of ``ESTIMATORS``.
    scheduler : ``"local"`` (a cluster of ``workers`` processes started and stopped here) or
        the address of a running ``dask.distributed`` scheduler whose workers see the same
        files (``tcp://host:8786``).
    on_task : ``(done, total)`` after each task (a depth or a session) is done.

    Returns
    -------
    list of dict, one per job: the store, the estimator, trials, scheduler; for a sweep its
    depths and the depth map's share of pixels with a depth, for a session its folder.
    """
    if estimator not in ESTIMATORS:
        raise SacError(f"--estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    spans = [None if job.trials is None else (job.trials.start, job.trials.stop) for job in jobs]
    client, cluster = _client(scheduler, workers)
    try:
        with ExitStack() as staged:
            from distributed import as_completed

            writers, owner = {}, {}
            for j, (job, span) in enumerate(zip(jobs, spans)):
                source = job.source
                if isinstance(source, SweepSessions):
                    attrs = {"estimator": estimator, "trials": list(span) if span else None,
                             "source": str(source.folder), "min_confidence": min_confidence}
                    writer = staged.enter_context(sweep_writer(
                        job.out, source.depths_mm, px_mm=source.calibration.ref_px_mm,
                        shape_rc=source.calibration.ref_shape_rc, attrs=attrs))
                    writers[j] = writer
                    for k, f in enumerate(source.folders):
                        owner[client.submit(depth_task, str(writer.stage.resolve()), k,
                                            str(f.resolve()), estimator, span, pure=False)] = j
                else:
                    owner[client.submit(session_task, str(source.folder.resolve()), estimator,
                                        span, pure=False)] = j
            facts = {j: [] for j in range(len(jobs))}
            for done, future in enumerate(as_completed(list(owner)), start=1):
                facts[owner[future]].append(future.result())
                if on_task is not None:
                    on_task(done, len(owner))
            # every task done: only now does any store move into place
            return [_sweep_store(writers[j], job, facts[j], estimator, scheduler, min_confidence)
                    if j in writers else _session_store(job, facts[j][0], estimator, scheduler)
                    for j, job in enumerate(jobs)]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _sweep_store(writer, job: Job, facts: list[dict], estimator: str, scheduler: str,
                 min_confidence: float) -> dict:
    """The depth map from the staged stack, then the store moved into place."""
    sweep = job.source
    fill = facts[0]["fill"]
    depth_map = peak_depth(writer.root["0"][...], sweep.depths_mm, on_plane=1.0 - fill,
                           min_confidence=min_confidence)
    write_depth_images(writer, depth_map)
    writer.sac.update(fill=fill, camera=facts[0]["camera"])
    path = writer.commit()
    trials = job.trials or range(sweep.trials)
    return {"store": str(path), "depths": int(sweep.depths_mm.size), "estimator": estimator,
            "trials": [trials.start, trials.stop], "scheduler": scheduler,
            "confident_fraction": float(np.isfinite(depth_map.depth_mm).mean())}


def _session_store(job: Job, facts: dict, estimator: str, scheduler: str) -> dict:
    """A session's images written as ``sac reconstruct --format ome-zarr`` writes them."""
    from engine.demo.outputs import write_result_store

    path = write_result_store(job.out, facts["images"], ref_px_mm=facts["ref_px_mm"])
    trials = job.trials or range(job.source.trials)
    return {"store": str(path), "session": str(job.source.folder), "estimator": estimator,
            "trials": [trials.start, trials.stop], "scheduler": scheduler}
