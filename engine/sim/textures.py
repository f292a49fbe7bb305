"""Procedural RGBA textures for scene objects (deterministic per seed).

Each function returns ``(albedo, alpha)``: albedo (rows, cols, 3) float32 in [0, 1] and alpha
(rows, cols) float32 in [0, 1] (coverage), for a patch of ``size_mm`` sampled at ``texel_mm``.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.errors import SacError
from engine.storage.fields import Fields


MAX_TEXELS = 16_000_000  # 64 MB of float32 albedo per channel: far beyond any bench scene


def _grid(size_mm, texel_mm):
    rows = max(2, int(round(size_mm[0] / texel_mm)))
    cols = max(2, int(round(size_mm[1] / texel_mm)))
    if rows * cols > MAX_TEXELS:
        raise SacError(f"a texture of {size_mm[0]:g} x {size_mm[1]:g} mm at {texel_mm:g} mm per "
                       f"texel needs {rows * cols / 1e6:.0f} M texels (at most "
                       f"{MAX_TEXELS / 1e6:.0f} M); make the object smaller")
    return rows, cols


def _rgb(value) -> np.ndarray:
    value = np.atleast_1d(np.asarray(value, np.float32))
    return np.repeat(value, 3) if value.size == 1 else value[:3]


def _noise(shape, rng, *, scale_px: float, amount: float) -> np.ndarray:
    field = rng.standard_normal(shape).astype(np.float32)
    field = cv2.GaussianBlur(field, (0, 0), max(scale_px, 0.5))
    field /= field.std() + 1e-9
    return 1.0 + amount * field


def constant(size_mm, texel_mm, *, albedo=0.8, **_):
    rows, cols = _grid(size_mm, texel_mm)
    return np.broadcast_to(_rgb(albedo), (rows, cols, 3)).copy(), np.ones((rows, cols), np.float32)


def leaves(size_mm, texel_mm, *, seed=0, coverage=0.45, albedo=(0.12, 0.42, 0.1), leaf_mm=14.0, **_):
    """Foliage: overlapping elliptical leaves until ``coverage`` of the patch is covered."""
    rng = np.random.default_rng(seed)
    rows, cols = _grid(size_mm, texel_mm)
    alpha = np.zeros((rows, cols), np.uint8)
    leaf_px = leaf_mm / texel_mm
    # The covered sum is updated inside each leaf's bounding box only: the same stopping
    # point as taking alpha.mean() every leaf, without 10000 passes over a large texture.
    covered, target = 0, coverage * 255.0 * rows * cols
    for _ in range(10000):
        if covered >= target:
            break
        centre = (int(rng.uniform(0, cols)), int(rng.uniform(0, rows)))
        axes = (int(leaf_px * rng.uniform(0.5, 1.0)), int(leaf_px * rng.uniform(0.2, 0.4)))
        reach = max(axes) + 2
        box = (slice(max(centre[1] - reach, 0), centre[1] + reach + 1),
               slice(max(centre[0] - reach, 0), centre[0] + reach + 1))
        before = int(alpha[box].sum(dtype=np.int64))
        cv2.ellipse(alpha, centre, axes, float(rng.uniform(0, 180)), 0, 360, 255, -1, cv2.LINE_AA)
        covered += int(alpha[box].sum(dtype=np.int64)) - before
    shade = _noise((rows, cols), rng, scale_px=leaf_px / 3, amount=0.15)
    albedo_img = np.clip(_rgb(albedo)[None, None, :] * shade[..., None], 0, 1)
    return albedo_img.astype(np.float32), alpha.astype(np.float32) / 255.0


def soldier(size_mm, texel_mm, *, part="body", albedo=(0.55, 0.5, 0.35), **_):
    """A toy soldier's silhouette: ``part="body"`` (head, chest, legs) or ``"arms"``."""
    rows, cols = _grid(size_mm, texel_mm)
    alpha = np.zeros((rows, cols), np.uint8)
    albedo_img = np.empty((rows, cols, 3), np.float32)
    albedo_img[:] = _rgb(albedo)
    s = min(rows, cols) / 100.0

    def pt(x, y):
        return int(cols / 2 + x * s), int(rows / 2 + y * s)

    if part == "body":
        cv2.circle(alpha, pt(0, -36), int(9 * s), 255, -1, cv2.LINE_AA)             # head
        cv2.rectangle(alpha, pt(-5, -46), pt(5, -43), 255, -1)                       # cap
        cv2.rectangle(alpha, pt(-13, -26), pt(13, 12), 255, -1)                      # chest
        cv2.rectangle(alpha, pt(-12, 12), pt(-2, 48), 255, -1)                       # legs
        cv2.rectangle(alpha, pt(2, 12), pt(12, 48), 255, -1)
        belt = np.zeros_like(alpha)
        cv2.rectangle(belt, pt(-13, 4), pt(13, 9), 255, -1)
        albedo_img[belt > 0] = (0.1, 0.08, 0.05)
        buttons = np.zeros_like(alpha)
        for y in (-18, -10, -2):
            cv2.circle(buttons, pt(0, y), max(1, int(1.6 * s)), 255, -1)
        albedo_img[buttons > 0] = (0.9, 0.85, 0.3)
        face = np.zeros_like(alpha)
        cv2.circle(face, pt(0, -36), int(7 * s), 255, -1)
        albedo_img[face > 0] = (0.8, 0.6, 0.5)
    elif part == "arms":
        cv2.rectangle(alpha, pt(-24, -24), pt(-15, 8), 255, -1)
        cv2.rectangle(alpha, pt(15, -24), pt(24, 8), 255, -1)
        cv2.rectangle(alpha, pt(20, -40), pt(23, 10), 255, -1)  # rifle
    else:
        raise SacError(f"texture soldier: part must be 'body' or 'arms', got {part!r}")
    return albedo_img, alpha.astype(np.float32) / 255.0


def text_card(size_mm, texel_mm, *, text="AT&T", albedo=0.85, ink=0.04, **_):
    """A card with large printed text and a stripe (the paper's calling card)."""
    rows, cols = _grid(size_mm, texel_mm)
    img = np.full((rows, cols), 255, np.uint8)
    lines = str(text).split("\n")
    scale = cols / (160.0 * max(len(l) for l in lines) / 4.0)
    for i, line in enumerate(lines):
        thickness = max(1, int(scale * 2.2))
        (w, h), _ = cv2.getTextSize(line, cv2.FONT_HERSHEY_DUPLEX, scale, thickness)
        y = int(rows * (i + 1) / (len(lines) + 1) + h / 2)
        cv2.putText(img, line, ((cols - w) // 2, y), cv2.FONT_HERSHEY_DUPLEX, scale, 0, thickness, cv2.LINE_AA)
    cv2.rectangle(img, (0, int(rows * 0.06)), (cols, int(rows * 0.14)), 0, -1)  # magnetic stripe
    value = ink + (albedo - ink) * img.astype(np.float32) / 255.0
    return np.repeat(value[..., None], 3, axis=2), np.ones((rows, cols), np.float32)


def wood(size_mm, texel_mm, *, seed=0, albedo=(0.6, 0.42, 0.25), **_):
    rng = np.random.default_rng(seed)
    rows, cols = _grid(size_mm, texel_mm)
    yy = np.arange(rows, dtype=np.float32)[:, None] * texel_mm
    grain = 0.85 + 0.15 * np.sin(yy * 1.3 + 3 * _noise((rows, cols), rng, scale_px=20 / texel_mm, amount=0.5))
    return np.clip(_rgb(albedo) * grain[..., None], 0, 1).astype(np.float32), np.ones((rows, cols), np.float32)


def coral(size_mm, texel_mm, *, seed=0, coverage=0.5, albedo=(0.8, 0.45, 0.4), **_):
    """Branching blobs (a block of coral) with holes between them."""
    rng = np.random.default_rng(seed)
    rows, cols = _grid(size_mm, texel_mm)
    field = cv2.GaussianBlur(rng.standard_normal((rows, cols)).astype(np.float32), (0, 0), 3.0 / texel_mm)
    alpha = (field > np.quantile(field, 1.0 - coverage)).astype(np.float32)
    alpha = cv2.GaussianBlur(alpha, (0, 0), 0.7)
    return np.broadcast_to(_rgb(albedo), (rows, cols, 3)).copy(), alpha


def checker(size_mm, texel_mm, *, square_mm=5.0, albedo=0.85, ink=0.05, **_):
    rows, cols = _grid(size_mm, texel_mm)
    yy, xx = np.mgrid[0:rows, 0:cols] * texel_mm
    board = ((np.floor(yy / square_mm) + np.floor(xx / square_mm)) % 2).astype(np.float32)
    value = ink + (albedo - ink) * board
    return np.repeat(value[..., None], 3, axis=2), np.ones((rows, cols), np.float32)


TEXTURES = {"constant": constant, "leaves": leaves, "soldier": soldier, "text": text_card,
            "wood": wood, "coral": coral, "checker": checker}


# The options each texture takes; every value is checked before the texture is drawn.
OPTIONS = {"constant": {"albedo"}, "leaves": {"seed", "coverage", "albedo", "leaf_mm"},
           "soldier": {"part", "albedo"}, "text": {"text", "albedo", "ink"},
           "wood": {"seed", "albedo"}, "coral": {"seed", "coverage", "albedo"},
           "checker": {"square_mm", "albedo", "ink"}}


def _option(f: Fields, key: str):
    if key == "albedo":
        if isinstance(f.raw(key), list):
            return f.vector(key, 3, low=0.0, high=1.0)
        return f.number(key, low=0.0, high=1.0)
    if key == "seed":
        return f.integer(key, low=0, high=2**32 - 1)
    if key in ("coverage", "ink"):
        return f.number(key, low=0.0, high=1.0)
    if key in ("leaf_mm", "square_mm"):
        return f.number(key, positive=True, high=1000.0)
    if key == "part":
        return f.string(key, choices=("body", "arms"))
    text = f.string(key)
    if not 1 <= len(text) <= 64 or len(text.split("\n")) > 8:
        raise SacError(f"field '{f.name_of(key)}' must be 1 to 64 characters on at most 8 lines")
    return text


def make_texture(spec: dict, size_mm, texel_mm, *, where: str = "texture"):
    """(albedo, alpha) of texture ``spec`` ({"kind": ..., options}) on a patch of ``size_mm``."""
    if not isinstance(spec, dict):
        raise SacError(f"field '{where}' must be an object")
    kind = spec.get("kind", "constant")
    if not isinstance(kind, str) or kind not in TEXTURES:
        raise SacError(f"field '{where}.kind': texture kind {kind!r} is not known "
                       f"(expected one of: {', '.join(TEXTURES)})")
    f = Fields(spec, where, known=OPTIONS[kind] | {"kind"})
    options = {k: _option(f, k) for k in spec if k != "kind"}
    return TEXTURES[kind](size_mm, texel_mm, **options)
