"""The output folder of ``sac live``, written so that a kill at any moment leaves something
readable and ``sac live --resume`` can finish it.

- Checked and locked first: the folder is built under a hidden ``.NAME.creating`` beside the
  target, locked (``engine.storage.lock``); a refusal, an error, Ctrl-C or SIGTERM before the
  first video frame removes it, so nothing blocks a rerun. It becomes ``NAME`` when the first
  video frame is written (a ``kill -9`` before that leaves only the hidden folder, which the
  next run removes).
- Per video frame, in this order: ``video/frame_TTTTTT.png`` (atomic; ``TTTTTT`` is the trial
  of the window's last frame, the ``trial`` of its entry), the frame appended to
  ``video.avi`` (``engine.live.video.MjpegAvi``: readable after every frame), then
  ``live.json`` rewritten atomically with every entry so far (state ``running``). A kill
  between two of these leaves the PNG or video one frame ahead of ``live.json``; the resume
  trusts ``live.json`` and rebuilds the video from its PNGs.
- ``live.json`` records the command line's words, so ``--resume`` re-parses (and re-checks)
  exactly the options of the run, and the display white level, so the resumed frames are
  scaled as the first ones.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from engine.errors import SacError
from engine.live.video import MjpegAvi
from engine.storage.atomic import write_json
from engine.storage.fields import Fields
from engine.storage.json_reader import read_json
from engine.storage.lock import FolderLock
from engine.storage.outputs import check_output_folder, only_lock_inside
from engine.storage.paths import inside

SCHEMA, VERSION = "sac-live-report", 1
REPORT, VIDEO, FRAMES_DIR = "live.json", "video.avi", "video"
MAX_ENTRIES = 10**7


def frame_name(trial: int) -> str:
    return f"{FRAMES_DIR}/frame_{int(trial):06d}.png"


class LiveRecord:
    """Writes one live output folder (see the module docstring).

    Use :meth:`create` for a new run or :meth:`resume` for a stopped one; then
    :meth:`add_frame` per video frame, and :meth:`finish` or :meth:`stop`.
    """

    def __init__(self, out: Path, report: dict, *, stage: Path | None, lock: FolderLock):
        self.out, self.report, self.stage, self.lock = out, report, stage, lock
        self.video: MjpegAvi | None = None

    # opening ---------------------------------------------------------------------------
    @classmethod
    def create(cls, out, *, argv: list[str], fps: float) -> "LiveRecord":
        """Check ``out`` (not a file, empty or absent, writable) and lock a staged folder."""
        out = check_output_folder(out, what="live folder")
        if out.exists() and not only_lock_inside(out):
            raise SacError(f"live folder {str(out)!r} already exists and is not empty (resume it "
                           "with sac live --resume --out, or choose another --out)")
        stage = out.with_name(f".{out.name}.creating")
        if stage.exists():  # a run killed before its first frame; refused while it still runs
            with FolderLock(stage, what="live folder being created"):
                pass
            shutil.rmtree(stage)
        out.parent.mkdir(parents=True, exist_ok=True)
        stage.mkdir()
        try:
            lock = FolderLock(stage, what="live folder").acquire()
            (stage / FRAMES_DIR).mkdir()
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
        report = {"schema": SCHEMA, "schema_version": VERSION, "state": "running",
                  "argv": list(argv), "video_fps": float(fps), "white": None, "images": []}
        return cls(out, report, stage=stage, lock=lock)

    @classmethod
    def resume(cls, out) -> "LiveRecord":
        """Lock a stopped run's folder, keep the frames ``live.json`` lists (up to the first
        missing or damaged PNG), drop later ones and rebuild ``video.avi`` from them."""
        out = Path(out)
        if not out.is_dir():
            raise SacError(f"live folder {str(out)!r} does not exist: nothing to resume (a run "
                           "stopped before its first video frame leaves none); run the same "
                           "command without --resume")
        lock = FolderLock(out, what="live folder").acquire()
        try:
            report = read_report(out)
            if report["state"] == "done":
                raise SacError(f"live folder {str(out)!r} is complete ({len(report['images'])} "
                               "video frames); nothing to resume")
            record = cls(out, report, stage=None, lock=lock)
            record._rebuild_video()
        except BaseException:
            lock.release()
            raise
        return record

    def _rebuild_video(self) -> None:
        from engine.storage.images import read_image

        kept = []
        for entry in self.report["images"]:
            try:
                image = read_image(self.out / entry["file"], what="video frame")
            except SacError:
                break  # a frame lost: the run goes on from the last whole one
            if self.video is None:
                self.video = MjpegAvi(self.out / f"{VIDEO}.rebuild", shape_rc=image.shape[:2],
                                      fps=self.report["video_fps"])
            self.video.append(image)
            kept.append(entry)
        listed = {Path(e["file"]).name for e in kept}
        for path in (self.out / FRAMES_DIR).glob("*"):
            if path.name not in listed:  # ahead of live.json when the run was killed
                path.unlink()
        if self.video is not None:
            os.replace(self.out / f"{VIDEO}.rebuild", self.out / VIDEO)
            self.video.path = self.out / VIDEO
        elif (self.out / VIDEO).exists():
            (self.out / VIDEO).unlink()
        self.report["images"] = kept
        self.report["state"] = "running"
        self._write_report()

    # writing ---------------------------------------------------------------------------
    @property
    def folder(self) -> Path:
        """Where the files go now (the staged folder until the first frame)."""
        return self.stage if self.stage is not None else self.out

    @property
    def frames(self) -> int:
        return len(self.report["images"])

    @property
    def last_trial(self) -> int | None:
        return self.report["images"][-1]["trial"] if self.report["images"] else None

    def add_frame(self, u8, entry: dict, *, white: float) -> None:
        """Write one video frame: its PNG, the video, then ``live.json`` with ``entry``."""
        from engine.imageio import write_png

        if self.stage is not None:  # the first frame: the folder becomes real
            if self.out.exists():  # empty or a stale lock, checked at create
                shutil.rmtree(self.out)
            os.rename(self.stage, self.out)
            self.lock.moved_to(self.out)
            self.stage = None
        self.report["white"] = float(white)
        write_png(self.out / entry["file"], u8)
        if self.video is None:
            self.video = MjpegAvi(self.out / VIDEO, shape_rc=u8.shape[:2],
                                  fps=self.report["video_fps"])
        self.video.append(u8)
        self.report["images"].append(entry)
        self._write_report()

    def _write_report(self) -> None:
        write_json(self.out / REPORT, self.report, what="live report")

    def finish(self, summary: dict) -> None:
        """The run ended: index the video and write the final ``live.json``."""
        if self.stage is not None:
            raise SacError("sac live wrote no video frame (fewer trials than the window?); "
                           "raise --frames above --window")
        if self.video is not None:
            self.video.close()
        self.report.update(summary, state="done")
        self._write_report()

    def stop(self) -> str:
        """The run failed or was interrupted: remove the folder when no frame was written,
        else keep the frames (``live.json`` already lists them); returns the advice."""
        if self.video is not None:
            self.video.abandon()
        if self.stage is not None:
            self.lock.release()
            shutil.rmtree(self.stage, ignore_errors=True)
            return "no video frame was written (no folder is left); run the same command again"
        self.report["state"] = "stopped"
        self._write_report()
        return (f"{self.frames} video frames (to trial {self.last_trial}) are in {self.out}; "
                f"continue with: sac live --resume --out {self.out}")

    def close(self) -> None:
        self.lock.release()


def read_report(out: Path) -> dict:
    """A stopped or finished run's ``live.json``, every field a resume relies on checked."""
    path = inside(out, REPORT, what="live folder", folder="the live folder")
    data = read_json(path, what="live report")
    source = f"live report {str(path)!r}"
    try:
        f = Fields(data, "")
        if f.string("schema") != SCHEMA or f.integer("schema_version", low=1, high=VERSION) != VERSION:
            raise SacError(f"field 'schema' must be {SCHEMA!r} version {VERSION}")
        argv = f.raw("argv")
        if not isinstance(argv, list) or not all(isinstance(a, str) for a in argv):
            raise SacError("field 'argv' must be a list of strings")
        images = []
        for entry in f.items("images", high=MAX_ENTRIES):
            trial = entry.integer("trial", low=0, high=10**9)
            file = entry.string("file")
            if file != frame_name(trial):
                raise SacError(f"field '{entry.prefix}.file' must be {frame_name(trial)!r}, "
                               f"got {file!r}")
            inside(out, file, what=f"{source}: {entry.prefix}", folder="the live folder")
            if images and trial <= images[-1]["trial"]:
                raise SacError(f"field '{entry.prefix}.trial' must grow, got {trial}")
            images.append({**entry.data, "trial": trial,
                           "depth_mm": entry.number("depth_mm", low=-1e5, high=1e5)})
        report = {**data, "state": f.string("state", choices=("running", "stopped", "done")),
                  "argv": argv, "images": images,
                  "video_fps": f.number("video_fps", positive=True, high=1000.0),
                  "white": f.optional("white", "number", positive=True, high=1e30)}
    except SacError as exc:
        raise SacError(f"{source}: {exc}") from None
    if report["images"] and report["white"] is None:
        raise SacError(f"{source}: field 'white' is missing")
    return report
