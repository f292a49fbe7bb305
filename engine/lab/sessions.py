"""Saved sessions in the lab: listing them, naming a new one, and reconstructing one again
(a plain function the GUI runs on a worker thread)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.lab.refocus import FloodlitFrame
from engine.pipeline.listener import ConfocalListener
from engine.pipeline.products import Products, make_products
from engine.pipeline.replay import replay
from engine.sessions.reader import Session, open_session


@dataclass(frozen=True)
class Reprocessed:
    """A saved session reconstructed again: its ``Session``, listener and products (at the
    plan's focal plane, ``products.focal_plane``), and its floodlit frame (for refocusing)."""

    session: Session
    listener: ConfocalListener
    products: Products
    floodlit: FloodlitFrame | None = None

    @property
    def focal_plane(self):
        """The plane the session was acquired at (its plan's ``FocalPlane``)."""
        return self.products.focal_plane


def reprocess_session(folder, *, estimator: str = "normalized") -> Reprocessed:
    """Open a saved session read-only and reconstruct it through a fresh ``ConfocalListener``."""
    session = open_session(folder)
    floodlit = []

    def keep_floodlit(step, frame):
        if step.kind == "floodlit":
            floodlit.append(FloodlitFrame(session.calibration, np.array(frame, copy=True)))

    listener = replay(session, on_step=keep_floodlit)
    products = make_products(listener, estimator=estimator)
    return Reprocessed(session, listener, products, floodlit[-1] if floodlit else None)


def list_sessions(root) -> list[Path]:
    """Session folders directly under ``root`` (those with a manifest), newest name first."""
    root = Path(root)
    if not root.is_dir():
        return []
    return sorted((p for p in root.iterdir() if (p / "manifest.json").is_file()),
                  key=lambda p: p.name, reverse=True)


def new_session_folder(root, *, stamp: str) -> Path:
    """A fresh folder name ``root/session-<stamp>[-k]`` that does not exist yet."""
    root = Path(root)
    folder, k = root / f"session-{stamp}", 1
    while folder.exists():
        k += 1
        folder = root / f"session-{stamp}-{k}"
    return folder
