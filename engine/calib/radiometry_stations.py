"""Step 6 of the calibration procedure (``engine.calib.procedure``): the camera response from
an exposure bracket of the floodlit board and the projector response from a ramp of levels on
the screen, each station reviewed by the operator like the geometric ones
(``engine.calib.detections``: the median level and the clipped share of every region)."""

from __future__ import annotations

from functools import partial

import numpy as np

from engine.calib.detections import StationDetections, at_station, levels_in
from engine.calib.radiometric import (camera_response_from_brackets, linearise,
                                      projector_ramp_levels, projector_response_from_ramp)
from engine.calib.shots import flat_frame, shoot


def measure_radiometry(devices_at, layout, camera_regions, black, ids, *,
                       exposure_stops=(-3, -2, -1, 0, 1, 2, 3), ramp_levels: int = 17, say=None):
    """Camera response from an exposure bracket of the floodlit board, projector response
    from a ramp of levels on the screen seen through the linearised camera.

    ``black`` is the camera's dark frame (rows, cols): its median inside the regions is the
    sensor's black level. Returns (``Calibration.radiometry`` dict, figures).
    """
    say = say or (lambda message: None)
    pf, cf = layout.projector_format, layout.camera_format
    inside = np.zeros(cf.shape_rc, bool)
    for r0, c0, h, w in camera_regions:
        inside[r0:r0 + h, c0:c0 + w] = True
    black_level = float(np.median(np.asarray(black)[inside]))
    base = float(devices_at("board", 0.0)[1].exposure_s)
    times = [base * 2.0 ** s for s in exposure_stops]
    middle = int(np.argmin(np.abs(np.asarray(exposure_stops, float))))
    seen = partial(StationDetections, expected_regions=layout.views, regions=tuple(camera_regions))

    def bracket(projector, camera):
        say("checker board at the vergence point: exposure bracket")
        images = []
        try:
            for t in times:
                camera.exposure_s = t
                images.append(shoot(projector, camera, flat_frame(pf, pf.max_value), ids)[0, 0])
        finally:
            camera.exposure_s = base
        return images, seen("board", 0.0, images[middle],
                            **levels_in(images[middle], camera_regions, white_level=cf.saturation_level))

    def ramp(projector, camera):
        say("screen at the vergence point: projector ramp")
        caps = shoot(projector, camera, np.stack([flat_frame(pf, v)[0] for v in levels]), ids)[:, 0]
        return caps, seen("screen", 0.0, caps[-1],
                          **levels_in(caps[-1], camera_regions, white_level=cf.saturation_level))

    images = at_station(devices_at, "board", 0.0, bracket)
    # the mirrors' views only: the dark surround would outweigh the mid-tones
    r0, c0 = (min(r[i] for r in camera_regions) for i in (0, 1))
    r1 = max(r[0] + r[2] for r in camera_regions)
    c1 = max(r[1] + r[3] for r in camera_regions)
    response = camera_response_from_brackets([im[r0:r1, c0:c1] for im in images], times,
                                             white_level=cf.white_level, black_level=black_level,
                                             name="camera bracket")
    levels = projector_ramp_levels(ramp_levels, dtype=pf.dtype)
    caps = at_station(devices_at, "screen", 0.0, ramp)
    light = np.array([linearise(c, response)[inside].mean() for c in caps])
    proj = projector_response_from_ramp(levels, light, name="projector ramp")
    figures = {"black_level": black_level, "exposure_s": times,
               "camera_mid_code_light": float(np.interp(0.5 * (cf.saturation_level + black_level),
                                                        response.codes, response.linear[:, 0])),
               "projector_half_level_light": float(np.interp(0.5 * np.iinfo(pf.dtype).max,
                                                             proj.codes, proj.linear[:, 0]))}
    return {"camera": response.to_json(), "projector": proj.to_json()}, figures
