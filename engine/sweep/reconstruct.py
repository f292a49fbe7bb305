"""Reconstructing a sweep from its session folders into the stack, depth map and band width."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from engine.errors import SacError
from engine.colour_bar import with_colour_bar
from engine.imageio import to_display_u8, write_png
from engine.pipeline.products import make_products
from engine.pipeline.replay import replay_session
from engine.sweep.band import measured_band, predicted_band
from engine.sweep.depth_map import DepthMap, peak_depth
from engine.sweep.stack import cross_sections, write_stack
from engine.sweep.volume import STORE_NAME, sweep_writer, write_depth_images
from engine.storage.atomic import write_json
from engine.storage.json_reader import read_versioned
from engine.tiffio import write_tiff

SWEEP_NAME = "sweep.json"
SWEEP_SCHEMA = "sac-sweep"
SWEEP_VERSION = 1
# Confidence is in units of the on-plane response; noise alone stays near 0.1 (see docs/sweep.md).
MIN_CONFIDENCE = 0.3


def session_cross_sections(folder, *, estimator: str = "normalized", trials=None,
                           on_step=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """(C / F of the central camera, confocal + SAP over SAP, pattern parameters) of one
    session, read back from disk (read-only) by ``sac reconstruct``'s replay.

    ``estimator`` : the confocal estimator (docs/estimators.md); ``trials`` : a ``range`` of
    trial indices to use (default all); ``on_step(step, frame)`` after each step read."""
    listener = replay_session(folder, trials=trials, on_step=on_step)
    products = make_products(listener, estimators=(estimator,))
    single, combined = cross_sections(products)
    plane = products.focal_plane
    return single, combined, {**listener.patterns.params, "depth_mm": plane.depth_mm,
                              "tilt_deg": [plane.tilt_rows_deg, plane.tilt_cols_deg],
                              "fill": listener.patterns.fill, "camera": products.camera}


def _finite(value):
    """JSON has no NaN: None instead."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def depth_preview(depth_map: DepthMap, depths_mm: np.ndarray) -> np.ndarray:
    """(rows, cols + bar, 3) uint8: depth in the turbo colour map over the swept range, black
    where no depth responds, and a colour bar labelled in mm on the right."""
    lo, hi = float(depths_mm[0]), float(depths_mm[-1])
    have = np.isfinite(depth_map.depth_mm)
    scaled = np.where(have, (depth_map.depth_mm - lo) / (hi - lo), 0.0)
    image = cv2.applyColorMap(to_display_u8(scaled, white=1.0), cv2.COLORMAP_TURBO)
    image[~have] = 0
    return with_colour_bar(image, lo, hi, unit="depth mm")


def reconstruct_sweep(out, folders, depths_mm: np.ndarray, *, calibration, parameters: dict,
                      min_confidence: float = MIN_CONFIDENCE, progress=None, on_step=None) -> dict:
    """Reconstruct every depth's session and write the sweep's outputs into ``out``.

    Writes ``stack.tif`` and ``stack-sap.tif`` (K float32 pages: C / F of the central camera,
    and confocal + SAP over SAP), ``depth-map.tif`` (float32 mm, NaN where no depth responds),
    ``depth-map.png`` (preview), ``confidence.tif`` (float32), the same as one OME-Zarr store
    ``sweep.ome.zarr`` (``engine.sweep.volume``) and ``sweep.json`` (returned).
    ``progress(done, total)`` is told after each session is reconstructed, ``on_step(step,
    frame)`` after each frame read back.
    """
    out = Path(out)
    depths_mm = np.asarray(depths_mm, float)
    singles, combined, recorded = [], [], None
    for k, folder in enumerate(folders):
        single, sap, params = session_cross_sections(folder, on_step=on_step)
        if progress is not None:
            progress(k + 1, len(folders))
        singles.append(single)
        combined.append(sap)
        recorded = params
    stack, stack_sap = np.stack(singles), np.stack(combined)
    fill, camera = float(recorded["fill"]), int(recorded["camera"])
    depth_map = peak_depth(stack, depths_mm, on_plane=1.0 - fill, min_confidence=min_confidence)
    px_mm = calibration.ref_px_mm
    write_stack(out / "stack.tif", stack, ref_px_mm=px_mm, depths_mm=depths_mm)
    write_stack(out / "stack-sap.tif", stack_sap, ref_px_mm=px_mm, depths_mm=depths_mm)
    write_tiff(out / "depth-map.tif", depth_map.depth_mm, pixel_mm=px_mm, info={"values": "depth mm"})
    write_tiff(out / "confidence.tif", depth_map.confidence, pixel_mm=px_mm,
               info={"values": "confidence, units of the on-plane response"})
    write_png(out / "depth-map.png", depth_preview(depth_map, depths_mm))
    with sweep_writer(out / STORE_NAME, depths_mm, px_mm=px_mm, shape_rc=stack.shape[1:],
                      attrs={"estimator": "normalized", "trials": None, "fill": fill,
                             "camera": camera, "min_confidence": min_confidence}) as volume:
        volume.write("", stack)
        volume.write("sap", stack_sap)
        write_depth_images(volume, depth_map)
        volume.commit()
    tile_px, margin_px = int(recorded["tile_px"]), int(recorded.get("margin_px", 0))
    measured = measured_band(stack, depths_mm, depth_map, min_confidence=min_confidence)
    predicted = predicted_band(calibration, camera, tile_px=tile_px, margin_px=margin_px,
                               focal_depth_mm=float(np.median(depths_mm)))
    ratio = measured["fwhm_mm"] / predicted["fwhm_mm"] if predicted["fwhm_mm"] else float("nan")
    confident = np.isfinite(depth_map.depth_mm)
    report = {
        "schema": SWEEP_SCHEMA, "schema_version": SWEEP_VERSION, "state": "done",
        "depths_mm": depths_mm.round(6).tolist(), "sessions": [Path(f).name for f in folders],
        "parameters": parameters, "camera": camera, "fill": fill,
        "band": {"measured_fwhm_mm": measured["fwhm_mm"], "predicted_fwhm_mm": predicted["fwhm_mm"],
                 "measured_over_predicted": ratio, "pixels": measured["pixels"],
                 "prediction": predicted, "profile_offset_mm": measured["profile_offset_mm"],
                 "profile_response": measured["profile_response"]},
        "depth_map": {"min_confidence": min_confidence, "confident_pixels": int(confident.sum()),
                      "confident_fraction": float(confident.mean()),
                      "depth_range_mm": [float(np.nanmin(depth_map.depth_mm)),
                                         float(np.nanmax(depth_map.depth_mm))] if confident.any()
                      else None},
        "outputs": {"stack": "stack.tif", "stack_sap": "stack-sap.tif",
                    "depth_map": "depth-map.tif", "depth_preview": "depth-map.png",
                    "confidence": "confidence.tif", "volume": STORE_NAME},
    }
    write_sweep_json(out, report)
    return report


def write_sweep_json(out, report: dict) -> None:
    write_json(Path(out) / SWEEP_NAME, _finite(report), what="sweep record")


def read_sweep_json(out) -> dict:
    """The sweep record of folder ``out`` (``SacError`` if absent, damaged or of a newer version)."""
    path = Path(out) / SWEEP_NAME
    if not path.is_file():
        raise SacError(f"{str(out)!r} has no {SWEEP_NAME}: it is not a sweep folder")
    return read_versioned(path, what="sweep record", schema=SWEEP_SCHEMA, version=SWEEP_VERSION)
