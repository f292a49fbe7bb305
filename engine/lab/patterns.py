"""Pattern settings as the operator edits them, and the quality figures shown beside them."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from functools import lru_cache

from engine.errors import SacError
from engine.patterns import FAMILIES, PatternSequence, generate, metrics

# Families that make sense for a confocal acquisition (flood/dark/mask are single frames).
ACQUISITION_FAMILIES = tuple(f for f in FAMILIES if f not in ("flood", "dark", "mask"))


@dataclass(frozen=True)
class PatternSettings:
    """What the pattern panel holds; ``build`` turns it into a ``PatternSequence``.

    family : one of ``ACQUISITION_FAMILIES``.
    trials : N (None: the family's own count).
    tile_px, margin_px : tile side and the margin removed on each side for extraction.
    fill : lit fraction per trial (random families).
    seed : pattern seed.
    """

    family: str = "permuted"
    trials: int | None = 8
    tile_px: int = 16
    margin_px: int = 2
    fill: float = 0.5
    seed: int = 0

    def build(self, shape_rc: tuple[int, int]) -> PatternSequence:
        """The sequence on a reference grid of ``shape_rc`` (``SacError`` for bad settings).

        The last few are kept: the figures are computed when the operator edits the settings
        and the same sequence then drives the acquisition (a large design takes a while).
        """
        return _build(self, tuple(int(n) for n in shape_rc))

    def _generate(self, shape_rc: tuple[int, int]) -> PatternSequence:
        if self.family not in ACQUISITION_FAMILIES:
            raise SacError(f"pattern family {self.family!r} cannot drive an acquisition "
                           f"(expected one of {', '.join(ACQUISITION_FAMILIES)})")
        return generate(self.family, shape_rc=shape_rc, trials=self.trials, tile_px=self.tile_px,
                        margin_px=self.margin_px, fill=self.fill, seed=self.seed)

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(data: dict) -> "PatternSettings":
        """Settings from a (possibly stale) saved dict; unknown or malformed fields fall back."""
        base = PatternSettings()
        if not isinstance(data, dict):
            return base
        changes = {}
        for name, default in asdict(base).items():
            if name not in data:
                continue
            value = data[name]
            try:
                if name == "family":
                    value = str(value)
                elif name == "fill":
                    value = float(value)
                elif name == "trials" and value is None:
                    pass
                else:
                    value = int(value)
            except (TypeError, ValueError):
                continue
            changes[name] = value
        return replace(base, **changes)


@lru_cache(maxsize=4)
def _build(settings: PatternSettings, shape_rc: tuple[int, int]) -> PatternSequence:
    return settings._generate(shape_rc)


def pattern_summary(sequence: PatternSequence, *, below_k: int = 4) -> dict:
    """The quality figures of ``sequence`` (``engine.patterns.metrics``), JSON-ready."""
    return metrics(sequence).summary(below_k=below_k)


def summary_lines(summary: dict) -> list[str]:
    """The figures as short ``name: value`` lines for a label."""
    lines = []
    for key, value in summary.items():
        lines.append(f"{key}: {value:.3g}" if isinstance(value, float) else f"{key}: {value}")
    return lines
