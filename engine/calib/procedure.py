"""The calibration procedure of paper section 4, through the device ports.

Nothing about the rig's geometry is taken on trust: the regions, homographies, aperture
positions and responses are measured from captures. What the procedure knows beforehand is
the rig's *design* (:class:`Layout`): frame formats, the number of mirrors, the reference
grid's size and pixel pitch, where the frame-id card is, and whether the views are seen
through one reflection.

The operator moves things between *stations*: ``devices_at(surface, depth_mm)`` returns the
``(projector, camera)`` ports once the diffuse screen (``surface="screen"``) or the checker
board (``"board"``, squares of ``board_square_mm``, its edges along the reference axes) stands
``depth_mm`` in front of the vergence point (on hardware it prompts; on the simulated bench
it builds the moved scene, ``engine.devices.sim_stations.simulated_stations``).

Steps (see docs/calibration.md):

1. dark and flood captures -> camera regions (the frame-id card excluded);
2. a Gray code on the card -> the coaxial map -> projector regions;
3. a Gray code on virtual projector 0, decoded in every virtual camera: each camera's
   homography to a provisional reference (projector 0's frame). The coaxial map is then refit
   as a full homography from the card plus projector 0 seen by its coaxial camera, and every
   projector's homography is its coaxial camera's mapped through it;
4. the reference frame is fixed as the rig defines it: the checker board at the vergence
   point gives metric axes (one reference pixel = ``ref_px_mm``); the vergence point (where
   every projector's region centre lands, by the mirrors' design) is the grid centre; of the
   board's eight symmetries the one is taken whose columns run with projector 0's frame
   columns and whose handedness is the views' (mirrored through one reflection);
5. plane + parallax: the screen (Gray code on projector 0) and the board at each further
   depth; the board's scale change gives ``Z``, the rank-1 displacements the aperture offsets;
6. radiometry: an exposure bracket of the board (camera response, Debevec) and a ramp of
   projector levels on the screen (projector response through the linearised camera).
"""

from __future__ import annotations

import itertools
from functools import partial

import numpy as np

from engine.calib.board import board_symmetries, corner_views, jacobian_at, scale_at
from engine.calib.coaxial import coaxial_map, patch_frames, projector_regions
from engine.calib.compare import compare_with_truth  # noqa: F401  (its home before the split)
from engine.calib.detections import (StationDetections, at_station, board_station, decoded_in,
                                     regions_anyway)
from engine.calib.shots import flat_frame, in_frame, shoot
from engine.calib.geometric import projector_from_camera
from engine.calib.graycode import decode_gray_code, gray_code_patterns
from engine.calib.heights import fit_centres, views_for_centres
from engine.calib.layout import Layout, layout_of_rig  # noqa: F401  (its home before the split)
from engine.calib.phaseshift import check_steps, decode_gray_and_phase, phase_calibration_patterns
from engine.calib.homography_fit import fit_homography, reprojection_errors
from engine.calib.parallax import fit_plane_parallax
from engine.calib.radiometry_stations import measure_radiometry
from engine.calib.regions import find_regions
from engine.calib.structure import Calibration, VirtualDevice
from engine.errors import SacError
from engine.geometry.homography import apply_homography, translation

SURFACES = ("screen", "board")
# the scatter of fitted heights on a flat rig (the demo bench: std 7 mm), see engine.calib.heights
HEIGHT_NOISE_MM = 10.0


def _region_centre(region_rc) -> np.ndarray:
    r0, c0, h, w = region_rc
    return np.array([c0 + (w - 1) / 2.0, r0 + (h - 1) / 2.0])


def _fit_cameras(code, camera_regions, proj_region_rc, *, names, ransac_px):
    """``cam_k_from_proj`` (full frames) for every camera region, and the fits."""
    T = translation(proj_region_rc[1], proj_region_rc[0])
    out = []
    for region, name in zip(camera_regions, names):
        fit = projector_from_camera(code, camera_region_rc=region, ransac_px=ransac_px, name=name)
        out.append((np.linalg.inv(T @ fit.H), fit))
    return out


def _code_captures(projector, camera, region_rc, fmt, ids, *, min_contrast, name, phase_steps=0):
    """Gray code on one projector region, decoded over the whole (first) camera frame; and
    the capture of its white frame (what the operator is shown). With ``phase_steps``
    fringes too, for sub-pixel coordinates (``engine.calib.phaseshift``)."""
    h, w = region_rc[2:]
    caps = shoot(projector, camera, in_frame(gray_code_patterns((h, w), dtype=fmt.dtype), region_rc, fmt), ids)
    if not phase_steps:
        return decode_gray_code(caps[:, 0], proj_shape_rc=(h, w), min_contrast=min_contrast, name=name), caps[-2, 0]
    fringes = shoot(projector, camera, in_frame(phase_calibration_patterns((h, w), steps=phase_steps,
                                                                           dtype=fmt.dtype), region_rc, fmt), ids)
    return decode_gray_and_phase(caps[:, 0], fringes[:, 0], proj_shape_rc=(h, w), steps=phase_steps,
                                 min_contrast=min_contrast, name=name), caps[-2, 0]


def _coaxial_points(code, proj_region_rc, cam_region_rc):
    """Correspondences (proj full-frame, cam full-frame) of a projector seen by its coaxial camera."""
    mask = np.zeros(code.valid.shape, bool)
    r0, c0, h, w = cam_region_rc
    mask[r0:r0 + h, c0:c0 + w] = True
    proj, cam, _ = code.centroids(mask=mask)
    return proj + [proj_region_rc[1], proj_region_rc[0]], cam


def _reference_from_board(board_from_prov, frame0_from_prov, vergence_prov, layout):
    """``ref_from_prov``: board mm -> reference pixels centred on the vergence point.

    Of the lattice's eight symmetries the one is kept whose reference columns run with
    projector 0's frame columns and whose handedness is the views' (one reflection: det < 0).
    """
    rows, cols = layout.ref_shape_rc
    scale = np.diag([1.0 / layout.ref_px_mm, 1.0 / layout.ref_px_mm, 1.0])
    want = -1.0 if layout.mirrored else 1.0
    best, best_score = None, -np.inf
    for D in board_symmetries():
        S = scale @ D @ board_from_prov
        c = apply_homography(S, vergence_prov[None])[0]
        S = translation((cols - 1) / 2.0 - c[0], (rows - 1) / 2.0 - c[1]) @ S
        J = jacobian_at(frame0_from_prov @ np.linalg.inv(S), ((cols - 1) / 2.0, (rows - 1) / 2.0))
        if np.sign(np.linalg.det(J)) != want:
            continue
        score = J[0, 0] / np.linalg.norm(J[:, 0])
        if score > best_score:
            best, best_score = S, score
    return best


def _ref_errors(summary: dict, frame_px_per_ref_px: float) -> dict:
    """A fit's figures plus its errors converted to reference pixels."""
    return {**summary, "mean_ref_px": summary["mean_px"] / frame_px_per_ref_px,
            "max_ref_px": summary["max_px"] / frame_px_per_ref_px}


def _coaxial_fit(projector, camera, layout, card_caps, code0, proj_regions, cam_regions, ids, *,
                 min_contrast, say):
    """The physical coaxial map ``cam_from_proj`` as a full homography, and its errors (cam px).

    Correspondences: the card's Gray code, projector 0's code seen by camera 0, and a code on
    each other corner projector seen by its coaxial camera, so that the fit spans the frame
    (from the card and one corner its perspective terms are loose).
    """
    pf = layout.projector_format
    card_p, (r0, c0, h, w) = layout.frame_id["projector_rc"], layout.frame_id["camera_rc"]
    card_code = decode_gray_code(card_caps[:, r0:r0 + h, c0:c0 + w], proj_shape_rc=tuple(card_p[2:]),
                                 min_contrast=min_contrast, name="frame-id card")
    cp, cc, _ = card_code.centroids()
    proj, cam = [cp + [card_p[1], card_p[0]]], [cc + [c0, r0]]
    for j in corner_views(len(cam_regions)):
        if j == 0:
            code = code0
        else:
            say(f"Gray code on projector P{j}, decoded in its coaxial camera")
            code, _ = _code_captures(projector, camera, proj_regions[j], pf, ids, min_contrast=min_contrast,
                                     name=f"P{j} code")
        p, c = _coaxial_points(code, proj_regions[j], cam_regions[j])
        proj.append(p)
        cam.append(c)
    proj, cam = np.concatenate(proj), np.concatenate(cam)
    fit = fit_homography(proj, cam, ransac_px=1.0, name="coaxial map")
    return fit, reprojection_errors(fit.H, proj[fit.inliers], cam[fit.inliers])


def _target_at_depth(board_from_prov_d, cam0_from_prov_d, ref_from_cam0, layout) -> np.ndarray:
    """``prov_from_target`` at a depth: the board in reference-pixel units, in the symmetry
    closest to the reference grid's own (the board was moved along the normal, not turned)."""
    best, out = -np.inf, None
    for D in board_symmetries():
        T = np.linalg.inv(np.diag([1.0 / layout.ref_px_mm] * 2 + [1.0]) @ D @ board_from_prov_d)
        trace = np.trace(jacobian_at(ref_from_cam0 @ cam0_from_prov_d @ T, (0.0, 0.0)))
        if trace > best:
            best, out = trace, T
    return out


def check_depths(depths_mm, *, name: str = "depths_mm",
                 focal_distance_mm: float | None = None) -> list[float]:
    """The further station depths (mm in front of the vergence point): 1..16 distinct
    finite numbers > 0 and, given the rig's focal distance, short of it (a board at or behind
    the devices cannot be seen); else one ``SacError`` naming ``name``."""
    from engine.storage.limits import MAX_CALIBRATION_DEPTHS, MAX_LENGTH_MM, check_numbers

    depths = check_numbers(np.atleast_1d(depths_mm).tolist(), name=name, unit="mm", positive=True,
                           high=MAX_LENGTH_MM, max_count=MAX_CALIBRATION_DEPTHS, distinct=True)
    if focal_distance_mm is not None and max(depths) >= 0.9 * focal_distance_mm:
        raise SacError(f"{name}: {max(depths):g} mm is at or beyond 90 % of the rig's focal "
                       f"distance {focal_distance_mm:.0f} mm (the board would touch the devices)")
    return depths


def stage_count(layout: Layout, *, depths_mm, radiometry: bool = True) -> int:
    """How many stages :func:`calibrate` announces through ``progress`` (for counts and ETA)."""
    corners = len(corner_views(layout.views))
    return 4 + (corners - 1) + 2 * len(np.atleast_1d(depths_mm)) + (2 if radiometry else 0)


def calibrate(devices_at, layout: Layout, *, depths_mm=(40.0, 80.0), board_square_mm: float = 5.0,
              min_contrast: int = 8, ransac_px: float = 2.0, exposure_stops=(-3, -2, -1, 0, 1, 2, 3),
              ramp_levels: int = 17, radiometry: bool = True, code_regions=None,
              fit_heights: bool = True, phase_steps: int = 0, progress=None) -> Calibration:
    """Measure a rig's calibration from captures (paper section 4, see the module docstring).

    Parameters
    ----------
    devices_at : ``(surface, depth_mm) -> (projector, camera)``, opened ports with the screen
        or the board ``depth_mm`` in front of the vergence point.
    layout : the rig's design (:func:`layout_of_rig`).
    depths_mm : further screen/board positions for plane + parallax (one or more, > 0).
    board_square_mm : the checker board's square size.
    min_contrast : Gray-code bit contrast, in camera codes.
    exposure_stops : the camera bracket, in stops around the camera's current exposure.
    ramp_levels : projector levels of the response ramp.
    radiometry : measure the responses (else none are stored: linear up to the white level).
    code_regions : projector regions the Gray codes are put on; None: the measured ones. A
        plan written ahead of the captures (``sac plan --calibration``) uses the design's
        (``layout.projector_regions``), so that every frame is known before anything is seen;
        the regions and homographies are measured from the captures all the same.
    fit_heights : fit every device's height from the homologies between the views at the
        further depths (``engine.calib.heights``); kept when their spread stands out of the
        measurement's scatter, else every centre stays on one aperture plane.
    phase_steps : 0, or N >= 3: the Gray code on projector 0 at every further depth is followed
        by N-step fringes along its columns and rows, and the homographies of the parallax
        step are fitted to the sub-pixel phase coordinates (the coarse Gray bits pick the
        period: ``engine.calib.phaseshift.decode_gray_and_phase``). Measured
        (``bench/bench_phase_calibration.py``, demo): at 80 mm rms 0.134 -> 0.028 projector
        px (the Gray-code centroids carry a scale bias there), at the reference plane the
        centroids are better (0.013 vs 0.023), so the reference homographies keep them. Off
        by default: a plan written ahead (``sac plan --calibration``) records no fringes.
    progress : optional ``callable(str)`` told of each step.

    Returns
    -------
    Calibration with ``source="measured"`` and ``errors`` per device (``mean_ref_px`` etc.),
    plus ``coaxial``, ``reference``, ``parallax`` and ``radiometry`` figures.
    """
    say = progress or (lambda message: None)
    if phase_steps:
        check_steps(phase_steps)  # before any capture
    depths = check_depths(depths_mm)
    pf, cf = layout.projector_format, layout.camera_format
    if pf.count != 1 or cf.count != 1:
        raise SacError("the procedure drives one physical projector and one camera (a mirror array)")
    ids = itertools.count(1_000_001)
    V = layout.views
    card_p, card_c = layout.frame_id["projector_rc"], layout.frame_id["camera_rc"]
    errors: dict = {}

    # 1-3. regions: dark / flood, the coaxial map on the card, every camera from P0's code --
    def screen_at_vergence(projector, camera):
        say("screen at the vergence point: dark and flood captures, camera regions")
        black, flood = shoot(projector, camera, np.concatenate([flat_frame(pf, 0), flat_frame(pf, pf.max_value)]), ids)[:, 0]
        seen = partial(StationDetections, "screen", 0.0, flood, V)
        try:
            regions = find_regions(flood, black, expected=V, exclude_rc=[card_c], name="camera")
        except SacError as exc:
            return None, seen(regions_anyway(flood, black, card_c), error=str(exc))
        try:
            say("Gray code on the frame-id card: coaxial map, projector regions")
            card_caps = shoot(projector, camera, patch_frames(card_p, frame_shape_rc=pf.shape_rc, dtype=pf.dtype)[:, None], ids)[:, 0]
            H_sim, card_fig = coaxial_map(card_caps, patch_rc=card_p, camera_rc=card_c,
                                          min_contrast=min_contrast, name="frame-id card")
            proj_regions = projector_regions(regions, H_sim, proj_shape_rc=pf.shape_rc)
            say("Gray code on projector P0, decoded in every camera")
            coded = proj_regions if code_regions is None else [tuple(r) for r in code_regions]
            code0, _ = _code_captures(projector, camera, coded[0], pf, ids, min_contrast=min_contrast,
                                      name="P0 code")
        except SacError as exc:
            return None, seen(tuple(regions), error=str(exc))
        return ((black, regions, card_caps, card_fig, proj_regions, coded, code0),
                seen(tuple(regions), **decoded_in(code0.valid, regions)))

    black, cam_regions, card_caps, card_fig, proj_regions, coded, code0 = at_station(
        devices_at, "screen", 0.0, screen_at_vergence)
    projector, camera = devices_at("screen", 0.0)
    p0 = coded[0]
    cams = _fit_cameras(code0, cam_regions, p0, names=[f"C{k} (P0 code)" for k in range(V)], ransac_px=ransac_px)
    cam_from_prov = [H for H, _ in cams]  # provisional reference: projector 0's full frame
    coax, coax_err = _coaxial_fit(projector, camera, layout, card_caps, code0, coded, cam_regions, ids,
                                  min_contrast=min_contrast, say=say)
    proj_from_prov = [np.linalg.inv(coax.H) @ H for H in cam_from_prov]

    # 4. the reference frame: the board at the vergence point ------------------------------
    say("checker board at the vergence point: the reference grid")
    board_from_prov, board_fig = at_station(devices_at, "board", 0.0, partial(
        board_station, pf=pf, ids=ids, depth_mm=0.0, regions=cam_regions,
        cam_from_prov=cam_from_prov, square_mm=board_square_mm, name=""))
    # by the mirrors' design every projector region's centre lands on the vergence point;
    # projector 0's frame is the provisional reference, so its centre is measured directly
    vergence = _region_centre(proj_regions[0])
    ref_from_prov = _reference_from_board(board_from_prov, proj_from_prov[0], vergence, layout)
    prov_from_ref = np.linalg.inv(ref_from_prov)
    cam_H = [H @ prov_from_ref for H in cam_from_prov]
    proj_H = [H @ prov_from_ref for H in proj_from_prov]
    centre = (np.array(layout.ref_shape_rc[::-1], float) - 1) / 2.0
    for k, (_, fit) in enumerate(cams):  # the Gray-code fits' errors are in P0's pixels
        errors[f"C{k}"] = _ref_errors(fit.summary(), scale_at(prov_from_ref, centre))
    for j in range(V):  # a projector's error is its camera's plus the coaxial map's
        e, kc = errors[f"C{j}"], scale_at(cam_H[j], centre)
        errors[f"P{j}"] = {"via": f"C{j} and the coaxial map",
                           "mean_ref_px": e["mean_ref_px"] + float(coax_err.mean()) / kc,
                           "max_ref_px": e["max_ref_px"] + float(coax_err.max()) / kc}
    errors["coaxial"] = {**coax.summary(), "card_similarity": card_fig}
    errors["reference"] = {"board": board_fig, "vergence_prov_cr": vergence.tolist()}

    # 5. plane + parallax --------------------------------------------------------------------
    Hd, cam_at = [], []
    for d in depths:
        def screen_at_depth(projector, camera, d=d):
            say(f"screen at {d:g} mm: Gray code on P0")
            code, white = _code_captures(projector, camera, p0, pf, ids, min_contrast=min_contrast,
                                         name=f"P0 code at {d:g} mm", phase_steps=phase_steps)
            seen = partial(StationDetections, "screen", d, white, V, tuple(cam_regions),
                           **decoded_in(code.valid, cam_regions))
            try:
                return [H for H, _ in _fit_cameras(code, cam_regions, p0, ransac_px=ransac_px,
                                                   names=[f"C{k} at {d:g} mm" for k in range(V)])], seen()
            except SacError as exc:
                return None, seen(error=str(exc))

        cam_d = at_station(devices_at, "screen", d, screen_at_depth)
        say(f"checker board at {d:g} mm")
        board_d, _ = at_station(devices_at, "board", d, partial(  # board mm from P0's frame at d
            board_station, pf=pf, ids=ids, depth_mm=d, regions=cam_regions, cam_from_prov=cam_d,
            square_mm=board_square_mm, name=f"at {d:g} mm"))
        prov_d = _target_at_depth(board_d, cam_d[0], np.linalg.inv(cam_H[0]), layout)
        Hd.append([H @ prov_d for H in cam_d])
        cam_at.append(cam_d)
    pts = apply_homography(np.linalg.inv(Hd[0][0]), np.array(
        [[cam_regions[0][1] + f * cam_regions[0][3], cam_regions[0][0] + g * cam_regions[0][2]]
         for f in (0.25, 0.5, 0.75) for g in (0.25, 0.5, 0.75)]))
    pfit = fit_plane_parallax(np.array(cam_H), np.array(Hd), depths, points_cr=pts, target_on_ref_grid=True)
    errors["parallax"] = {"focal_distance_mm": pfit.focal_distance_mm, "residual_px": pfit.residual_px,
                          "rank1_ratio": pfit.rank1_ratio, "depths_mm": depths,
                          "translation_aperture_ref_px": pfit.aperture_ref_px.tolist()}
    apertures = pfit.aperture_ref_px  # coaxial: projector k shares camera k's centre
    heights = [None] * V
    if fit_heights:
        px = layout.ref_px_mm
        cfit = fit_centres(*views_for_centres(cam_H, cam_at, ref_from_prov, [d / px for d in depths],
                                              ref_shape_rc=layout.ref_shape_rc),
                           init_cr=pfit.offsets_px + centre, height_px=pfit.focal_distance_mm / px,
                           centre_cr=centre, height_noise_px=HEIGHT_NOISE_MM / px)
        errors["parallax"]["heights"] = {"rms_ref_px": cfit.rms_px, "shrink": cfit.shrink,
                                         "raw_heights_mm": (cfit.raw_heights_px * px).tolist()}
        if not cfit.flat:
            apertures = cfit.centres_px[:, :2]
            heights = [float(h * px) for h in cfit.centres_px[:, 2]]

    # 6. radiometry ---------------------------------------------------------------------------
    radio = {}
    if radiometry:
        radio, errors["radiometry"] = measure_radiometry(devices_at, layout, cam_regions, black, ids,
                                                         exposure_stops=exposure_stops,
                                                         ramp_levels=ramp_levels, say=say)
    projectors = tuple(VirtualDevice(f"P{j}", 0, tuple(proj_regions[j]), proj_H[j], apertures[j],
                                     height_mm=heights[j]) for j in range(V))
    cameras = tuple(VirtualDevice(f"C{k}", 0, tuple(cam_regions[k]), cam_H[k], apertures[k], k,
                                  height_mm=heights[k]) for k in range(V))
    return Calibration(rig_name=layout.rig_name, ref_shape_rc=tuple(layout.ref_shape_rc),
                       ref_px_mm=layout.ref_px_mm, focal_distance_mm=pfit.focal_distance_mm,
                       projectors=projectors, cameras=cameras, projector_format=pf, camera_format=cf,
                       source="measured", errors=errors, radiometry=radio, frame_id=dict(layout.frame_id))
