"""An acquisition plan: the ordered steps to show and capture, the pattern parameters and the
focal plane the trials are composed for.

The plan holds no frames and not even a list of steps: step ``i`` is computed on demand, so a
1000-trial acquisition takes the same memory as a 10-trial one. The projector frame of a step
comes from a callable ``frame_for_step(step) -> (count, rows, cols)`` that the caller supplies
(the pattern engine's compose function), so the plan stays JSON-ready.

Order: the optional ``dark`` step (every projector off), the optional ``floodlit`` step (every
projector fully on), the optional ``coaxial`` probe (only the projector coaxial with the central
camera on, for its measured coaxial share) or one probe per listed virtual projector (each
camera coaxial with it then has its own measured share), then ``trials`` coded trials.

The focal plane (depth, tilt) is the plan's own field, ``Plan.focal_plane``: every writer builds
it with :meth:`Plan.for_patterns` and every reader (the sequencer's frames, the live listener,
``sac reconstruct``, the sweep, the GUI's session browser) takes it from there. Sessions written
before it was a field kept it in the pattern parameters; :meth:`Plan.from_dict` reads those
once, here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Iterator

from engine.errors import SacError
from engine.geometry.plane_induced import FocalPlane, pop_focal_plane

KINDS = ("dark", "floodlit", "coaxial", "coaxial_pattern", "trial")
PLAN_SCHEMA = "sac-plan"
#: DLP bit-plane orders a plan may name (their tables: ``engine.projection.dlp.ORDERS``).
DLP_ORDERS = ("dlpc350", "dlpc900", "rgb")
FOCAL_FIELDS = ("depth_mm", "tilt_rows_deg", "tilt_cols_deg")  # as the plan records its focal plane
# pattern parameters that held the focal plane before it was the plan's field
OLD_FOCAL_PARAMS = ("depth_mm", "tilt_deg")


def _coaxial_field(value):
    """The plan's ``coaxial`` as read from JSON: a bool, or a list of projector indices."""
    if isinstance(value, list):
        return tuple(value)
    if not isinstance(value, bool):
        raise SacError(f"plan: 'coaxial' must be true/false or a list of virtual projector "
                       f"indices, got {value!r}")
    return value


@dataclass(frozen=True)
class Step:
    """One show-and-capture step.

    Attributes
    ----------
    index : position in the plan, from 0.
    kind : "dark" | "floodlit" | "coaxial" | "coaxial_pattern" | "trial".
    trial : the trial number for ``kind == "trial"``, else None.
    frame_id : the id stamped into the projector frame (``index mod 2 ** id_bits``).
    projector : the virtual projector a per-projector coaxial probe lights, else None.
    """

    index: int
    kind: str
    trial: int | None
    frame_id: int
    projector: int | None = None

    @property
    def name(self) -> str:
        """File stem of the step's frames: ``000003_trial_0001``, ``000000_floodlit``,
        ``000002_coaxial_proj05`` (the probe of virtual projector 5)."""
        stem = f"{self.index:06d}_{self.kind}"
        if self.projector is not None:
            return f"{stem}_proj{self.projector:02d}"
        return stem if self.trial is None else f"{stem}_{self.trial:04d}"

    def to_dict(self) -> dict:
        data = {"index": self.index, "kind": self.kind, "trial": self.trial,
                "frame_id": self.frame_id}
        if self.projector is not None:
            data["projector"] = self.projector
        return data


@dataclass(frozen=True)
class Plan:
    """The steps of an acquisition, computed on demand.

    Attributes
    ----------
    trials : number of coded trials.
    pattern : JSON-ready pattern parameters (kind, tile_px, margin_px, seed ...).
    dark, floodlit : whether those steps come before the trials.
    coaxial : False (no probe), True (one probe: the projector coaxial with the central
        camera) or a tuple of virtual projector indices, one probe step each, in that order.
    coaxial_blur : with projector indices, each probe is followed by a "coaxial_pattern" step:
        that projector lit with trial 0's pattern.
    id_bits : bits of the frame-id code (ids wrap modulo ``2 ** id_bits``).
    dlp : None (one projector frame per step), or ``{"order": NAME}`` when a DLP in
        pattern-sequence mode plays the steps as bit-planes, 24 per packed frame: step i is
        bit-plane ``i mod 24`` of frame ``i // 24`` (``engine.projection.dlp``).
    focal_plane : the plane the trials are composed for (depth in front of the reference
        plane, tilts), read by every path that shows or reconstructs them.
    """

    trials: int
    pattern: dict = field(default_factory=dict)
    dark: bool = False
    floodlit: bool = True
    coaxial: bool | tuple[int, ...] = False
    id_bits: int = 10
    dlp: dict | None = None
    focal_plane: FocalPlane = FocalPlane()
    coaxial_blur: bool = False

    @staticmethod
    def for_patterns(patterns, *, focal_plane: FocalPlane = FocalPlane(), dark: bool = False,
                     floodlit: bool = True, coaxial: bool | tuple[int, ...] = False, id_bits: int = 10,
                     dlp: dict | None = None, coaxial_blur: bool = False) -> "Plan":
        """The plan of a pattern sequence (one trial per pattern, its ``params`` recorded)
        composed for ``focal_plane``."""
        return Plan(len(patterns), dict(patterns.params), dark, floodlit, coaxial, id_bits, dlp,
                    focal_plane, coaxial_blur)

    def __post_init__(self):
        if not isinstance(self.trials, int) or self.trials < 0:
            raise SacError(f"trials must be a non-negative integer, got {self.trials!r}")
        if len(self) == 0:
            raise SacError("the plan has no steps: give trials >= 1 or a floodlit/dark step")
        if not isinstance(self.id_bits, int) or not 1 <= self.id_bits <= 24:
            raise SacError(f"id_bits must be an integer in 1..24, got {self.id_bits!r}")
        try:
            json.dumps(self.pattern, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise SacError(f"pattern parameters must be JSON-ready: {exc}") from None
        if self.dlp is not None and (not isinstance(self.dlp, dict) or set(self.dlp) != {"order"}
                                     or self.dlp["order"] not in DLP_ORDERS):
            raise SacError(f"plan: 'dlp' must be {{\"order\": one of {', '.join(DLP_ORDERS)}}}, "
                           f"got {self.dlp!r}")
        coaxial = self.coaxial
        if not isinstance(coaxial, bool) and not (
                isinstance(coaxial, tuple) and coaxial and len(set(coaxial)) == len(coaxial)
                and all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < 4096
                        for j in coaxial)):
            raise SacError(f"plan: 'coaxial' must be true/false or a list of distinct virtual "
                           f"projector indices, got {coaxial!r}")
        if not isinstance(self.coaxial_blur, bool) or (self.coaxial_blur and isinstance(coaxial, bool)):
            raise SacError("plan: 'coaxial_blur' (a patterned probe after each projector's probe) "
                           "needs 'coaxial' to list the virtual projectors")
        if set(OLD_FOCAL_PARAMS) & set(self.pattern):
            raise SacError("the focal plane is the plan's focal_plane, not a pattern parameter")
        plane = self.focal_plane
        # a FocalPlane checks its own depth and tilts when it is made
        if not isinstance(plane, FocalPlane) or plane.pivot_cr is not None:
            raise SacError(f"focal_plane must be a FocalPlane (tilted about the grid centre), "
                           f"got {plane!r}")

    @property
    def _head(self) -> tuple[tuple[str, int | None], ...]:
        """(kind, projector) of the steps before the trials."""
        probes = (((("coaxial", None),) if self.coaxial else ())
                  if isinstance(self.coaxial, bool) else
                tuple(step for j in self.coaxial for step in
                      (("coaxial", j),) + ((("coaxial_pattern", j),) if self.coaxial_blur else ())))
        return ((("dark", None),) if self.dark else ()) + \
            ((("floodlit", None),) if self.floodlit else ()) + probes

    @property
    def head_count(self) -> int:
        """Steps before the trials."""
        return len(self._head)

    def __len__(self) -> int:
        return len(self._head) + self.trials

    def step(self, index: int) -> Step:
        """Step ``index`` (0 <= index < len(plan))."""
        if not 0 <= index < len(self):
            raise SacError(f"step {index} is outside the plan's {len(self)} steps")
        head = self._head
        fid = index % (2 ** self.id_bits)
        if index < len(head):
            kind, projector = head[index]
            return Step(index, kind, None, fid, projector)
        return Step(index, "trial", index - len(head), fid)

    def steps(self, start: int = 0) -> Iterator[Step]:
        """Iterate the steps from ``start`` on, one at a time."""
        for i in range(start, len(self)):
            yield self.step(i)

    def summary(self) -> dict:
        """Counts per kind, as written in a session manifest."""
        counts = {}
        for kind, _ in self._head:
            counts[kind] = counts.get(kind, 0) + 1
        counts["trial"] = self.trials
        return {"steps": len(self), "counts": counts}

    def to_dict(self) -> dict:
        data = {"schema": PLAN_SCHEMA, "trials": self.trials, "dark": self.dark,
                "floodlit": self.floodlit,
                "coaxial": self.coaxial if isinstance(self.coaxial, bool) else list(self.coaxial),
                "id_bits": self.id_bits,
                "pattern": self.pattern,
                "focal_plane": self.focal_plane.to_dict(),
                **self.summary()}
        if self.dlp is not None:
            data["dlp"] = dict(self.dlp)
        if self.coaxial_blur:
            data["coaxial_blur"] = True
        return data

    @staticmethod
    def from_dict(data: dict) -> "Plan":
        if not isinstance(data, dict) or data.get("schema") != PLAN_SCHEMA:
            raise SacError(f"plan: field 'schema' must be {PLAN_SCHEMA!r}")
        known = {"schema", "trials", "dark", "floodlit", "coaxial", "id_bits", "pattern",
                 "steps", "counts", "dlp", "focal_plane", "coaxial_blur"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SacError(f"plan has unknown field(s) {', '.join(map(repr, unknown))}")
        try:
            pattern = dict(data.get("pattern", {}))
            if "focal_plane" in data:
                focal = data["focal_plane"]
                if not isinstance(focal, dict) or not set(focal) <= set(FOCAL_FIELDS):
                    raise SacError(f"plan: focal_plane must hold {', '.join(FOCAL_FIELDS)}, "
                                   f"got {focal!r}")
                try:
                    plane = FocalPlane(*(float(focal.get(k, 0.0)) for k in FOCAL_FIELDS))
                except (SacError, TypeError, ValueError) as exc:
                    raise SacError(f"plan: focal_plane: {exc}") from None
            else:  # written before the plan had a focal plane: it was in the pattern parameters
                plane = pop_focal_plane(pattern)
            plan = Plan(int(data["trials"]), pattern,
                        bool(data.get("dark", False)), bool(data.get("floodlit", True)),
                        _coaxial_field(data.get("coaxial", False)), int(data.get("id_bits", 10)),
                        data.get("dlp"), plane, data.get("coaxial_blur", False))
        except KeyError as exc:
            raise SacError(f"plan is missing field {exc.args[0]!r}") from None
        except (TypeError, ValueError) as exc:
            raise SacError(f"plan has a malformed field: {exc}") from None
        if "steps" in data and data["steps"] != len(plan):
            raise SacError(f"plan says {data['steps']} steps but its fields give {len(plan)}")
        return plan
