"""Procedural ground-truth rooms for the synthetic backend: ``build_room(prompt, seed)``.

A room is a box or L-shaped shell (floor, walls and ceiling facing into the room) plus furniture made of
closed boxes (outward normals), chosen from the prompt's words. Every surface is subdivided into cells of
about 4 cm and coloured per vertex with procedural patterns (planks, tiles, wallpaper, fabric, ...), so a
room has on the order of 100k-300k triangles. World frame as in :mod:`text2room.camera` (+y up); the first
camera stands at the origin, ``camera_height`` above the floor. Faces that touch another solid (the wall
behind a wardrobe, the wardrobe's back) are culled: the mesh is the surface of the union of the solids.
"""

from __future__ import annotations

import math
import re
import zlib
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..mesh import Mesh

# ----------------------------------------------------------------------------------------------------------
# Procedural textures. Every shader takes per-vertex arrays: surface coordinates ``s, t`` in metres, base
# colours ``c1`` and ``c2`` (n, 3), a per-surface id ``pid`` (n,) that varies the pattern per surface, the
# grid steps ``ds, dt`` (n,) of the surface's subdivision (so line features such as grout land on one row of
# vertices) and a room seed; they return (n, 3) colours (clipped later).
# ----------------------------------------------------------------------------------------------------------
_M32 = np.uint64(0xFFFFFFFF)


def hash01(ix, iy, seed) -> np.ndarray:
    """Deterministic pseudo-random float in [0, 1) for integer lattice coordinates (vectorised)."""
    ix = np.asarray(ix, np.int64).astype(np.uint64)
    iy = np.asarray(iy, np.int64).astype(np.uint64)
    seed = np.asarray(seed, np.int64).astype(np.uint64)
    with np.errstate(over="ignore"):
        h = (ix * np.uint64(0x9E3779B1) + iy * np.uint64(0x85EBCA77) + seed * np.uint64(0xC2B2AE3D)) & _M32
        h ^= h >> np.uint64(15)
        h = (h * np.uint64(0x2C1B3C6D)) & _M32
        h ^= h >> np.uint64(12)
        h = (h * np.uint64(0x297A2D39)) & _M32
        h ^= h >> np.uint64(15)
    return (h & _M32).astype(np.float64) / 4294967296.0


def value_noise(x, y, seed) -> np.ndarray:
    """Smooth value noise in [0, 1] on the unit lattice."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    xi, yi = np.floor(x), np.floor(y)
    fx, fy = x - xi, y - yi
    fx = fx * fx * (3 - 2 * fx)
    fy = fy * fy * (3 - 2 * fy)
    xi, yi = xi.astype(np.int64), yi.astype(np.int64)
    a = hash01(xi, yi, seed)
    b = hash01(xi + 1, yi, seed)
    c = hash01(xi, yi + 1, seed)
    d = hash01(xi + 1, yi + 1, seed)
    return (a + (b - a) * fx) * (1 - fy) + (c + (d - c) * fx) * fy


def fbm(x, y, seed, octaves: int = 3) -> np.ndarray:
    """Fractal value noise in [0, 1]."""
    total = np.zeros(np.shape(x))
    amp, norm, freq = 1.0, 0.0, 1.0
    for k in range(octaves):
        total += amp * value_noise(np.asarray(x) * freq, np.asarray(y) * freq, np.asarray(seed) * 7 + k * 101)
        norm += amp
        amp *= 0.5
        freq *= 2.0
    return total / norm


def _grain(s, t, pid, seed):
    """Per-vertex fine noise in [-0.5, 0.5]."""
    return hash01(np.round(s * 251.0), np.round(t * 257.0), pid * 31 + seed) - 0.5


def _near_line(coord, period, step):
    """True where the vertex row is the nearest one to a multiple of ``period`` (line features)."""
    frac = np.mod(coord, period)
    d = np.minimum(frac, period - frac)
    return d < 0.5 * step + 1e-6


def shade_paint(s, t, c1, c2, pid, ds, dt, seed):
    n = fbm(s * 1.5, t * 1.5, pid + seed)
    return c1 * (0.93 + 0.1 * n)[:, None] + 0.02 * _grain(s, t, pid, seed)[:, None]


def shade_stripes(s, t, c1, c2, pid, ds, dt, seed):
    width = 0.08 + 0.1 * hash01(pid, 7, seed)
    k = np.floor(s / width).astype(np.int64)
    odd = (k % 2 == 1)[:, None]
    base = np.where(odd, c2, c1)
    thin = _near_line(s + 0.5 * width, 2 * width, ds)[:, None]
    base = np.where(thin, 0.5 * (c1 + c2) * 0.9, base)
    return base * (0.95 + 0.07 * fbm(s * 2, t * 2, pid + seed))[:, None]


def shade_dots(s, t, c1, c2, pid, ds, dt, seed):
    period = 0.22 + 0.1 * hash01(pid, 3, seed)
    row = np.floor(t / period)
    ss = s + 0.5 * period * (row % 2)
    du = np.mod(ss, period) - 0.5 * period
    dv = np.mod(t, period) - 0.5 * period
    dot = (du * du + dv * dv) < (0.28 * period) ** 2
    base = np.where(dot[:, None], c2, c1)
    return base * (0.95 + 0.06 * fbm(s * 2, t * 2, pid + seed))[:, None]


def shade_planks(s, t, c1, c2, pid, ds, dt, seed):
    width = 0.12 + 0.08 * hash01(pid, 11, seed)
    length = 1.0 + 0.8 * hash01(pid, 13, seed)
    row = np.floor(t / width).astype(np.int64)
    offset = hash01(row, pid, seed + 5) * length
    col = np.floor((s + offset) / length).astype(np.int64)
    tone = 0.78 + 0.38 * hash01(row, col, seed + pid)
    grain = 0.07 * np.sin(2 * np.pi * (t / width * 3.0 + 2.5 * fbm(s * 0.7, t * 9.0, row + seed)))
    knots = 0.08 * (fbm(s * 4.0, t * 4.0, pid + seed + 3) - 0.5)
    seam = _near_line(t, width, dt) | _near_line(s + offset, length, ds)
    f = np.where(seam, 0.55, tone + grain + knots)
    return c1 * f[:, None]


def shade_wood(s, t, c1, c2, pid, ds, dt, seed):
    tone = 0.92 + 0.16 * hash01(pid, 17, seed)
    rings = np.sin(2 * np.pi * (s * 2.5 + 3.0 * fbm(s * 0.8, t * 5.0, pid + seed)))
    f = tone + 0.07 * rings + 0.05 * (fbm(s * 6, t * 14, pid + seed + 1) - 0.5)
    return c1 * f[:, None]


def shade_tiles(s, t, c1, c2, pid, ds, dt, seed):
    size = 0.2 + 0.04 * np.floor(6 * hash01(pid, 19, seed))
    ix, iy = np.floor(s / size).astype(np.int64), np.floor(t / size).astype(np.int64)
    tone = 0.9 + 0.14 * hash01(ix, iy, seed + pid)
    grout = _near_line(s, size, ds) | _near_line(t, size, dt)
    base = c1 * tone[:, None] + 0.03 * _grain(s, t, pid, seed)[:, None]
    return np.where(grout[:, None], c2, base)


def shade_checker(s, t, c1, c2, pid, ds, dt, seed):
    size = 0.3
    ix, iy = np.floor(s / size).astype(np.int64), np.floor(t / size).astype(np.int64)
    odd = ((ix + iy) % 2 == 1)[:, None]
    base = np.where(odd, c2, c1)
    return base * (0.95 + 0.08 * hash01(ix, iy, seed + pid))[:, None]


def shade_marble(s, t, c1, c2, pid, ds, dt, seed):
    n = fbm(s * 1.2, t * 1.2, pid + seed, octaves=4)
    vein = np.abs(np.sin(2 * np.pi * (s * 0.8 + t * 0.5 + 2.5 * n)))
    v = np.clip(1.0 - vein * 6.0, 0, 1) ** 2
    return c1 * (1 - 0.5 * v)[:, None] + c2 * (0.5 * v)[:, None]


def shade_brick(s, t, c1, c2, pid, ds, dt, seed):
    bh, bw = 0.08, 0.24
    row = np.floor(t / bh).astype(np.int64)
    ss = s + 0.5 * bw * (row % 2)
    col = np.floor(ss / bw).astype(np.int64)
    tone = 0.75 + 0.4 * hash01(row, col, seed + pid)
    mortar = _near_line(t, bh, dt) | _near_line(ss, bw, ds)
    base = c1 * tone[:, None] + 0.04 * _grain(s, t, pid, seed)[:, None]
    return np.where(mortar[:, None], c2, base)


def shade_fabric(s, t, c1, c2, pid, ds, dt, seed):
    n = fbm(s * 5, t * 5, pid + seed)
    weave = 0.04 * np.sin(2 * np.pi * s / 0.083) * np.sin(2 * np.pi * t / 0.091)
    f = 0.88 + 0.2 * n + weave + 0.05 * _grain(s, t, pid, seed)
    return c1 * f[:, None]


def shade_carpet(s, t, c1, c2, pid, ds, dt, seed):
    f = 0.85 + 0.2 * fbm(s * 3, t * 3, pid + seed) + 0.12 * _grain(s, t, pid, seed)
    return c1 * f[:, None]


def shade_rug(s, t, c1, c2, pid, ds, dt, seed):
    p = 0.3
    du = np.abs(np.mod(s, p) / p - 0.5)
    dv = np.abs(np.mod(t, p) / p - 0.5)
    diamond = (du + dv) < 0.28
    ring = np.abs(du + dv - 0.38) < 0.06
    base = np.where(diamond[:, None], c2, c1)
    base = np.where(ring[:, None], 0.5 * (c1 + c2) + 0.15, base)
    return base * (0.9 + 0.15 * _grain(s, t, pid, seed) + 0.1 * fbm(s * 4, t * 4, pid + seed))[:, None]


def shade_metal(s, t, c1, c2, pid, ds, dt, seed):
    f = 0.9 + 0.12 * np.sin(2 * np.pi * (t * 0.7 + s * 0.3)) + 0.04 * _grain(s, t, pid, seed)
    return c1 * f[:, None]


def shade_ceramic(s, t, c1, c2, pid, ds, dt, seed):
    return c1 * (0.96 + 0.05 * fbm(s * 3, t * 3, pid + seed))[:, None]


def shade_glass(s, t, c1, c2, pid, ds, dt, seed):
    streak = 0.08 * np.clip(np.sin(2 * np.pi * (s + t) * 1.3), 0, 1)
    return c1 * (0.95 + 0.05 * fbm(s, t, pid + seed))[:, None] + streak[:, None]


def shade_sky(s, t, c1, c2, pid, ds, dt, seed):
    cloud = np.clip((fbm(s * 1.5, t * 2.5, pid + seed, octaves=4) - 0.45) * 3.0, 0, 1)
    sky = c1 * (0.9 + 0.2 * fbm(s * 0.5, t * 0.5, pid + seed + 1))[:, None]
    return sky * (1 - cloud[:, None]) + np.array([0.97, 0.97, 0.98]) * cloud[:, None]


def shade_art(s, t, c1, c2, pid, ds, dt, seed):
    n1 = fbm(s * 2.5, t * 2.5, pid + seed, octaves=2)
    n2 = fbm(s * 4.0 + 3, t * 4.0, pid + seed + 9, octaves=2)
    c3 = np.clip(1.0 - c1 * 0.8, 0, 1)
    out = np.where((n1 > 0.55)[:, None], c2, c1)
    return np.where((n2 > 0.62)[:, None], c3, out)


def shade_screen(s, t, c1, c2, pid, ds, dt, seed):
    n1 = fbm(s * 2, t * 2, pid + seed)
    n2 = fbm(s * 2 + 5, t * 2, pid + seed + 3)
    rgb = np.stack([0.2 + 0.6 * n1, 0.25 + 0.5 * n2, 0.35 + 0.5 * (1 - n1)], -1)
    return 0.15 * c1 + 0.75 * rgb


def shade_leaf(s, t, c1, c2, pid, ds, dt, seed):
    f = 0.75 + 0.4 * fbm(s * 8, t * 8, pid + seed) + 0.1 * _grain(s, t, pid, seed)
    return c1 * f[:, None]


def shade_fire(s, t, c1, c2, pid, ds, dt, seed):
    n = fbm(s * 6, t * 4, pid + seed)
    return c1 * (1 - n)[:, None] + c2 * n[:, None]


def shade_plain(s, t, c1, c2, pid, ds, dt, seed):
    return c1 * (0.96 + 0.06 * fbm(s * 2, t * 2, pid + seed))[:, None]


SHADERS = {
    "paint": shade_paint,
    "stripes": shade_stripes,
    "dots": shade_dots,
    "planks": shade_planks,
    "wood": shade_wood,
    "tiles": shade_tiles,
    "checker": shade_checker,
    "marble": shade_marble,
    "brick": shade_brick,
    "fabric": shade_fabric,
    "carpet": shade_carpet,
    "rug": shade_rug,
    "metal": shade_metal,
    "ceramic": shade_ceramic,
    "glass": shade_glass,
    "sky": shade_sky,
    "art": shade_art,
    "screen": shade_screen,
    "leaf": shade_leaf,
    "fire": shade_fire,
    "plain": shade_plain,
}


# ----------------------------------------------------------------------------------------------------------
# Prompt parsing
# ----------------------------------------------------------------------------------------------------------

ROOM_TYPES = ("bedroom", "living room", "kitchen", "bathroom", "office", "library", "nursery", "generic")

_ROOM_WORDS = {
    ("bedroom",): "bedroom", ("bedrooms",): "bedroom", ("bed", "room"): "bedroom", ("bedchamber",): "bedroom",
    ("living", "room"): "living room", ("livingroom",): "living room", ("lounge",): "living room",
    ("family", "room"): "living room", ("sitting", "room"): "living room", ("den",): "living room",
    ("kitchen",): "kitchen", ("kitchenette",): "kitchen",
    ("bathroom",): "bathroom", ("bath", "room"): "bathroom", ("restroom",): "bathroom", ("washroom",): "bathroom",
    ("office",): "office", ("study",): "office", ("workspace",): "office", ("workroom",): "office",
    ("library",): "library", ("reading", "room"): "library",
    ("nursery",): "nursery", ("playroom",): "nursery", ("baby", "room"): "nursery", ("babys", "room"): "nursery",
    ("kids", "room"): "nursery", ("kid", "room"): "nursery", ("children", "room"): "nursery",
    ("childrens", "room"): "nursery", ("baby", "bedroom"): "nursery", ("kids", "bedroom"): "nursery",
}

#: canonical furniture kinds this backend can build
FURNITURE_KINDS = (
    "bed", "wardrobe", "sofa", "armchair", "table", "coffee_table", "chair", "desk", "shelf", "lamp", "bathtub",
    "shower", "tv", "counter", "fridge", "toilet", "sink", "fireplace", "nightstand", "dresser", "rug", "plant",
    "crib",
)

_SINGULAR = {
    "bed": "bed", "wardrobe": "wardrobe", "closet": "wardrobe", "armoire": "wardrobe", "cupboard": "wardrobe",
    "sofa": "sofa", "couch": "sofa", "settee": "sofa", "loveseat": "sofa",
    "armchair": "armchair", "recliner": "armchair",
    "table": "table",
    "chair": "chair", "stool": "chair",
    "desk": "desk", "workstation": "desk",
    "shelf": "shelf", "bookshelf": "shelf", "bookcase": "shelf", "shelving": "shelf",
    "lamp": "lamp",
    "bathtub": "bathtub", "tub": "bathtub", "bath": "bathtub",
    "shower": "shower",
    "tv": "tv", "television": "tv", "monitor": "tv", "screen": "tv",
    "counter": "counter", "countertop": "counter", "oven": "counter", "stove": "counter", "dishwasher": "counter",
    "cooktop": "counter",
    "fridge": "fridge", "refrigerator": "fridge", "freezer": "fridge",
    "toilet": "toilet",
    "sink": "sink", "washbasin": "sink", "basin": "sink", "vanity": "sink",
    "fireplace": "fireplace", "furnace": "fireplace", "hearth": "fireplace",
    "nightstand": "nightstand",
    "dresser": "dresser",
    "rug": "rug", "carpet": "rug", "mat": "rug",
    "plant": "plant", "houseplant": "plant",
    "crib": "crib", "cradle": "crib", "cot": "crib",
}
_IRREGULAR_PLURALS = {"shelves": "shelf", "bookshelves": "shelf", "couches": "sofa", "benches": "sofa"}

_PHRASES = {
    ("coffee", "table"): "coffee_table", ("dining", "table"): "table", ("kitchen", "table"): "table",
    ("side", "table"): "nightstand", ("bedside", "table"): "nightstand", ("night", "table"): "nightstand",
    ("night", "stand"): "nightstand", ("end", "table"): "nightstand", ("chest", "of", "drawers"): "dresser",
    ("book", "shelf"): "shelf", ("book", "shelves"): "shelf", ("book", "case"): "shelf",
    ("floor", "lamp"): "lamp", ("tv", "stand"): "tv", ("bath", "tub"): "bathtub", ("wash", "basin"): "sink",
    ("kitchen", "counter"): "counter", ("kitchen", "cabinets"): "counter", ("arm", "chair"): "armchair",
    ("coffee", "tables"): "coffee_table", ("dining", "tables"): "table", ("bedside", "tables"): "nightstand",
    ("side", "tables"): "nightstand", ("night", "stands"): "nightstand", ("floor", "lamps"): "lamp",
    ("bath", "mat"): "rug", ("door", "mat"): "rug", ("bath", "mats"): "rug",
}
_COUNT_STOP = {"and", "with", "or", "in", "on", "near", "by", "beside", "next", "plus"}

_NUMBERS = {"a": 1, "an": 1, "one": 1, "single": 1, "two": 2, "pair": 2, "couple": 2, "three": 3, "four": 4,
            "five": 5, "six": 6, "several": 3, "many": 4, "some": 2, "multiple": 3}
_MAX_COUNT = {"chair": 6, "shelf": 3, "lamp": 3, "plant": 3}

#: room type -> (default kinds, optional extras) when the prompt names no furniture
_DEFAULTS = {
    "bedroom": (["bed", "wardrobe", "nightstand"], ["lamp", "rug", "dresser", "plant"]),
    "living room": (["sofa", "coffee_table", "lamp", "tv"], ["rug", "shelf", "plant", "armchair", "fireplace"]),
    "kitchen": (["counter", "table", "chair", "chair"], ["fridge", "plant"]),
    "bathroom": (["bathtub", "sink", "toilet"], ["shower", "rug", "plant"]),
    "office": (["desk", "chair", "shelf"], ["lamp", "plant", "shelf"]),
    "library": (["shelf", "shelf", "shelf", "table", "chair"], ["armchair", "lamp", "rug"]),
    "nursery": (["crib", "shelf", "rug", "chair"], ["lamp", "dresser", "plant"]),
    "generic": (["table", "chair", "shelf", "lamp"], ["rug", "plant", "sofa"]),
}

COLOR_WORDS = {
    "red": (0.72, 0.14, 0.12), "crimson": (0.62, 0.08, 0.14), "maroon": (0.45, 0.1, 0.12),
    "orange": (0.9, 0.48, 0.15), "coral": (0.95, 0.5, 0.42), "terracotta": (0.75, 0.38, 0.25),
    "yellow": (0.93, 0.8, 0.3), "mustard": (0.8, 0.62, 0.18), "gold": (0.83, 0.68, 0.3),
    "golden": (0.83, 0.68, 0.3), "green": (0.3, 0.55, 0.3), "olive": (0.45, 0.47, 0.22),
    "sage": (0.62, 0.7, 0.56), "mint": (0.66, 0.88, 0.74), "emerald": (0.1, 0.5, 0.32),
    "blue": (0.22, 0.38, 0.7), "navy": (0.12, 0.17, 0.38), "teal": (0.1, 0.5, 0.5),
    "turquoise": (0.25, 0.7, 0.68), "cyan": (0.3, 0.75, 0.85), "purple": (0.45, 0.25, 0.55),
    "violet": (0.55, 0.35, 0.7), "lavender": (0.72, 0.65, 0.85), "pink": (0.92, 0.6, 0.68),
    "white": (0.93, 0.93, 0.91), "ivory": (0.95, 0.93, 0.85), "cream": (0.95, 0.91, 0.8),
    "black": (0.08, 0.08, 0.09), "grey": (0.5, 0.5, 0.52), "gray": (0.5, 0.5, 0.52),
    "silver": (0.75, 0.76, 0.78), "brown": (0.42, 0.27, 0.16), "beige": (0.84, 0.77, 0.64),
    "tan": (0.78, 0.66, 0.48), "wooden": (0.58, 0.4, 0.24), "wood": (0.58, 0.4, 0.24),
    "oak": (0.66, 0.48, 0.3), "walnut": (0.38, 0.25, 0.16),
}
_SHADE_WORDS = {"dark": 0.55, "deep": 0.65, "light": 1.5, "pale": 1.6, "pastel": 1.6, "bright": 1.2}
_SURFACE_WORDS = {"wall": "walls", "walls": "walls", "wallpaper": "walls", "floor": "floor", "floors": "floor",
                  "flooring": "floor", "ceiling": "ceiling", "tiles": "floor", "tile": "floor", "tiled": "floor",
                  "parquet": "floor", "floorboards": "floor"}
_MATERIAL_COLOURS = {"wooden", "wood", "oak", "walnut"}
_ROOM_NOUNS = {"room", "bedroom", "kitchen", "bathroom", "office", "library", "nursery", "lounge", "interior",
               "space", "apartment", "studio", "house", "home"}


def _tokens(prompt: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", prompt.lower().replace("'", ""))


def detect_room_type(prompt: str) -> str:
    """The room type a prompt names (earliest mention; nursery words win), else ``'generic'``."""
    tok = _tokens(prompt)
    found: list[tuple[int, int, str]] = []
    for i in range(len(tok)):
        for n in (3, 2, 1):
            key = tuple(tok[i:i + n])
            if len(key) == n and key in _ROOM_WORDS:
                kind = _ROOM_WORDS[key]
                found.append((0 if kind == "nursery" else 1, i, kind))
                break
    return min(found)[2] if found else "generic"


def _kind_of_token(word: str) -> tuple[str | None, bool]:
    """(kind, is_plural) of a single word."""
    if word in _SINGULAR:
        return _SINGULAR[word], False
    if word in _IRREGULAR_PLURALS:
        return _IRREGULAR_PLURALS[word], True
    for suffix in ("es", "s"):
        if word.endswith(suffix) and word[: -len(suffix)] in _SINGULAR:
            return _SINGULAR[word[: -len(suffix)]], True
    return None, False


def _furniture_mentions(tok: list[str]) -> list[tuple[int, int, str, bool]]:
    """(start, end, kind, plural) of every furniture mention, phrases first, room words skipped."""
    out, i = [], 0
    while i < len(tok):
        matched = False
        for n in (3, 2):
            key = tuple(tok[i:i + n])
            if len(key) < n:
                continue
            if key in _ROOM_WORDS:  # 'bed room', 'bath room', 'kids room'
                i += n
                matched = True
                break
            if key in _PHRASES:
                out.append((i, i + n, _PHRASES[key], key[-1].endswith("s")))
                i += n
                matched = True
                break
        if matched:
            continue
        kind, plural = _kind_of_token(tok[i])
        if kind is not None:
            out.append((i, i + 1, kind, plural))
        i += 1
    return out


def furniture_in_prompt(prompt: str) -> dict[str, int]:
    """Furniture kinds named in a prompt with how many of each are asked for (plurals count 2)."""
    tok = _tokens(prompt)
    counts: dict[str, int] = {}
    for start, _end, kind, plural in _furniture_mentions(tok):
        n = 2 if plural else 1
        for back in (1, 2, 3):
            if start - back < 0:
                break
            w = tok[start - back]
            if w in _COUNT_STOP or _kind_of_token(w)[0] is not None:
                break
            if w.isdigit():
                n = int(w)
                break
            if w in _NUMBERS:
                if not (plural and w in ("a", "an")):  # 'a few chairs', 'a pair of chairs' (pair is nearer)
                    n = _NUMBERS[w]
                break
        n = max(1, min(n, _MAX_COUNT.get(kind, 2)))
        counts[kind] = max(counts.get(kind, 0), n)
    return counts


def _color_hints(prompt: str) -> dict[str, np.ndarray]:
    """Target ('walls', 'floor', 'ceiling' or a furniture kind) -> colour named for it in the prompt."""
    tok = _tokens(prompt)
    mentions = {m[0]: m[2] for m in _furniture_mentions(tok)}
    hints: dict[str, np.ndarray] = {}
    for i, w in enumerate(tok):
        if w not in COLOR_WORDS:
            continue
        col = np.array(COLOR_WORDS[w], float)
        if i > 0 and tok[i - 1] in _SHADE_WORDS:
            f = _SHADE_WORDS[tok[i - 1]]
            col = col * f if f < 1 else 1 - (1 - col) / f
        target = None
        for j in range(i + 1, min(i + 5, len(tok))):
            if j in mentions:
                target = mentions[j]
                break
            if tok[j] in _SURFACE_WORDS:
                target = _SURFACE_WORDS[tok[j]]
                break
            if tok[j] in _ROOM_NOUNS or tok[j] in ("and", "with", "in", "a", "the") and j > i + 1:
                break
            if tok[j] in COLOR_WORDS and tok[j - 1] != "and":
                break
        if target is None and w not in _MATERIAL_COLOURS:
            target = "walls" if "walls" not in hints else None
        if target is not None and target not in hints:
            hints[target] = np.clip(col, 0, 1)
    return hints


# ----------------------------------------------------------------------------------------------------------
# Geometry accumulation
# ----------------------------------------------------------------------------------------------------------

@lru_cache(maxsize=512)
def _grid_faces(nu: int, nv: int) -> np.ndarray:
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    v00 = i * (nv + 1) + j
    v10 = v00 + (nv + 1)
    f = np.stack([np.stack([v00, v10, v10 + 1], -1), np.stack([v00, v10 + 1, v00 + 1], -1)], 2)
    out = f.reshape(-1, 3).astype(np.int64)
    out.setflags(write=False)
    return out


def _lines(a: float, b: float, cell: float, breaks=()) -> np.ndarray:
    pts = sorted({float(a), float(b), *[float(c) for c in breaks if a + 1e-9 < c < b - 1e-9]})
    segs = [np.linspace(p, q, max(1, int(math.ceil((q - p) / cell - 1e-6))) + 1)[:-1] for p, q in zip(pts[:-1], pts[1:])]
    return np.concatenate(segs + [np.array([float(b)])])


class _Geometry:
    """Accumulates subdivided quads with per-vertex texture attributes; shades and packs them into a Mesh."""

    def __init__(self, cell: float, seed: int):
        self.cell, self.seed = cell, seed
        self.chunks: list[tuple] = []
        self.n_vertices = 0
        self.n_faces = 0
        self.materials: list[str] = []

    def _mat(self, name: str) -> int:
        if name not in self.materials:
            self.materials.append(name)
        return self.materials.index(name)

    def grid(self, origin, du, dv, su, sv, mat, c1, c2, pid, s0=None, t0=None, keep=None):
        """Vertices origin + su_i du + sv_j dv (du, dv unit); normal du x dv; ``keep`` (nu, nv) cell mask."""
        origin, du, dv = (np.asarray(x, float) for x in (origin, du, dv))
        nu, nv = len(su) - 1, len(sv) - 1
        P = origin + su[:, None, None] * du + sv[None, :, None] * dv
        P = P.reshape(-1, 3)
        S = np.repeat(su, nv + 1) + (float(origin @ du) if s0 is None else s0)
        T = np.tile(sv, nu + 1) + (float(origin @ dv) if t0 is None else t0)
        faces = _grid_faces(nu, nv)
        if keep is not None:
            faces = faces.reshape(nu, nv, 2, 3)[keep].reshape(-1, 3)
            used = np.unique(faces)
            remap = np.full(len(P), -1, np.int64)
            remap[used] = np.arange(len(used))
            faces, P, S, T = remap[faces], P[used], S[used], T[used]
        n = len(P)
        ds = np.full(n, (su[-1] - su[0]) / max(nu, 1))
        dt = np.full(n, (sv[-1] - sv[0]) / max(nv, 1))
        c2 = c1 if c2 is None else c2
        self.chunks.append((P, S, T, ds, dt, faces + self.n_vertices, self._mat(mat), np.asarray(c1, float),
                            np.asarray(c2, float), int(pid), n))
        self.n_vertices += n
        self.n_faces += len(faces)

    def quad(self, origin, u, v, mat, c1, c2=None, pid=0):
        u, v = np.asarray(u, float), np.asarray(v, float)
        lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        su = np.linspace(0, lu, max(1, int(math.ceil(lu / self.cell - 1e-6))) + 1)
        sv = np.linspace(0, lv, max(1, int(math.ceil(lv / self.cell - 1e-6))) + 1)
        self.grid(origin, u / lu, v / lv, su, sv, mat, c1, c2, pid)

    def box(self, lo, hi, mat, c1, c2=None, pid=0):
        """Closed axis-aligned box with outward normals, every face subdivided."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        d = hi - lo
        X, Y, Z = np.eye(3)
        self.quad(lo, Z * d[2], Y * d[1], mat, c1, c2, pid)  # -x
        self.quad([hi[0], lo[1], lo[2]], Y * d[1], Z * d[2], mat, c1, c2, pid)  # +x
        self.quad(lo, X * d[0], Z * d[2], mat, c1, c2, pid)  # -y
        self.quad([lo[0], hi[1], lo[2]], Z * d[2], X * d[0], mat, c1, c2, pid)  # +y
        self.quad(lo, Y * d[1], X * d[0], mat, c1, c2, pid)  # -z
        self.quad([lo[0], lo[1], hi[2]], X * d[0], Y * d[1], mat, c1, c2, pid)  # +z

    def build(self) -> Mesh:
        P = np.concatenate([c[0] for c in self.chunks])
        S = np.concatenate([c[1] for c in self.chunks])
        T = np.concatenate([c[2] for c in self.chunks])
        ds = np.concatenate([c[3] for c in self.chunks])
        dt = np.concatenate([c[4] for c in self.chunks])
        faces = np.concatenate([c[5] for c in self.chunks])
        counts = np.array([c[10] for c in self.chunks])
        mat = np.repeat(np.array([c[6] for c in self.chunks]), counts)
        c1 = np.repeat(np.stack([c[7] for c in self.chunks]), counts, axis=0)
        c2 = np.repeat(np.stack([c[8] for c in self.chunks]), counts, axis=0)
        pid = np.repeat(np.array([c[9] for c in self.chunks]), counts)
        self.face_pid = pid[faces[:, 0]]
        colors = np.empty((len(P), 3))
        for k, name in enumerate(self.materials):
            sel = mat == k
            colors[sel] = SHADERS[name](S[sel], T[sel], c1[sel], c2[sel], pid[sel], ds[sel], dt[sel], self.seed)
        return Mesh(P, np.clip(colors, 0, 1), faces)


# ----------------------------------------------------------------------------------------------------------
# Furniture: each kind is a list of boxes in a local frame
#   x in [-w/2, w/2] along the wall, y up from the floor (0), z from the wall (0) into the room.
# ----------------------------------------------------------------------------------------------------------

@dataclass
class _Part:
    lo: np.ndarray
    hi: np.ndarray
    mat: str
    c1: np.ndarray
    c2: np.ndarray | None = None


class _Parts(list):
    def add(self, x0, x1, y0, y1, z0, z1, mat, c1, c2=None):
        self.append(_Part(np.array([x0, y0, z0], float), np.array([x1, y1, z1], float), mat,
                          np.clip(np.asarray(c1, float), 0, 1), None if c2 is None else np.clip(np.asarray(c2, float), 0, 1)))
        return self

    def legs(self, w, d, h, t, mat, col, inset=0.02, z0=0.0):
        for x in (-w / 2 + inset, w / 2 - inset - t):
            for z in (z0 + inset, z0 + d - inset - t):
                self.add(x, x + t, 0, h, z, z + t, mat, col)
        return self


@dataclass
class _Style:
    main: np.ndarray
    wood: np.ndarray
    fabric: np.ndarray
    metal: np.ndarray
    white: np.ndarray
    dark: np.ndarray
    accent: np.ndarray


def _jitter(rng, col, amount=0.05):
    return np.clip(np.asarray(col, float) * (1 + amount * rng.standard_normal(3)), 0, 1)


def _bed(rng, st: _Style, k: float) -> _Parts:
    w = rng.uniform(1.4, 1.8) if rng.random() < 0.75 else rng.uniform(0.9, 1.1)
    w *= k
    d = rng.uniform(1.95, 2.1)
    p = _Parts()
    p.legs(w, d, 0.12, 0.06, "wood", st.wood)
    p.add(-w / 2, w / 2, 0.12, 0.34, 0, d, "wood", st.wood)
    p.add(-w / 2 + 0.03, w / 2 - 0.03, 0.34, 0.56, 0.06, d - 0.03, "fabric", st.white * 0.97)
    p.add(-w / 2 - 0.02, w / 2 + 0.02, 0.44, 0.6, 0.7, d + 0.02, "fabric", st.main)
    p.add(-w / 2, w / 2, 0.0, rng.uniform(0.95, 1.2), 0, 0.07, "wood", st.wood * 0.9)
    n = 2 if w > 1.2 else 1
    pw = (w - 0.2 - 0.1 * (n - 1)) / n
    for i in range(n):
        x0 = -w / 2 + 0.1 + i * (pw + 0.1)
        p.add(x0, x0 + pw, 0.56, 0.68, 0.12, 0.48, "fabric", st.white)
    return p


def _crib(rng, st, k):
    w, d, h = 1.25 * k, 0.7, 0.95
    p = _Parts()
    p.legs(w, d, h, 0.05, "wood", st.main, inset=0.0)
    p.add(-w / 2, w / 2, 0.3, 0.36, 0, d, "wood", st.main)
    p.add(-w / 2 + 0.05, w / 2 - 0.05, 0.36, 0.48, 0.05, d - 0.05, "fabric", st.fabric)
    for z0 in (0.0, d - 0.04):
        p.add(-w / 2, w / 2, h - 0.05, h, z0, z0 + 0.04, "wood", st.main)
        for x in np.arange(-w / 2 + 0.1, w / 2 - 0.08, 0.1):
            p.add(x, x + 0.025, 0.36, h - 0.05, z0 + 0.008, z0 + 0.032, "wood", st.main)
    for x0 in (-w / 2, w / 2 - 0.04):
        p.add(x0, x0 + 0.04, h - 0.05, h, 0, d, "wood", st.main)
        for z in np.arange(0.1, d - 0.08, 0.1):
            p.add(x0 + 0.008, x0 + 0.032, 0.36, h - 0.05, z, z + 0.025, "wood", st.main)
    return p


def _wardrobe(rng, st, k):
    w, d, h = rng.uniform(1.0, 2.0) * k, rng.uniform(0.55, 0.65), rng.uniform(1.9, 2.2)
    p = _Parts()
    p.add(-w / 2 + 0.03, w / 2 - 0.03, 0, 0.08, 0, d - 0.05, "dark_plain", st.dark)
    p.add(-w / 2, w / 2, 0.08, h, 0, d, "wood", st.main)
    n = max(2, int(round(w / 0.55)))
    dw = (w - 0.02 * (n + 1)) / n
    for i in range(n):
        x0 = -w / 2 + 0.02 + i * (dw + 0.02)
        p.add(x0, x0 + dw, 0.1, h - 0.02, d, d + 0.02, "wood", st.main * 1.05)
        hx = x0 + dw - 0.06 if i % 2 == 0 else x0 + 0.04
        p.add(hx, hx + 0.02, 0.95, 1.25, d + 0.02, d + 0.05, "metal", st.metal)
    return p


def _sofa(rng, st, k, width=None):
    w = (width if width is not None else rng.uniform(1.8, 2.4)) * k
    d = rng.uniform(0.85, 0.95)
    arm = 0.18
    p = _Parts()
    p.legs(w, d, 0.08, 0.05, "wood", st.wood * 0.6)
    p.add(-w / 2, w / 2, 0.08, 0.4, 0, d, "fabric", st.main * 0.92)
    p.add(-w / 2, w / 2, 0.4, 0.85, 0, 0.2, "fabric", st.main * 0.9)
    for x0 in (-w / 2, w / 2 - arm):
        p.add(x0, x0 + arm, 0.4, 0.62, 0, d, "fabric", st.main * 0.88)
    inner = w - 2 * arm
    n = max(1, int(round(inner / 0.65)))
    cw = inner / n
    for i in range(n):
        x0 = -w / 2 + arm + i * cw
        p.add(x0 + 0.01, x0 + cw - 0.01, 0.4, 0.52, 0.2, d - 0.01, "fabric", st.main)
        p.add(x0 + 0.02, x0 + cw - 0.02, 0.5, 0.8, 0.2, 0.33, "fabric", st.main * 1.04)
    if rng.random() < 0.7:
        x0 = -w / 2 + arm + 0.05
        p.add(x0, x0 + 0.4, 0.52, 0.86, 0.33, 0.45, "fabric", st.accent)
    return p


def _armchair(rng, st, k):
    return _sofa(rng, st, 1.0, width=rng.uniform(0.8, 0.95) * k)


def _table(rng, st, k):
    w, d, h = rng.uniform(1.2, 1.8) * k, rng.uniform(0.8, 1.0) * k, rng.uniform(0.72, 0.78)
    p = _Parts()
    p.add(-w / 2, w / 2, h - 0.04, h, 0, d, "wood", st.main)
    p.add(-w / 2 + 0.06, w / 2 - 0.06, h - 0.12, h - 0.04, 0.06, d - 0.06, "wood", st.main * 0.9)
    p.legs(w, d, h - 0.04, 0.06, "wood", st.main * 0.9, inset=0.05)
    if rng.random() < 0.6:
        p.add(-0.12, 0.12, h, h + 0.02, d / 2 - 0.12, d / 2 + 0.12, "ceramic", st.white)
        p.add(-0.05, 0.05, h + 0.02, h + 0.2, d / 2 - 0.05, d / 2 + 0.05, "ceramic", st.accent)
    return p


def _coffee_table(rng, st, k):
    w, d, h = rng.uniform(0.9, 1.2) * k, rng.uniform(0.5, 0.65), rng.uniform(0.38, 0.45)
    p = _Parts()
    p.add(-w / 2, w / 2, h - 0.04, h, 0, d, "wood", st.main)
    p.legs(w, d, h - 0.04, 0.05, "wood", st.main * 0.85, inset=0.03)
    p.add(-w / 2 + 0.05, w / 2 - 0.05, 0.1, 0.12, 0.05, d - 0.05, "wood", st.main * 0.9)
    p.add(-0.2, 0.05, h, h + 0.05, d / 2 - 0.12, d / 2 + 0.1, "plain", st.accent)
    return p


def _chair(rng, st, k):
    w, d, hs = 0.45, 0.48, 0.46
    p = _Parts()
    p.legs(w, d, hs - 0.04, 0.04, "wood", st.main, inset=0.0)
    p.add(-w / 2, w / 2, hs - 0.04, hs, 0, d, "wood", st.main)
    if rng.random() < 0.6:
        p.add(-w / 2 + 0.02, w / 2 - 0.02, hs, hs + 0.04, 0.04, d - 0.02, "fabric", st.fabric)
    p.add(-w / 2, -w / 2 + 0.04, hs, 0.9, 0, 0.04, "wood", st.main)
    p.add(w / 2 - 0.04, w / 2, hs, 0.9, 0, 0.04, "wood", st.main)
    p.add(-w / 2 + 0.04, w / 2 - 0.04, 0.62, 0.88, 0.005, 0.035, "wood", st.main * 1.05)
    return p


def _desk(rng, st, k):
    w, d, h = rng.uniform(1.2, 1.6) * k, rng.uniform(0.6, 0.75), 0.75
    p = _Parts()
    p.add(-w / 2, w / 2, h - 0.04, h, 0, d, "wood", st.main)
    p.add(-w / 2, -w / 2 + 0.03, 0, h - 0.04, 0.02, d - 0.02, "wood", st.main * 0.9)
    p.add(w / 2 - 0.45, w / 2, 0, h - 0.04, 0.02, d - 0.02, "wood", st.main * 0.9)
    for i in range(3):
        y0 = 0.05 + i * 0.22
        p.add(w / 2 - 0.43, w / 2 - 0.02, y0, y0 + 0.2, d - 0.02, d, "wood", st.main * 1.05)
        p.add(w / 2 - 0.28, w / 2 - 0.17, y0 + 0.12, y0 + 0.14, d, d + 0.025, "metal", st.metal)
    p.add(-w / 2 + 0.03, w / 2 - 0.45, h - 0.5, h - 0.04, 0.02, 0.04, "wood", st.main * 0.85)
    if rng.random() < 0.7:  # a monitor
        p.add(-0.1, 0.1, h, h + 0.015, 0.12, 0.28, "metal", st.dark)
        p.add(-0.02, 0.02, h, h + 0.2, 0.15, 0.18, "metal", st.dark)
        p.add(-0.3, 0.3, h + 0.12, h + 0.47, 0.18, 0.21, "plain", st.dark)
        p.add(-0.28, 0.28, h + 0.14, h + 0.45, 0.21, 0.215, "screen", st.dark)
        p.add(-0.22, 0.22, h, h + 0.02, 0.32, 0.47, "plain", st.dark * 1.5)
    return p


def _shelf(rng, st, k):
    w, d, h = rng.uniform(0.8, 1.2) * k, rng.uniform(0.3, 0.36), rng.uniform(1.6, 2.1)
    t = 0.025
    p = _Parts()
    p.add(-w / 2, -w / 2 + t, 0, h, 0, d, "wood", st.main)
    p.add(w / 2 - t, w / 2, 0, h, 0, d, "wood", st.main)
    p.add(-w / 2 + t, w / 2 - t, 0, 0.08, 0, d, "wood", st.main * 0.9)
    p.add(-w / 2 + t, w / 2 - t, h - t, h, 0, d, "wood", st.main)
    p.add(-w / 2 + t, w / 2 - t, 0.08, h - t, 0, 0.012, "wood", st.main * 0.8)
    n = max(3, int((h - 0.1) / 0.36))
    gap = (h - 0.08 - t) / n
    for i in range(n):
        y0 = 0.08 + i * gap
        if i > 0:
            p.add(-w / 2 + t, w / 2 - t, y0 - 0.02, y0, 0.012, d, "wood", st.main * 0.95)
        x = -w / 2 + t + rng.uniform(0, 0.06)
        while True:
            bw = rng.uniform(0.02, 0.05)
            if x + bw > w / 2 - t - 0.005:
                break
            if rng.random() < 0.08:
                x += rng.uniform(0.05, 0.15)
                continue
            bh = min(rng.uniform(0.17, 0.3), gap - 0.05)
            bd = rng.uniform(0.17, min(0.26, d - 0.03))
            col = np.clip(rng.uniform(0.1, 0.85, 3) * rng.uniform(0.6, 1.1), 0, 1)
            p.add(x, x + bw, y0, y0 + bh, 0.015, 0.015 + bd, "plain", col)
            x += bw + 0.002
    return p


def _lamp(rng, st, k):
    h = rng.uniform(1.45, 1.75)
    p = _Parts()
    p.add(-0.15, 0.15, 0, 0.03, 0.05, 0.35, "metal", st.dark)
    p.add(-0.015, 0.015, 0.03, h - 0.25, 0.185, 0.215, "metal", st.metal)
    p.add(-0.17, 0.17, h - 0.3, h, 0.03, 0.37, "fabric", st.main)
    return p


def _bathtub(rng, st, k):
    w, d, h = rng.uniform(1.5, 1.75) * k, rng.uniform(0.7, 0.8), rng.uniform(0.52, 0.6)
    t = 0.07
    p = _Parts()
    p.add(-w / 2, w / 2, 0, 0.12, 0, d, "ceramic", st.main)
    p.add(-w / 2, w / 2, 0.12, h, 0, t, "ceramic", st.main)
    p.add(-w / 2, w / 2, 0.12, h, d - t, d, "ceramic", st.main)
    p.add(-w / 2, -w / 2 + t, 0.12, h, t, d - t, "ceramic", st.main)
    p.add(w / 2 - t, w / 2, 0.12, h, t, d - t, "ceramic", st.main)
    p.add(-w / 2 + t, w / 2 - t, 0.12, 0.3, t, d - t, "glass", np.array([0.55, 0.75, 0.85]))
    p.add(-w / 2 + 0.15, -w / 2 + 0.19, h, h + 0.25, 0.01, 0.05, "metal", st.metal)
    p.add(-w / 2 + 0.15, -w / 2 + 0.19, h + 0.21, h + 0.25, 0.05, 0.2, "metal", st.metal)
    return p


def _shower(rng, st, k):
    w = d = rng.uniform(0.85, 1.0)
    p = _Parts()
    p.add(-w / 2, w / 2, 0, 0.06, 0, d, "ceramic", st.white)
    glass = np.array([0.78, 0.86, 0.9])
    p.add(-w / 2, w / 2 * 0.2, 0.06, 1.95, d - 0.012, d, "glass", glass)
    p.add(w / 2 - 0.012, w / 2, 0.06, 1.95, 0, d, "glass", glass)
    p.add(-w / 2, w / 2 * 0.2, 1.93, 1.95, d - 0.03, d, "metal", st.metal)
    p.add(-0.02, 0.02, 1.0, 1.9, 0.01, 0.04, "metal", st.metal)
    p.add(-0.1, 0.1, 1.86, 1.9, 0.04, 0.25, "metal", st.metal)
    return p


def _tv(rng, st, k):
    w = rng.uniform(1.2, 1.8) * k
    d, hs = 0.42, rng.uniform(0.45, 0.55)
    p = _Parts()
    p.add(-w / 2, w / 2, 0.06, hs, 0, d, "wood", st.wood)
    p.add(-w / 2 + 0.04, w / 2 - 0.04, 0, 0.06, 0.02, d - 0.04, "dark_plain", st.dark)
    n = max(2, int(round(w / 0.5)))
    dw = (w - 0.02 * (n + 1)) / n
    for i in range(n):
        x0 = -w / 2 + 0.02 + i * (dw + 0.02)
        p.add(x0, x0 + dw, 0.08, hs - 0.02, d, d + 0.015, "wood", st.wood * 1.06)
    tw = min(w - 0.1, rng.uniform(1.0, 1.4))
    th = 0.56 * tw
    y0 = hs + 0.08
    p.add(-0.15, 0.15, hs, hs + 0.02, 0.08, 0.28, "metal", st.dark)
    p.add(-0.04, 0.04, hs, y0 + 0.1, 0.15, 0.19, "metal", st.dark)
    p.add(-tw / 2, tw / 2, y0, y0 + th, 0.19, 0.24, "dark_plain", st.dark)
    p.add(-tw / 2 + 0.02, tw / 2 - 0.02, y0 + 0.02, y0 + th - 0.02, 0.24, 0.245, "screen", st.dark)
    return p


def _counter(rng, st, k):
    w = rng.uniform(1.8, 3.0) * k
    d, h = 0.62, 0.9
    top = np.array([0.85, 0.84, 0.8]) if rng.random() < 0.5 else np.array([0.25, 0.25, 0.27])
    p = _Parts()
    p.add(-w / 2, w / 2, 0, 0.1, 0, d - 0.08, "dark_plain", st.dark)
    p.add(-w / 2, w / 2, 0.1, h - 0.04, 0, d - 0.04, "plain", st.main)
    p.add(-w / 2, w / 2, h - 0.04, h, 0, d, "marble", top, top * 0.5)
    n = max(2, int(round(w / 0.6)))
    dw = (w - 0.01 * (n + 1)) / n
    oven = int(rng.integers(n))
    sink = (oven + 1 + int(rng.integers(n - 1))) % n
    for i in range(n):
        x0 = -w / 2 + 0.01 + i * (dw + 0.01)
        if i == oven:
            p.add(x0, x0 + dw, 0.12, h - 0.06, d - 0.04, d - 0.02, "metal", st.metal)
            p.add(x0 + 0.06, x0 + dw - 0.06, 0.2, 0.6, d - 0.02, d - 0.015, "plain", st.dark)
            p.add(x0 + 0.05, x0 + dw - 0.05, 0.68, 0.7, d - 0.02, d + 0.01, "metal", st.metal)
            for j in range(4):
                cx = x0 + dw * (0.3 if j % 2 == 0 else 0.7)
                cz = 0.18 if j < 2 else 0.42
                p.add(cx - 0.08, cx + 0.08, h, h + 0.008, cz - 0.08, cz + 0.08, "plain", st.dark)
        else:
            p.add(x0, x0 + dw, 0.12, h - 0.06, d - 0.04, d - 0.02, "plain", st.main * 1.04)
            p.add(x0 + dw / 2 - 0.08, x0 + dw / 2 + 0.08, h - 0.16, h - 0.14, d - 0.02, d + 0.005, "metal", st.metal)
        if i == sink:
            p.add(x0 + 0.06, x0 + dw - 0.06, h, h + 0.01, 0.1, 0.5, "metal", st.metal * 0.8)
            p.add(x0 + dw / 2 - 0.02, x0 + dw / 2 + 0.02, h, h + 0.32, 0.03, 0.07, "metal", st.metal)
            p.add(x0 + dw / 2 - 0.02, x0 + dw / 2 + 0.02, h + 0.28, h + 0.32, 0.07, 0.22, "metal", st.metal)
    if rng.random() < 0.7:  # wall cabinets
        y0, y1 = 1.45, 1.95
        p.add(-w / 2, w / 2, y0, y1, 0, 0.33, "plain", st.main)
        for i in range(n):
            x0 = -w / 2 + 0.01 + i * (dw + 0.01)
            p.add(x0, x0 + dw, y0 + 0.01, y1 - 0.01, 0.33, 0.35, "plain", st.main * 1.04)
            p.add(x0 + dw / 2 - 0.08, x0 + dw / 2 + 0.08, y0 + 0.06, y0 + 0.08, 0.35, 0.37, "metal", st.metal)
    return p


def _fridge(rng, st, k):
    w, d, h = rng.uniform(0.6, 0.75), 0.68, rng.uniform(1.7, 1.85)
    p = _Parts()
    p.add(-w / 2, w / 2, 0, h, 0, d - 0.04, "metal", st.main)
    split = h * 0.38
    p.add(-w / 2, w / 2, 0.02, split - 0.01, d - 0.04, d, "metal", st.main * 1.03)
    p.add(-w / 2, w / 2, split + 0.01, h - 0.01, d - 0.04, d, "metal", st.main * 1.03)
    p.add(w / 2 - 0.07, w / 2 - 0.04, split + 0.1, split + 0.6, d, d + 0.04, "metal", st.metal * 0.8)
    p.add(w / 2 - 0.07, w / 2 - 0.04, split - 0.35, split - 0.1, d, d + 0.04, "metal", st.metal * 0.8)
    return p


def _toilet(rng, st, k):
    p = _Parts()
    p.add(-0.2, 0.2, 0.38, 0.8, 0, 0.19, "ceramic", st.main)
    p.add(-0.21, 0.21, 0.8, 0.83, 0, 0.2, "ceramic", st.main)
    p.add(-0.14, 0.14, 0, 0.38, 0.15, 0.55, "ceramic", st.main)
    p.add(-0.19, 0.19, 0.3, 0.4, 0.19, 0.68, "ceramic", st.main)
    p.add(-0.19, 0.19, 0.4, 0.43, 0.2, 0.7, "ceramic", st.main * 0.97)
    p.add(0.1, 0.16, 0.83, 0.85, 0.06, 0.12, "metal", st.metal)
    return p


def _sink(rng, st, k):
    w, d, h = rng.uniform(0.6, 1.0) * k, 0.5, 0.85
    p = _Parts()
    p.add(-w / 2, w / 2, 0.1, h - 0.04, 0, d - 0.03, "wood", st.wood)
    p.add(-w / 2 + 0.01, w / 2 - 0.01, 0.12, h - 0.06, d - 0.03, d - 0.01, "wood", st.wood * 1.05)
    p.add(-w / 2, w / 2, h - 0.04, h, 0, d, "marble", st.white, st.white * 0.6)
    p.add(-0.22, 0.22, h, h + 0.13, 0.1, 0.44, "ceramic", st.main)
    p.add(-0.02, 0.02, h, h + 0.25, 0.02, 0.06, "metal", st.metal)
    p.add(-0.02, 0.02, h + 0.21, h + 0.25, 0.06, 0.16, "metal", st.metal)
    mw = min(w, 0.8)
    p.add(-mw / 2, mw / 2, 1.15, 1.85, 0, 0.02, "wood", st.wood * 0.8)
    p.add(-mw / 2 + 0.03, mw / 2 - 0.03, 1.18, 1.82, 0.02, 0.025, "glass", np.array([0.7, 0.76, 0.8]))
    return p


def _fireplace(rng, st, k):
    w, d, h = rng.uniform(1.4, 1.8) * k, rng.uniform(0.35, 0.45), rng.uniform(1.1, 1.3)
    fw, fh = 0.55 * w, 0.6 * h
    mortar = np.array([0.75, 0.72, 0.68])
    p = _Parts()
    p.add(-w / 2 - 0.1, w / 2 + 0.1, 0, 0.05, 0, d + 0.35, "tiles", st.dark * 1.5, st.dark)
    p.add(-w / 2, -fw / 2, 0.05, h - 0.08, 0, d, "brick", st.main, mortar)
    p.add(fw / 2, w / 2, 0.05, h - 0.08, 0, d, "brick", st.main, mortar)
    p.add(-fw / 2, fw / 2, fh, h - 0.08, 0, d, "brick", st.main, mortar)
    p.add(-w / 2 - 0.06, w / 2 + 0.06, h - 0.08, h, 0, d + 0.08, "wood", st.wood)
    p.add(-fw / 2, fw / 2, 0.05, fh, 0, 0.05, "plain", st.dark * 0.5)
    for i in range(3):
        x0 = -fw / 2 + 0.08 + i * (fw - 0.16) / 3
        p.add(x0, x0 + (fw - 0.16) / 3 - 0.02, 0.05, 0.14, 0.12, 0.3, "wood", st.wood * 0.6)
    p.add(-fw / 4, fw / 4, 0.14, 0.14 + fh * 0.45, 0.15, 0.25, "fire", np.array([1.0, 0.45, 0.05]),
          np.array([1.0, 0.9, 0.35]))
    return p


def _nightstand(rng, st, k):
    w, d, h = rng.uniform(0.42, 0.55), 0.4, rng.uniform(0.5, 0.6)
    p = _Parts()
    p.legs(w, d, 0.1, 0.04, "wood", st.main * 0.9)
    p.add(-w / 2, w / 2, 0.1, h, 0, d, "wood", st.main)
    for i in range(2):
        y0 = 0.12 + i * (h - 0.14) / 2
        p.add(-w / 2 + 0.02, w / 2 - 0.02, y0, y0 + (h - 0.14) / 2 - 0.02, d, d + 0.015, "wood", st.main * 1.06)
        p.add(-0.05, 0.05, y0 + 0.08, y0 + 0.1, d + 0.015, d + 0.035, "metal", st.metal)
    if rng.random() < 0.7:
        p.add(-0.07, 0.07, h, h + 0.03, d / 2 - 0.07, d / 2 + 0.07, "ceramic", st.accent)
        p.add(-0.015, 0.015, h + 0.03, h + 0.28, d / 2 - 0.015, d / 2 + 0.015, "metal", st.metal)
        p.add(-0.12, 0.12, h + 0.22, h + 0.42, d / 2 - 0.12, d / 2 + 0.12, "fabric", np.array([0.95, 0.9, 0.75]))
    return p


def _dresser(rng, st, k):
    w, d, h = rng.uniform(1.0, 1.4) * k, 0.5, rng.uniform(0.8, 1.0)
    p = _Parts()
    p.add(-w / 2 + 0.03, w / 2 - 0.03, 0, 0.08, 0.03, d - 0.03, "dark_plain", st.dark)
    p.add(-w / 2, w / 2, 0.08, h, 0, d, "wood", st.main)
    rows = 3
    rh = (h - 0.12) / rows
    for r in range(rows):
        cols = 2 if r == 0 else 1
        cw = (w - 0.04) / cols
        for c in range(cols):
            x0, y0 = -w / 2 + 0.02 + c * cw, 0.1 + r * rh
            p.add(x0 + 0.005, x0 + cw - 0.005, y0, y0 + rh - 0.02, d, d + 0.015, "wood", st.main * 1.06)
            p.add(x0 + cw / 2 - 0.06, x0 + cw / 2 + 0.06, y0 + rh / 2 - 0.02, y0 + rh / 2, d + 0.015, d + 0.035,
                  "metal", st.metal)
    return p


def _rug(rng, st, k):
    w, d = rng.uniform(1.2, 2.0) * k, rng.uniform(0.8, 1.4) * k
    return _Parts().add(-w / 2, w / 2, 0, 0.012, 0, d, "rug", st.main, st.accent)


def _plant(rng, st, k):
    pot = np.array([0.72, 0.38, 0.24]) if rng.random() < 0.6 else st.white
    h = rng.uniform(0.8, 1.4)
    p = _Parts()
    p.add(-0.16, 0.16, 0, 0.32, 0.04, 0.36, "plain", pot)
    p.add(-0.14, 0.14, 0.32, 0.34, 0.06, 0.34, "plain", np.array([0.25, 0.18, 0.12]))
    p.add(-0.015, 0.015, 0.34, h - 0.1, 0.185, 0.215, "wood", np.array([0.35, 0.25, 0.12]))
    for _ in range(int(rng.integers(6, 11))):
        y = rng.uniform(0.5, h - 0.1)
        sx, sz = rng.uniform(0.1, 0.25, 2)
        cx, cz = rng.uniform(-0.1, 0.1), 0.2 + rng.uniform(-0.08, 0.08)
        x0, x1 = max(-0.28, cx - sx), min(0.28, cx + sx)
        z0, z1 = max(0.0, cz - sz), min(0.42, cz + sz)
        p.add(x0, x1, y, y + rng.uniform(0.04, 0.12), z0, z1, "leaf", _jitter(rng, st.main, 0.15))
    return p


_BUILDERS = {
    "bed": _bed, "crib": _crib, "wardrobe": _wardrobe, "sofa": _sofa, "armchair": _armchair, "table": _table,
    "coffee_table": _coffee_table, "chair": _chair, "desk": _desk, "shelf": _shelf, "lamp": _lamp,
    "bathtub": _bathtub, "shower": _shower, "tv": _tv, "counter": _counter, "fridge": _fridge,
    "toilet": _toilet, "sink": _sink, "fireplace": _fireplace, "nightstand": _nightstand, "dresser": _dresser,
    "rug": _rug, "plant": _plant,
}
assert set(_BUILDERS) == set(FURNITURE_KINDS)

#: placement: 'wall' (back against a wall), 'free' (anywhere), 'corner' (against a wall, at its end)
_PLACEMENT = {
    "bed": "wall", "crib": "wall", "wardrobe": "wall", "sofa": "wall", "armchair": "free", "table": "free",
    "coffee_table": "free", "chair": "free", "desk": "wall", "shelf": "wall", "lamp": "wall",
    "bathtub": "corner", "shower": "corner", "tv": "wall", "counter": "wall", "fridge": "wall",
    "toilet": "wall", "sink": "wall", "fireplace": "wall", "nightstand": "wall", "dresser": "wall",
    "rug": "free", "plant": "wall",
}
#: a kind is placed near (and, when free-standing, facing) one of these when they are in the room
_NEAR = {
    "nightstand": ("bed", "crib"), "chair": ("table", "desk"), "lamp": ("sofa", "armchair", "bed", "desk"),
    "coffee_table": ("sofa", "armchair"), "armchair": ("coffee_table", "fireplace", "tv"),
    "rug": ("coffee_table", "table"),
    "toilet": ("sink", "bathtub"), "sink": ("bathtub", "toilet", "shower"), "fridge": ("counter",),
    "plant": ("sofa", "shelf", "desk"),
}
#: placement order: large pieces first
_ORDER = ("bed", "crib", "counter", "wardrobe", "sofa", "bathtub", "fireplace", "shelf", "desk", "table", "tv",
          "dresser", "shower", "fridge", "armchair", "sink", "toilet", "coffee_table", "nightstand", "chair",
          "lamp", "plant", "rug")
#: only wardrobes and shelves may be taller than this (metres above the floor)
MAX_FURNITURE_HEIGHT = 2.0
MAX_TALL_HEIGHT = 2.2
TALL_KINDS = ("wardrobe", "shelf")


# ----------------------------------------------------------------------------------------------------------
# The room
# ----------------------------------------------------------------------------------------------------------

CELL_SIZE = 0.04
MAX_FACES = 600_000
WALL_CLEARANCE = 1.4
CLEAR_RADIUS = 1.1


@dataclass
class SyntheticRoom:
    """A procedural ground-truth room. World frame: +y up, the first camera stands at the origin."""

    mesh: Mesh
    prompt: str
    room_type: str
    furniture: list[str]
    """Kinds placed, one entry per piece (e.g. two 'chair' entries for two chairs)."""
    floor_y: float
    ceiling_y: float
    footprint: np.ndarray
    """(K, 2) polygon of the walls in (x, z), counter-clockwise in (x, z)."""
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 3)))
    """(B, 2, 3) world AABBs (min, max corner) of every furniture / fixture part."""
    box_kinds: list[str] = field(default_factory=list)
    """(B,) the kind each box belongs to ('door', 'window', 'painting', 'baseboard' for fixtures)."""
    fixtures: list[str] = field(default_factory=list)
    """Doors, windows and paintings placed on the walls."""
    requested: list[str] = field(default_factory=list)
    """Kinds asked for (from the prompt, else the room type's defaults) before placement."""
    seed: int = 0
    clear_radius: float = CLEAR_RADIUS
    face_object: np.ndarray | None = None
    """(M,) int per face of ``mesh``: 0 for the room's shell (floor, ceiling, walls, baseboards), k >= 1 for
    the k-th piece of furniture or fixture (all its parts). ``None`` for a room built by hand."""

    @property
    def camera_height(self) -> float:
        return -self.floor_y

    @property
    def height(self) -> float:
        return self.ceiling_y - self.floor_y

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min/max corner of the room's interior."""
        lo, hi = self.footprint.min(0), self.footprint.max(0)
        return np.array([[lo[0], self.floor_y, lo[1]], [hi[0], self.ceiling_y, hi[1]]])

    def wall_distance(self, xz: np.ndarray) -> np.ndarray:
        """(n,) distance of points (n, 2) in (x, z) to the nearest wall (ignores inside/outside)."""
        xz = np.asarray(xz, float).reshape(-1, 2)
        poly = self.footprint
        best = np.full(len(xz), np.inf)
        for a, b in zip(poly, np.roll(poly, -1, axis=0)):
            ab = b - a
            t = np.clip(((xz - a) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
            best = np.minimum(best, np.linalg.norm(xz - (a + t[:, None] * ab), axis=1))
        return best

    def inside_footprint(self, xz: np.ndarray) -> np.ndarray:
        return inside_polygon(xz, self.footprint)

    def contains(self, points: np.ndarray, margin: float = 0.1) -> np.ndarray:
        """(n,) True where points (n, 3) lie in the free space: inside the walls by ``margin``, between floor
        and ceiling by ``margin``, and at least ``margin`` outside every furniture box."""
        pts = np.asarray(points, float).reshape(-1, 3)
        xz = pts[:, [0, 2]]
        ok = self.inside_footprint(xz) & (self.wall_distance(xz) >= margin)
        ok &= (pts[:, 1] >= self.floor_y + margin) & (pts[:, 1] <= self.ceiling_y - margin)
        if len(self.boxes):
            idx = np.flatnonzero(ok)
            for start in range(0, len(idx), 4096):
                sel = idx[start:start + 4096]
                p = pts[sel, None, :]
                inside = ((p > self.boxes[None, :, 0] - margin) & (p < self.boxes[None, :, 1] + margin)).all(-1)
                ok[sel] = ~inside.any(1)
        return ok

    def sample_free_points(self, n: int, rng: np.random.Generator | None = None, margin: float = 0.3) -> np.ndarray:
        """(n, 3) points drawn uniformly from the free space (see :meth:`contains`) by rejection sampling."""
        rng = np.random.default_rng(rng)
        lo, hi = self.bounds
        out, have = [], 0
        for _ in range(200):
            if have >= n:
                break
            cand = rng.uniform(lo, hi, size=(max(4 * (n - have), 64), 3))
            cand = cand[self.contains(cand, margin)]
            out.append(cand)
            have += len(cand)
        pts = np.concatenate(out) if out else np.zeros((0, 3))
        if len(pts) < n:
            raise ValueError(f"could not sample {n} free points with margin {margin} m")
        return pts[:n]


def inside_polygon(xz: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(n,) True where points (n, 2) in (x, z) lie inside the polygon (K, 2) (even-odd rule)."""
    xz = np.asarray(xz, float).reshape(-1, 2)
    x, z = xz[:, 0], xz[:, 1]
    inside = np.zeros(len(xz), bool)
    for (x1, z1), (x2, z2) in zip(poly, np.roll(poly, -1, axis=0)):
        if z1 == z2:
            continue
        cross = (z1 > z) != (z2 > z)
        xint = x1 + (z - z1) * (x2 - x1) / (z2 - z1)
        inside ^= cross & (x < xint)
    return inside


HIDDEN_TOLERANCE = 0.008
"""Metres: a face whose corners all lie within this of the inside of another box is hidden (touching parts),
and so is a part's face whose corners, moved this far along its normal, all leave the room (it touches the
floor, a wall or the ceiling)."""


def _cull_hidden_faces(mesh: Mesh, face_pid: np.ndarray, boxes: list, box_pids: list,
                       shell: tuple[np.ndarray, float, float] | None = None, return_kept: bool = False):
    """Drop the faces no camera can see because another closed part covers them: the floor under a box,
    the wall behind a box flush with it, the faces where two parts of a piece touch, and — with ``shell``
    = (footprint (K, 2), floor_y, ceiling_y) — a part's own faces that rest on the floor or stand flush
    against a wall (the back of a wardrobe, the bottom of a plinth). The ground truth is then the surface
    of the union of the solids (the shell counted as solid outside the room), which is what a
    reconstruction can be held to. With ``return_kept``: (mesh, (M,) bool of the input faces kept)."""
    if not boxes:
        return (mesh, np.ones(mesh.n_faces, bool)) if return_kept else mesh
    B = np.stack(boxes)
    pids = np.asarray(box_pids)
    tri = mesh.vertices[mesh.faces]
    hidden = np.zeros(len(tri), bool)
    # the tolerance bridges a small gap between a face and a box (so a face is never dropped where the box
    # covers only part of it in its own plane)
    # along the face's normal only, and only for the shell (floor, ceiling, walls: pid 1-3) behind parts
    # standing a few millimetres off it; parts hide each other only where they touch or overlap, so no gap
    # between two parts is ever opened into their insides
    normals = mesh.face_normals()
    normal_axis = np.abs(normals).argmax(1)
    tol = np.where(face_pid <= 3, HIDDEN_TOLERANCE, 0.0)[:, None] * np.eye(3)[normal_axis]  # (M, 3)
    for start in range(0, len(tri), 10000):
        t = tri[start:start + 10000, :, None, :]  # (n, 3, 1, 3)
        e = tol[start:start + 10000, None, None, :]
        inside = ((t > B[None, None, :, 0] - e - 1e-6) & (t < B[None, None, :, 1] + e + 1e-6)).all(-1).all(1)
        inside &= face_pid[start:start + 10000, None] != pids[None, :]
        hidden[start:start + 10000] = inside.any(1)
    if shell is not None:  # a part's face whose corners, moved the tolerance along its normal, leave the room
        footprint, floor_y, ceiling_y = shell
        part = np.flatnonzero(face_pid > 3)
        moved = (tri[part] + HIDDEN_TOLERANCE * normals[part, None, :]).reshape(-1, 3)
        out = ~inside_polygon(moved[:, [0, 2]], footprint) | (moved[:, 1] < floor_y) | (moved[:, 1] > ceiling_y)
        hidden[part[out.reshape(-1, 3).all(1)]] = True
    out = Mesh(mesh.vertices, mesh.colors, mesh.faces[~hidden]).compact()
    return (out, ~hidden) if return_kept else out


def _rect_overlap(a: np.ndarray, b: np.ndarray, gap: float) -> np.ndarray:
    """a (n, 2, 3), b (m, 2, 3) AABBs -> (n, m) overlap in 3D, x/z grown by ``gap``."""
    g = np.array([gap, 0.0, gap])
    return ((a[:, None, 0] < b[None, :, 1] + g) & (a[:, None, 1] > b[None, :, 0] - g)).all(-1)


def _rect_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n, m) distance in the xz plane between AABBs a (n, 2, 3) and b (m, 2, 3)."""
    d = np.maximum(0, np.maximum(b[None, :, 0] - a[:, None, 1], a[:, None, 0] - b[None, :, 1]))
    return np.hypot(d[..., 0], d[..., 2])


class _Layout:
    """Room footprint (a rectangle with an optional corner cut out) and the pieces placed so far."""

    def __init__(self, rect, cut, floor_y):
        self.rect = np.asarray(rect, float)  # x0, x1, z0, z1
        self.cut = None if cut is None else np.asarray(cut, float)
        self.floor_y = floor_y
        self.placed: list[tuple[str, np.ndarray, bool]] = []  # kind, reserve AABB (2, 3), is_rug

    def polygon(self) -> np.ndarray:
        x0, x1, z0, z1 = self.rect
        if self.cut is None:
            poly = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
        else:
            cx0, cx1, cz0, cz1 = self.cut
            cx = cx0 if np.isclose(cx1, x1) else cx1  # the cut's inner x edge
            cz = cz0 if np.isclose(cz1, z1) else cz1
            corner = (np.isclose(cx1, x1), np.isclose(cz1, z1))  # which rectangle corner is cut
            ox, oz = (x1 if corner[0] else x0), (z1 if corner[1] else z0)
            px, pz = (x0 if corner[0] else x1), (z0 if corner[1] else z1)
            poly = np.array([[px, pz], [ox, pz], [ox, cz], [cx, cz], [cx, oz], [px, oz]])
        area = 0.5 * np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        return poly if area > 0 else poly[::-1].copy()

    def inside(self, boxes: np.ndarray) -> np.ndarray:
        """(n,) boxes (n, 2, 3) inside the footprint (xz)."""
        e = 1e-6
        x0, x1, z0, z1 = self.rect
        lo, hi = boxes[:, 0], boxes[:, 1]
        ok = (lo[:, 0] >= x0 - e) & (hi[:, 0] <= x1 + e) & (lo[:, 2] >= z0 - e) & (hi[:, 2] <= z1 + e)
        if self.cut is not None:
            cx0, cx1, cz0, cz1 = self.cut
            ok &= ~((lo[:, 0] < cx1 - e) & (hi[:, 0] > cx0 + e) & (lo[:, 2] < cz1 - e) & (hi[:, 2] > cz0 + e))
        return ok


def _to_world(parts: _Parts, anchor: np.ndarray, a: np.ndarray, floor_y: float) -> np.ndarray:
    """(P, 2, 3) world AABBs of local parts for a piece with local x -> a, local z -> n = rot90(a)."""
    n = np.array([-a[1], a[0]])
    lo = np.stack([p.lo for p in parts])
    hi = np.stack([p.hi for p in parts])
    out = []
    for cx in (lo[:, 0], hi[:, 0]):
        for cz in (lo[:, 2], hi[:, 2]):
            out.append(anchor + cx[:, None] * a + cz[:, None] * n)
    xz = np.stack(out, 1)  # (P, 4, 2)
    mn, mx = xz.min(1), xz.max(1)
    return np.stack([np.stack([mn[:, 0], lo[:, 1] + floor_y, mn[:, 1]], -1),
                     np.stack([mx[:, 0], hi[:, 1] + floor_y, mx[:, 1]], -1)], 1)


def _candidates(layout: _Layout, poly: np.ndarray, local: np.ndarray, mode: str, rng, step=0.05, wall_gap=0.005):
    """Candidate placements (anchors (N, 2), directions a (N, 2), world AABBs (N, 2, 3) of ``local``)."""
    lo, hi = local
    anchors, dirs = [], []
    if mode in ("wall", "corner"):
        for p, q in zip(poly, np.roll(poly, -1, axis=0)):
            L = float(np.linalg.norm(q - p))
            a = (q - p) / L
            n = np.array([-a[1], a[0]])
            o_min, o_max = -lo[0], L - hi[0]
            if o_max < o_min:
                continue
            offs = np.array([o_min, o_max]) if mode == "corner" else np.append(np.arange(o_min, o_max, step), o_max)
            anchors.append(p + offs[:, None] * a + (wall_gap - lo[2]) * n)
            dirs.append(np.tile(a, (len(offs), 1)))
    else:
        x0, x1, z0, z1 = layout.rect
        xs, zs = np.arange(x0, x1, step * 2), np.arange(z0, z1, step * 2)
        X, Z = np.meshgrid(xs, zs)
        g = np.stack([X.ravel(), Z.ravel()], -1)
        g = g + rng.uniform(0, step * 2, 2)
        mid = 0.5 * (lo + hi)
        for a in np.array([[1.0, 0], [0, 1.0], [-1.0, 0], [0, -1.0]]):
            n = np.array([-a[1], a[0]])
            anchors.append(g - mid[0] * a - mid[2] * n)
            dirs.append(np.tile(a, (len(g), 1)))
    if not anchors:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2, 3))
    anchors, dirs = np.concatenate(anchors), np.concatenate(dirs)
    n = np.stack([-dirs[:, 1], dirs[:, 0]], -1)
    corners = [anchors + cx * dirs + cz * n for cx in (lo[0], hi[0]) for cz in (lo[2], hi[2])]
    xz = np.stack(corners, 1)
    mn, mx = xz.min(1), xz.max(1)
    boxes = np.stack([np.stack([mn[:, 0], np.full(len(mn), lo[1] + layout.floor_y), mn[:, 1]], -1),
                      np.stack([mx[:, 0], np.full(len(mn), hi[1] + layout.floor_y), mx[:, 1]], -1)], 1)
    return anchors, dirs, boxes


def _place(layout: _Layout, poly, kind: str, parts: _Parts, rng, mode=None, reserve_front=0.0,
           ignore_kinds=(), near=(), clear_radius=CLEAR_RADIUS):
    """Choose a placement for a piece; returns (anchor, a) or None."""
    mode = mode or _PLACEMENT[kind]
    lo = np.min([p.lo for p in parts], axis=0)
    hi = np.max([p.hi for p in parts], axis=0)
    wall_gap = 0.003 if kind in ("door", "window", "painting") else 0.005
    anchors, dirs, body = _candidates(layout, poly, np.stack([lo, hi]), mode, rng, wall_gap=wall_gap)
    if not len(anchors):
        return None
    reserve = body
    if reserve_front > 0:
        _, _, reserve = _candidates(layout, poly, np.stack([lo, hi + [0, 0, reserve_front]]), mode, rng,
                                    wall_gap=wall_gap)
        if mode == "free":  # same random grid offset is needed: recompute from the anchors
            reserve = body
    ok = layout.inside(reserve)
    dx = np.maximum(0, np.maximum(body[:, 0, 0], -body[:, 1, 0]))
    dz = np.maximum(0, np.maximum(body[:, 0, 2], -body[:, 1, 2]))
    ok &= np.hypot(dx, dz) >= clear_radius + 0.05
    others = [b for k, b, rug in layout.placed if not rug and k not in ignore_kinds]
    if others:
        ok &= ~_rect_overlap(reserve, np.stack(others), 0.03).any(1)
    idx = np.flatnonzero(ok)
    if not len(idx):
        return None
    targets = [b for k, b, _ in layout.placed if k in near]
    if targets:
        tb = np.stack(targets)
        score = _rect_distance(body[idx], tb).min(1)
        if mode == "free":  # face the target: local +z (front) toward it
            centre = body[idx].mean(1)[:, [0, 2]]
            tc = tb.mean(1)[_rect_distance(body[idx], tb).argmin(1)][:, [0, 2]]
            v = tc - centre
            v /= np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-9)
            nrm = np.stack([-dirs[idx, 1], dirs[idx, 0]], -1)
            score = score + 0.6 * (1 - (v * nrm).sum(1))
        idx = idx[score <= score.min() + 0.15]
    i = int(rng.choice(idx))
    return anchors[i], dirs[i]


def _palette(rng, room_type: str, style_type: str, hints: dict, prompt_tokens: set):
    walls = [(0.93, 0.92, 0.88), (0.86, 0.82, 0.74), (0.8, 0.8, 0.8), (0.7, 0.8, 0.9), (0.72, 0.8, 0.7),
             (0.95, 0.88, 0.68), (0.93, 0.8, 0.8), (0.85, 0.9, 0.92)]
    woods = [(0.66, 0.48, 0.3), (0.4, 0.26, 0.16), (0.8, 0.68, 0.52), (0.56, 0.32, 0.2), (0.72, 0.56, 0.38)]
    fabrics = [(0.2, 0.27, 0.45), (0.5, 0.5, 0.52), (0.8, 0.62, 0.2), (0.12, 0.45, 0.47), (0.5, 0.13, 0.18),
               (0.82, 0.76, 0.64), (0.42, 0.45, 0.25), (0.75, 0.4, 0.3), (0.82, 0.6, 0.64), (0.2, 0.38, 0.25)]
    pick = lambda lst: _jitter(rng, lst[int(rng.integers(len(lst)))], 0.04)  # noqa: E731
    pal = {
        "walls": pick(walls), "floor_wood": pick(woods), "wood": pick(woods), "fabric": pick(fabrics),
        "accent": pick(fabrics), "ceiling": _jitter(rng, (0.95, 0.95, 0.93), 0.01),
        "metal": np.array([0.7, 0.71, 0.73]), "white": np.array([0.94, 0.94, 0.92]),
        "dark": np.array([0.12, 0.12, 0.13]),
    }
    if "wooden" in prompt_tokens or "wood" in prompt_tokens:
        pal["wood"] = pal["floor_wood"] = np.array(COLOR_WORDS["wooden"])
    # floor material
    if style_type in ("bathroom",):
        floor = "tiles"
    elif style_type == "kitchen":
        floor = "checker" if rng.random() < 0.35 else "tiles"
    elif style_type in ("bedroom", "nursery") and rng.random() < 0.3:
        floor = "carpet"
    else:
        floor = "planks"
    if prompt_tokens & {"tile", "tiles", "tiled", "mosaic"}:
        floor = "tiles"
    if prompt_tokens & {"marble"}:
        floor = "marble"
    if prompt_tokens & {"checkered", "checkerboard"}:
        floor = "checker"
    if prompt_tokens & {"carpeted", "carpeting"}:
        floor = "carpet"
    if prompt_tokens & {"wooden", "hardwood", "parquet", "floorboards", "laminate"}:
        floor = "planks"
    u = rng.random()
    wall_mat = "paint" if u < 0.5 else "stripes" if u < 0.8 else "dots"
    if style_type == "bathroom" and rng.random() < 0.6:
        wall_mat = "tiles"
    if prompt_tokens & {"wallpaper", "striped", "stripes"}:
        wall_mat = "stripes"
    if prompt_tokens & {"brick", "bricks", "industrial", "loft"}:
        wall_mat = "brick"
    floor_col = {"planks": pal["floor_wood"], "tiles": pick([(0.85, 0.85, 0.83), (0.7, 0.7, 0.72), (0.8, 0.74, 0.64)]),
                 "checker": np.array([0.92, 0.92, 0.9]), "marble": np.array([0.9, 0.9, 0.88]),
                 "carpet": pick([(0.6, 0.55, 0.5), (0.5, 0.55, 0.6), (0.75, 0.7, 0.62)])}[floor]
    for key in ("walls", "floor", "ceiling"):
        if key in hints:
            if key == "floor":
                floor_col = hints[key]
            else:
                pal[key] = hints[key]
    floor_c2 = {"planks": floor_col, "tiles": np.array([0.6, 0.6, 0.58]), "checker": np.array([0.12, 0.12, 0.13]),
                "marble": np.array([0.45, 0.45, 0.47]), "carpet": floor_col}[floor]
    wall_c2 = {"paint": pal["walls"], "stripes": pal["walls"] * 0.82, "dots": pal["walls"] * 0.78 + 0.2 * pal["accent"],
               "tiles": np.array([0.65, 0.65, 0.63]), "brick": np.array([0.78, 0.75, 0.7])}[wall_mat]
    if wall_mat == "brick" and "walls" not in hints:
        pal["walls"] = pick([(0.6, 0.3, 0.22), (0.7, 0.4, 0.3)])
    pal.update(floor_mat=floor, floor=np.clip(floor_col, 0, 1), floor_c2=floor_c2, wall_mat=wall_mat,
               wall_c2=np.clip(wall_c2, 0, 1))
    return pal


def _kind_style(kind: str, pal: dict, hints: dict, rng) -> _Style:
    main = {
        "bed": pal["fabric"], "sofa": pal["fabric"], "armchair": pal["accent"], "lamp": np.array([0.95, 0.9, 0.75]),
        "bathtub": pal["white"], "toilet": pal["white"], "sink": pal["white"], "shower": pal["white"],
        "fridge": np.array([0.78, 0.79, 0.8]) if rng.random() < 0.5 else pal["white"],
        "counter": [pal["white"], pal["wood"], np.array([0.45, 0.55, 0.6]), np.array([0.3, 0.33, 0.3])][int(rng.integers(4))],
        "fireplace": np.array([0.62, 0.3, 0.22]) if rng.random() < 0.6 else np.array([0.7, 0.68, 0.64]),
        "rug": pal["accent"], "plant": np.array([0.22, 0.5, 0.2]),
        "crib": pal["white"] if rng.random() < 0.5 else pal["wood"],
        "wardrobe": pal["wood"] if rng.random() < 0.7 else pal["white"],
    }.get(kind, pal["wood"])
    main = np.asarray(main, float)
    if kind in hints:
        main = hints[kind]
    return _Style(main=_jitter(rng, main, 0.03), wood=pal["wood"], fabric=pal["fabric"], metal=pal["metal"],
                  white=pal["white"], dark=pal["dark"], accent=pal["accent"] if kind != "rug" else pal["fabric"])


def _door(rng, st, k):
    w, h = rng.uniform(0.8, 0.92), 1.97
    p = _Parts()
    p.add(-w / 2 - 0.07, -w / 2, 0, h, 0, 0.04, "wood", st.white)
    p.add(w / 2, w / 2 + 0.07, 0, h, 0, 0.04, "wood", st.white)
    p.add(-w / 2, w / 2, h - 0.07, h, 0, 0.04, "wood", st.white)
    p.add(-w / 2, w / 2, 0, h - 0.07, 0, 0.025, "wood", st.main)
    for y0, y1 in ((0.2, 0.9), (1.05, 1.75)):
        p.add(-w / 2 + 0.1, w / 2 - 0.1, y0, y1, 0.025, 0.035, "wood", st.main * 0.92)
    p.add(w / 2 - 0.14, w / 2 - 0.03, 0.95, 0.98, 0.03, 0.09, "metal", st.metal)
    return p


def _window(rng, st, k, curtains=False):
    w = rng.uniform(0.9, 1.5)
    y0 = rng.uniform(0.85, 1.0)
    y1 = min(y0 + rng.uniform(0.9, 1.1), 1.9)
    f = 0.05
    frame = st.white
    p = _Parts()
    p.add(-w / 2, w / 2, y0, y1, 0, 0.01, "sky", np.array([0.45, 0.65, 0.92]))
    p.add(-w / 2 - f, -w / 2, y0, y1, 0, 0.05, "plain", frame)
    p.add(w / 2, w / 2 + f, y0, y1, 0, 0.05, "plain", frame)
    p.add(-w / 2 - f, w / 2 + f, y1, y1 + f, 0, 0.05, "plain", frame)
    p.add(-w / 2 - f - 0.03, w / 2 + f + 0.03, y0 - 0.04, y0, 0, 0.12, "plain", frame)
    p.add(-0.02, 0.02, y0, y1, 0.01, 0.04, "plain", frame)
    p.add(-w / 2, w / 2, 0.5 * (y0 + y1) - 0.02, 0.5 * (y0 + y1) + 0.02, 0.01, 0.04, "plain", frame)
    if curtains:
        for x0 in (-w / 2 - f - 0.32, w / 2 + f + 0.02):
            p.add(x0, x0 + 0.3, 0.05, min(y1 + 0.15, 1.97), 0.08, 0.14, "fabric", st.fabric)
    return p


def _painting(rng, st, k):
    w, h = rng.uniform(0.5, 1.0), rng.uniform(0.4, 0.7)
    yc = rng.uniform(1.4, 1.6)
    y0, y1 = yc - h / 2, min(yc + h / 2, 1.95)
    p = _Parts()
    p.add(-w / 2, w / 2, y0, y1, 0, 0.03, "wood", st.wood * 0.7)
    p.add(-w / 2 + 0.04, w / 2 - 0.04, y0 + 0.04, y1 - 0.04, 0.03, 0.035, "art", st.accent, st.fabric)
    return p


def _style_type(room_type: str, kinds: list[str]) -> str:
    if room_type != "generic":
        return room_type
    ks = set(kinds)
    for rt, words in (("bathroom", {"bathtub", "shower", "toilet"}), ("kitchen", {"counter", "fridge"}),
                      ("nursery", {"crib"}), ("bedroom", {"bed"}), ("office", {"desk"}),
                      ("living room", {"sofa", "fireplace", "tv"})):
        if ks & words:
            return rt
    return "generic"


def build_room(prompt: str, seed: int = 0) -> SyntheticRoom:
    """A procedural ground-truth room for ``prompt``; deterministic for (prompt, seed).

    Box or L-shaped footprint of about 3.6-5 m; the origin is the first camera position (>= 1.4 m from every
    wall, ``camera_height`` in [1.3, 1.6] m above the floor); furniture from the prompt's words (else the room
    type's defaults) against the walls, outside a clear cylinder of radius 1.1 m around the origin's vertical.
    """
    prompt = str(prompt)
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(prompt.encode("utf-8"))])
    tokens = _tokens(prompt)
    tokset = set(tokens)
    room_type = detect_room_type(prompt)
    counts = furniture_in_prompt(prompt)
    if counts:
        requested = [k for k in _ORDER for _ in range(counts.get(k, 0))]
    else:
        base, extras = _DEFAULTS[room_type]
        requested = list(base)
        if rng.random() < 0.7:
            requested.append(extras[int(rng.integers(len(extras)))])
        requested = sorted(requested, key=_ORDER.index)
    style_type = _style_type(room_type, requested)
    hints = _color_hints(prompt)

    camera_height = float(rng.uniform(1.3, 1.6))
    floor_y = -camera_height
    room_h = float(rng.uniform(2.5, 2.9))
    ceiling_y = floor_y + room_h

    # --- footprint ---------------------------------------------------------------------------------------
    n_big = len(requested)
    grow = min(1.0, max(0.0, 0.2 * (n_big - 4)))
    want_l = ("l" in tokset and "shaped" in tokset) or (rng.random() < 0.4 and not {"square", "rectangular"} & tokset)
    layout = None
    for attempt in range(40):
        lo_w, hi_w = 3.8 + 0.8 * grow, 5.0 + 0.6 * grow
        W, D = rng.uniform(lo_w, hi_w, 2)
        cut = None
        if want_l and attempt < 30:
            W, D = W + 0.6, D + 0.6
            cw, cd = rng.uniform(1.0, min(2.0, W - 3.0)), rng.uniform(1.0, min(2.0, D - 3.0))
            cx, cz = int(rng.integers(2)), int(rng.integers(2))
            cut = (W - cw if cx else 0.0, W if cx else cw, D - cd if cz else 0.0, D if cz else cd)
        trial = _Layout((0.0, W, 0.0, D), cut, floor_y)
        poly = trial.polygon()
        g = np.stack(np.meshgrid(np.arange(0.05, W, 0.05), np.arange(0.05, D, 0.05)), -1).reshape(-1, 2)
        tmp = SyntheticRoom(Mesh(), prompt, room_type, [], floor_y, ceiling_y, poly)
        good = g[tmp.inside_footprint(g) & (tmp.wall_distance(g) >= WALL_CLEARANCE + 0.02)]
        if len(good):
            origin = good[int(rng.integers(len(good)))]
            x0, x1, z0, z1 = trial.rect
            rect = (x0 - origin[0], x1 - origin[0], z0 - origin[1], z1 - origin[1])
            if cut is not None:
                cut = (cut[0] - origin[0], cut[1] - origin[0], cut[2] - origin[1], cut[3] - origin[1])
            layout = _Layout(rect, cut, floor_y)
            break
    assert layout is not None
    poly = layout.polygon()
    pal = _palette(rng, room_type, style_type, hints, tokset)

    # --- furniture -----------------------------------------------------------------------------------------
    pieces: list[tuple[str, _Parts, np.ndarray]] = []  # kind, local parts, world AABBs per part
    placed_kinds: list[str] = []

    def put(kind, builder, mode=None, reserve_front=0.0, ignore=(), tries=(1.0, 0.85, 0.7), record=True, **kw):
        if kind in _BUILDERS:
            st = _kind_style(kind, pal, hints, rng)
        else:  # fixtures
            st = _Style(main=_jitter(rng, pal["wood"], 0.05) if rng.random() < 0.5 else pal["white"] * 0.97,
                        wood=pal["wood"], fabric=pal["fabric"], metal=pal["metal"], white=pal["white"],
                        dark=pal["dark"], accent=pal["accent"])
        for k in tries:
            parts = builder(rng, st, k, **kw)
            where = _place(layout, poly, kind, parts, rng, mode=mode, reserve_front=reserve_front,
                           ignore_kinds=ignore, near=_NEAR.get(kind, ()))
            if where is None:
                continue
            anchor, a = where
            world = _to_world(parts, anchor, a, floor_y)
            res = np.stack([world[:, 0].min(0), world[:, 1].max(0)])
            if reserve_front > 0:
                n = np.array([-a[1], a[0]])
                ext = np.array([n[0], 0, n[1]]) * reserve_front
                res = np.stack([np.minimum(res[0], res[0] + ext), np.maximum(res[1], res[1] + ext)])
            layout.placed.append((kind, res, kind == "rug"))
            pieces.append((kind, parts, world))
            if record:
                placed_kinds.append(kind)
            return True
        return False

    for kind in requested:
        put(kind, _BUILDERS[kind], ignore=("table", "coffee_table", "chair") if kind == "rug" else ())

    fixtures: list[str] = []
    if put("door", _door, mode="wall", reserve_front=0.7, tries=(1.0,), record=False):
        fixtures.append("door")
    n_windows = int(rng.integers(0, 2)) if style_type == "bathroom" else int(rng.integers(1, 3))
    curtains = bool(tokset & {"curtain", "curtains", "drapes"})
    for _ in range(max(n_windows, 1 if {"window", "windows"} & tokset else 0)):
        if put("window", _window, mode="wall", tries=(1.0, 1.0), record=False, curtains=curtains):
            fixtures.append("window")
    n_paint = int(rng.integers(0, 3))
    if tokset & {"painting", "paintings", "picture", "pictures", "poster", "posters", "art", "artwork"}:
        n_paint = max(n_paint, 2)
    for _ in range(n_paint):
        if put("painting", _painting, mode="wall", tries=(1.0, 1.0), record=False):
            fixtures.append("painting")

    # --- mesh ------------------------------------------------------------------------------------------------
    floor_area = float(abs(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])) / 2)
    perimeter = float(np.sum(np.linalg.norm(np.roll(poly, -1, 0) - poly, axis=1)))
    area = 2 * floor_area + perimeter * room_h
    for _, parts, _ in pieces:
        for p in parts:
            d = p.hi - p.lo
            area += 2 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2])
    cell = max(CELL_SIZE, math.sqrt(2.0 * area / (0.9 * MAX_FACES)))
    hseed = int(rng.integers(1 << 20))
    geo = _Geometry(cell, hseed)

    x0, x1, z0, z1 = layout.rect
    bx = [] if layout.cut is None else [layout.cut[0], layout.cut[1]]
    bz = [] if layout.cut is None else [layout.cut[2], layout.cut[3]]
    xs, zs = _lines(x0, x1, cell, bx), _lines(z0, z1, cell, bz)
    keep = np.ones((len(zs) - 1, len(xs) - 1), bool)  # cells (z, x): floor grid has du = +z, dv = +x
    if layout.cut is not None:
        cz_mid, cx_mid = 0.5 * (zs[:-1] + zs[1:]), 0.5 * (xs[:-1] + xs[1:])
        cx0, cx1, cz0, cz1 = layout.cut
        keep &= ~(((cz_mid > cz0) & (cz_mid < cz1))[:, None] & ((cx_mid > cx0) & (cx_mid < cx1))[None, :])
    planks_along_x = rng.random() < 0.5
    fy, cy = floor_y, ceiling_y
    # floor: normal +y = z x x
    geo.grid([0, fy, 0], [0, 0, 1], [1, 0, 0], zs, xs, pal["floor_mat"], pal["floor"], pal["floor_c2"], pid=1,
             s0=0.0, t0=0.0, keep=keep)
    if planks_along_x:  # swap the texture axes of the floor chunk (s along x)
        P, S, T, ds, dt, *rest = geo.chunks[-1]
        geo.chunks[-1] = (P, T, S, dt, ds, *rest)
    # ceiling: normal -y = x x z
    geo.grid([0, cy, 0], [1, 0, 0], [0, 0, 1], xs, zs, "paint", pal["ceiling"], pal["ceiling"], pid=2,
             s0=0.0, t0=0.0, keep=keep.T)
    # walls: normal inward (polygon is counter-clockwise in (x, z))
    s_acc = 0.0
    for k, (p, q) in enumerate(zip(poly, np.roll(poly, -1, axis=0))):
        L = float(np.linalg.norm(q - p))
        a = (q - p) / L
        su = np.linspace(0, L, max(1, int(math.ceil(L / cell - 1e-6))) + 1)
        sv = np.linspace(0, room_h, max(1, int(math.ceil(room_h / cell - 1e-6))) + 1)
        geo.grid([p[0], fy, p[1]], [a[0], 0, a[1]], [0, 1, 0], su, sv, pal["wall_mat"], pal["walls"], pal["wall_c2"],
                 pid=3, s0=s_acc, t0=0.0)
        s_acc += L
    # baseboards
    boxes, box_kinds, box_pids = [], [], []
    base_col = pal["white"] * 0.95
    for p, q in zip(poly, np.roll(poly, -1, axis=0)):
        L = float(np.linalg.norm(q - p))
        a = (q - p) / L
        n = np.array([-a[1], a[0]])
        c = [p, q, p + 0.015 * n, q + 0.015 * n]
        mn, mx = np.min(c, 0), np.max(c, 0)
        lo, hi = np.array([mn[0], fy, mn[1]]), np.array([mx[0], fy + 0.08, mx[1]])
        geo.box(lo, hi, "plain", base_col, pid=4)
        boxes.append(np.stack([lo, hi]))
        box_kinds.append("baseboard")
        box_pids.append(4)
    # furniture and fixtures
    pid = 10
    pid_object = {}  # part id -> piece number (1, 2, ...); the shell's ids (1-4) are object 0
    for piece, (kind, parts, world) in enumerate(pieces, start=1):
        for part, wb in zip(parts, world):
            pid_object[pid] = piece
            mat = "plain" if part.mat == "dark_plain" else part.mat
            if mat == "wood" and float(np.mean(part.c1)) > 0.8:  # white-painted wood: no grain
                mat = "paint"
            geo.box(wb[0], wb[1], mat, part.c1, part.c2, pid=pid)
            boxes.append(wb)
            box_kinds.append(kind)
            box_pids.append(pid)
            pid += 1
    mesh = geo.build()
    mesh, kept = _cull_hidden_faces(mesh, geo.face_pid, boxes, box_pids, shell=(poly, floor_y, ceiling_y),
                                    return_kept=True)
    lookup = np.zeros(pid + 1, np.int64)
    for part_id, piece in pid_object.items():
        lookup[part_id] = piece
    return SyntheticRoom(
        face_object=lookup[geo.face_pid[kept]],
        mesh=mesh, prompt=prompt, room_type=room_type, furniture=placed_kinds, floor_y=floor_y, ceiling_y=ceiling_y,
        footprint=poly, boxes=np.stack(boxes) if boxes else np.zeros((0, 2, 3)), box_kinds=box_kinds,
        fixtures=fixtures, requested=list(requested), seed=int(seed),
    )
