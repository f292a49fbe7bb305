"""The projector's radiometric response as a bench file states it (``projector.response``).

A bench file may say how the projector turns codes into light, for a projector whose picture
mode is known to be linear, a gamma, or a table measured with a photometer::

    "response": "linear"
    "response": {"gamma": 2.2}
    "response": {"codes": [0, 64, 128, 192, 255], "linear": [0, 0.05, 0.22, 0.53, 1]}

(light relative to the projector's full white, codes in the projector's own range). When
given it wins over the calibration's measured projector response (``radiometry.projector``)
wherever the response is applied: the bench says what the projector is set to now, and a
picture mode changed since calibration is the usual reason to state it. Left out (or null),
the calibration's response is used. See docs/bench.md.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from engine.errors import SacError
from engine.storage.fields import Fields

MAX_GAMMA = 10.0


def check_response(value, *, prefix: str = "projector.response"):
    """The JSON value of a ``response`` field, validated (``SacError`` naming the field)."""
    if value == "linear":
        return "linear"
    if isinstance(value, str) or not isinstance(value, dict):
        raise SacError(f"field '{prefix}' must be \"linear\", {{\"gamma\": G}} or "
                       f"{{\"codes\": [...], \"linear\": [...]}}, got {value!r}")
    if "gamma" in value:
        f = Fields(value, prefix, known={"gamma"})
        return {"gamma": f.number("gamma", positive=True, high=MAX_GAMMA)}
    f = Fields(value, prefix, known={"codes", "linear"})
    codes, light = (f.raw(key) for key in ("codes", "linear"))
    for key, seq in (("codes", codes), ("linear", light)):
        if (not isinstance(seq, list) or len(seq) < 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in seq)
                or not np.all(np.isfinite(np.asarray(seq, float)))):
            raise SacError(f"field '{prefix}.{key}' must be a list of at least 2 finite numbers")
    if len(codes) != len(light):
        raise SacError(f"field '{prefix}.linear' has {len(light)} values for {len(codes)} codes")
    if np.any(np.diff(codes) <= 0) or codes[0] < 0:
        raise SacError(f"field '{prefix}.codes' must be increasing codes >= 0")
    if np.any(np.diff(light) < 0) or not light[-1] > light[0]:
        raise SacError(f"field '{prefix}.linear' must not decrease and must rise overall")
    return {"codes": [float(c) for c in codes], "linear": [float(v) for v in light]}


def response_of_bench(value, *, max_code: int):
    """The ``Response`` a checked ``response`` value means for a projector whose codes go up to
    ``max_code``; None for "linear" (nothing to undo)."""
    from engine.calib.radiometric import Response, gamma_response

    if value == "linear":
        return None
    if "gamma" in value:
        return gamma_response(value["gamma"], max_code=max_code)
    codes = np.asarray(value["codes"], float)
    if codes[-1] > max_code:
        raise SacError(f"field 'projector.response.codes' goes to {codes[-1]:g}, beyond the "
                       f"projector's top code {max_code}")
    light = np.asarray(value["linear"], float)
    light = (light - light[0]) / (light[-1] - light[0])  # 0 at the lowest code, 1 at the top
    return Response("bench-table", codes, light[:, None], int(max_code))


def with_bench_response(calibration, spec):
    """``calibration`` with the projector response the bench ``spec`` states (if any) in
    ``radiometry["projector"]``; unchanged when ``spec`` is None or states none (the
    calibration's own response stands)."""
    value = None if spec is None else spec.projector.settings.get("response")
    if value is None or calibration is None:
        return calibration
    radiometry = dict(calibration.radiometry)
    response = response_of_bench(value, max_code=int(np.iinfo(calibration.projector_format.dtype).max))
    if response is None:
        radiometry.pop("projector", None)
    else:
        radiometry["projector"] = response.to_json()
    radiometry["projector_source"] = f"bench {spec.name!r}"
    return replace(calibration, radiometry=radiometry)
