"""The demo of one scene: acquire, reconstruct, make mattes, relight, measure."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from engine.calib.structure import first_extreme
from engine.demo.acquire import confocal_run, single_projector_frame, views_under
from engine.demo.figures import (band_figures, contrast_figures, correlation_figures, erode,
                                 matte_iou, ncc, scanned_figures)
from engine.demo.hotspot import hot_spot_edge_mm, tile_fraction
from engine.demo.outputs import product_images, write_outputs
from engine.devices.simulated import SimulatedBench
from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane
from engine.patterns.sequence import TILED
from engine.pipeline.products import filled, make_products, matte_frame, single_view, view_matte
from engine.recon.estimate import Estimate
from engine.sim.truth import ground_truth

# Paper-like settings per scene (section 5: sinuous for figs. 8, 9, 12; pseudo-random for
# fig. 6; randomly permuted for fig. 11d), with tiles fine enough for the demo rig.
RECIPES = {
    "soldier": dict(family="sinuous", trials=32, tile_px=16, margin_px=2),
    "plant": dict(family="sinuous", trials=32, tile_px=16, margin_px=2),
    "blocks": dict(family="pseudo-random", trials=32, tile_px=8, margin_px=1),
    "murky": dict(family="sinuous", trials=32, tile_px=16, margin_px=2, coaxial_probe=True),
    "relief": dict(family="pseudo-random", trials=48, tile_px=16, margin_px=2),
    "screen": dict(family="sinuous", trials=16, tile_px=16, margin_px=2),
    "target": dict(family="sinuous", trials=16, tile_px=16, margin_px=2),
}
# Any other still scene (a scene file of the user's): the soldier's recipe.
DEFAULT_RECIPE = RECIPES["soldier"]
# Nipkow-style scan: spots spaced wider than the spread of an off-plane point's rays over the
# scene's depth range (``scan_recipe``), in three passes of its grid so that every pixel,
# margins included, is extracted (bench/bench_scanned.py, seed 0: 43.75 % of the pixels without
# a value and tile-grid peaks 11.4 / 8.4 in one pass; 0 % and 0.30 / 0.32 in three).
SCAN = dict(family="multispot", trials=None, tile_px=16, margin_px=2, passes=3)


def scan_recipe(calibration, camera: int, truth) -> dict:
    """The multispot scan with the smallest spacing that keeps its spots apart for ``camera``
    over the depths the scene's surfaces span (``engine.recon.depth_of_field``)."""
    from engine.recon.depth_of_field import multispot_spacing_tiles

    depths = np.concatenate([[-1.0, 1.0], truth.depth_mm[np.isfinite(truth.depth_mm)]])
    spacing = multispot_spacing_tiles(calibration, tile_px=SCAN["tile_px"], cameras=[camera],
                                      depth_range_mm=(float(depths.min()), float(depths.max())))
    return {**SCAN, "spacing_tiles": spacing}
MATTE_LO, MATTE_HI = 0.1, 0.3
RELIEF_DEPTHS_MM = (0.0, 8.0, 16.0)


def check_still_scene(scene) -> None:
    """Refuse a moving scene (an object with a velocity) in one line: the demo measures one
    acquisition against one ground truth, a moving scene has a truth per trial (sac live)."""
    from engine.sim.scene import load_scene_document

    doc = load_scene_document(scene)
    objects = doc.get("objects") if isinstance(doc.get("objects"), list) else []
    moving = [o.get("name", "?") for o in objects if isinstance(o, dict)
              and any(v for v in (o.get("velocity_mm_s") or []) if isinstance(v, (int, float)))]
    if moving:
        raise SacError(f"scene {scene!r} moves ({', '.join(map(str, moving))} has a velocity): "
                       f"sac demo measures a still scene; for its confocal video run "
                       f"sac live --scene {scene}")


def _coded_bench(scene, *, rig, seed, calibration, trials, family=None, coaxial_probe=None,
                 grid_offsets=None, progress=None):
    """The simulated bench, the calibration, the scene's recipe and its ``acquire(label,
    **recipe)``: what every acquisition of ``run_demo`` (and ``blocks_contrast``) runs on."""
    name = Path(scene).stem  # a shipped scene name, or a scene file (its stem picks a recipe)
    check_still_scene(scene)
    bench = SimulatedBench(rig, scene, seed=seed)
    calib = calibration or bench.calibration_truth()
    if calib.rig_name != bench.renderer.rig.spec.name:
        raise SacError(f"calibration is for rig {calib.rig_name!r}, not {rig!r}")
    recipe = dict(RECIPES.get(name, DEFAULT_RECIPE))
    if trials is not None:
        recipe["trials"] = int(trials)
    if family is not None:
        recipe["family"] = family
    if coaxial_probe is not None:
        recipe["coaxial_probe"] = coaxial_probe
    if grid_offsets is not None and recipe["family"] in TILED:
        recipe["grid_offsets"] = grid_offsets

    def acquire(label, **kwargs):
        told = (lambda done, total: progress(label, done, total)) if progress else None
        return confocal_run(bench, calib, seed=seed, progress=told, **kwargs)

    return name, bench, calib, recipe, acquire


def _contrast(calib, recipe, products, truth_cam) -> dict:
    edge = hot_spot_edge_mm(calib, products.camera, tile_px=recipe["tile_px"], margin_px=recipe["margin_px"])
    return {"off_min_mm": edge, **contrast_figures(products, truth_cam, off_min_mm=edge)}


def blocks_contrast(*, rig: str = "demo", seed: int = 0, calibration=None,
                    trials: int | None = None) -> dict:
    """``run_demo("blocks", ...)["figures"]["contrast"]`` alone: the same coded acquisition
    and figures, without the scanned acquisition, the mattes and the outputs (at 8 trials a
    fifth of the frames) for a caller that reads only the off-plane contrast."""
    _, bench, calib, recipe, acquire = _coded_bench("blocks", rig=rig, seed=seed,
                                                        calibration=calibration, trials=trials)
    products = make_products(acquire(f"blocks {recipe['family']}", **recipe))
    return _contrast(calib, recipe, products, ground_truth(bench.renderer, camera=products.camera))


def run_demo(scene: str = "soldier", *, rig: str = "demo", out: Path | None = None, seed: int = 0,
             calibration=None, trials: int | None = None, progress=None,
             grid_offsets: str | None = None, family: str | None = None,
             coaxial_probe: bool | str | None = None, out_format: str = "tiff") -> dict:
    """Run the whole loop on ``scene`` and return the report (written to ``out`` if given).

    ``family`` replaces the recipe's pattern family (its trials, tiles and margins stay);
    ``coaxial_probe`` the recipe's coaxial probes ("all": share and blur per camera).

    ``progress(label, done, total)`` is told of every captured step of each acquisition
    (the long part), ``label`` naming the acquisition.
    """
    started = time.perf_counter()
    name, bench, calib, recipe, acquire = _coded_bench(
        scene, rig=rig, seed=seed, calibration=calibration, trials=trials, family=family,
        coaxial_probe=coaxial_probe, grid_offsets=grid_offsets, progress=progress)
    listener = acquire(f"{name} {recipe['family']}", **recipe)
    products = make_products(listener)
    cam = products.camera
    truth_cam = ground_truth(bench.renderer, camera=cam)
    truth_ref = ground_truth(bench.renderer)
    holdout = view_matte(products, lo=MATTE_LO, hi=MATTE_HI)
    inverse = view_matte(products, lo=MATTE_LO, hi=MATTE_HI, inverse=True)
    plane = products.focal_plane
    lit_holdout, lit_inverse = (views_under(bench, calib, matte_frame(m, calib, focal_plane=plane),
                                            focal_plane=plane)[cam] for m in (holdout, inverse))

    report = {"scene": scene, "rig": rig, "seed": seed, "calibration": calib.source,
              "pattern": listener.patterns.params, "trials": listener.accumulator.trial_count,
              "camera": cam, "figures": {}}
    figures = report["figures"]
    target = truth_cam.target_visible & erode(single_view(products.floodlit, cam).valid, 3)
    figures["matte"] = {
        "lit_holdout_on_target_over_elsewhere": _ratio_inside(lit_holdout, target, single_view(products.floodlit, cam).valid),
        "lit_inverse_on_target_over_elsewhere": _ratio_inside(lit_inverse, target, single_view(products.floodlit, cam).valid)}
    images = product_images(products, {"holdout matte": holdout, "inverse matte": inverse,
                                       "lit by holdout": lit_holdout, "lit by inverse": lit_inverse})

    if name == "blocks":
        figures["contrast"] = _contrast(calib, recipe, products, truth_cam)
        scan = make_products(acquire("scanned", **scan_recipe(calib, cam, truth_ref)), estimators=("scanned",),
                             estimator="scanned")
        scan_edge = hot_spot_edge_mm(calib, cam, tile_px=SCAN["tile_px"], margin_px=SCAN["margin_px"])
        figures["scanned"] = {"off_min_mm": scan_edge, **scanned_figures(scan, truth_cam, off_min_mm=scan_edge)}
        figures["scanned"]["projectors"] = len(calib.projectors)
        images.append(("scanned aperture", single_view(scan.confocal["scanned"], cam)))
    if name == "plant":
        valid = erode(single_view(products.floodlit, cam).valid & products.confocal["normalized"].valid[cam], 3)
        figures["plant_matte_iou"] = matte_iou(holdout, truth_cam.target_visible, valid)
    if name == "soldier":
        valid = products.sap.valid & products.confocal_sap.valid & single_view(products.confocal["normalized"], cam).valid
        figures["soldier_correlation"] = correlation_figures(
            {"sap": products.sap, "confocal": single_view(products.confocal["normalized"], cam),
             "confocal_sap": products.confocal_sap}, truth_ref, valid)
    if name == "murky":
        figures["legibility"], extra = _murky(bench, calib, products, truth_ref, seed, acquire)
        images += extra
    if name == "relief":
        bands = []
        for depth in RELIEF_DEPTHS_MM:
            run = products if depth == 0 else make_products(
                acquire(f"cross-section {depth:g} mm", focal_plane=FocalPlane(depth), **recipe))
            bands.append(band_figures(run, truth_cam, calib, tile_px=recipe["tile_px"],
                                      margin_px=recipe["margin_px"]))
            images.append((f"cross-section {depth:g} mm", single_view(run.confocal["normalized"], cam)))
        figures["cross_sections"] = bands
    report["seconds"] = round(time.perf_counter() - started, 2)
    if out is not None:
        write_outputs(Path(out), images, report, ref_px_mm=calib.ref_px_mm, format=out_format)
    return report


def _ratio_inside(image: np.ndarray, inside: np.ndarray, valid: np.ndarray) -> float | None:
    """Mean of ``image`` inside the mask over its mean elsewhere (both within ``valid``);
    None where the scene leaves one side empty (the screen fills the whole view), so the
    report says the figure does not apply instead of printing a mean of nothing."""
    here, elsewhere = image[inside & valid], image[valid & ~inside]
    if here.size == 0 or elsewhere.size == 0:
        return None
    return float(np.mean(here) / max(np.mean(elsewhere), 1e-12))


def _murky(bench, calib, products, truth, seed, acquire):
    """Legibility of the card, paper figure 11: (a) side-lit, (b) SAI, (c) scanned, (d) coded,
    (e) coded + SAP."""
    cam = products.camera
    corner = first_extreme([np.hypot(*(np.asarray(p.aperture_ref_px) - calib.reference_aperture_px))
                            for p in calib.projectors], largest=True)
    side = views_under(bench, calib, single_projector_frame(calib, corner))[cam]
    # one pass, as the paper's scan: figure 11 compares the designs at comparable trial
    # counts (49 scanned, 32 coded), not a scan given three times the trials
    scan = make_products(acquire("scanned", **{**scan_recipe(calib, cam, truth), "passes": 1}),
                         estimators=("scanned",), estimator="scanned")
    card = erode(truth.target_image > 0, 4)
    valid = card & products.confocal_sap.valid & single_view(products.floodlit, cam).valid
    candidates = {"side_lit": side, "synthetic_aperture_illumination": single_view(products.floodlit, cam),
                  "scanned_confocal": single_view(scan.confocal["scanned"], cam),
                  "coded_confocal": single_view(products.confocal["normalized"], cam),
                  "coded_confocal_sap": products.confocal_sap}
    # What a reader sees: never-extracted margin pixels filled from their neighbours.
    shown = {name: filled(img) if isinstance(img, Estimate) else img for name, img in candidates.items()}
    scores = {name: ncc(img, truth.target_image, valid) for name, img in shown.items()}
    extra = [("side-lit (one projector)", side), ("scanned confocal", single_view(scan.confocal["scanned"], cam))]
    return scores, extra
