"""Procedural textures of the synthetic rooms: per-vertex shaders (planks, tiles, wallpaper, fabric, ...).

A *shader* colours the vertices of one material. It takes one :class:`ShaderContext` of per-vertex arrays
(surface coordinates in metres, base colours, a per-surface id, the grid steps of the surface's
subdivision) and the room seed; it returns (n, 3) colours (clipped later). :data:`SHADERS` maps a material
name to its shader.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class ShaderContext:
    """What every shader reads: the ``n`` vertices of one material, and the room seed."""

    s: np.ndarray
    """(n,) first surface coordinate, metres."""
    t: np.ndarray
    """(n,) second surface coordinate, metres."""
    c1: np.ndarray
    """(n, 3) base colour, RGB in [0, 1]."""
    c2: np.ndarray
    """(n, 3) second colour (grout, stripes, veins, ...), RGB in [0, 1]."""
    pid: np.ndarray
    """(n,) int id of the vertex's surface; it varies the pattern per surface."""
    ds: np.ndarray
    """(n,) grid step along ``s`` of the surface's subdivision, metres (line features such as grout land on
    one row of vertices)."""
    dt: np.ndarray
    """(n,) grid step along ``t``, metres."""
    seed: int
    """The room's seed."""


Shader = Callable[[ShaderContext], np.ndarray]
"""``shader(context) -> (n, 3)`` colours (see the module docstring)."""

_M32 = np.uint64(0xFFFFFFFF)


def hash01(ix: ArrayLike, iy: ArrayLike, seed: ArrayLike) -> np.ndarray:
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


def value_noise(x: ArrayLike, y: ArrayLike, seed: ArrayLike) -> np.ndarray:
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


def fbm(x: ArrayLike, y: ArrayLike, seed: ArrayLike, octaves: int = 3) -> np.ndarray:
    """Fractal value noise in [0, 1]."""
    total = np.zeros(np.shape(x))
    amp, norm, freq = 1.0, 0.0, 1.0
    for k in range(octaves):
        total += amp * value_noise(np.asarray(x) * freq, np.asarray(y) * freq, np.asarray(seed) * 7 + k * 101)
        norm += amp
        amp *= 0.5
        freq *= 2.0
    return total / norm


def _grain(v: ShaderContext) -> np.ndarray:
    """Per-vertex fine noise in [-0.5, 0.5]."""
    return hash01(np.round(v.s * 251.0), np.round(v.t * 257.0), v.pid * 31 + v.seed) - 0.5


def _near_line(coord, period, step):
    """True where the vertex row is the nearest one to a multiple of ``period`` (line features)."""
    frac = np.mod(coord, period)
    d = np.minimum(frac, period - frac)
    return d < 0.5 * step + 1e-6


def shade_paint(v: ShaderContext) -> np.ndarray:
    n = fbm(v.s * 1.5, v.t * 1.5, v.pid + v.seed)
    return v.c1 * (0.93 + 0.1 * n)[:, None] + 0.02 * _grain(v)[:, None]


def shade_stripes(v: ShaderContext) -> np.ndarray:
    width = 0.08 + 0.1 * hash01(v.pid, 7, v.seed)
    k = np.floor(v.s / width).astype(np.int64)
    odd = (k % 2 == 1)[:, None]
    base = np.where(odd, v.c2, v.c1)
    thin = _near_line(v.s + 0.5 * width, 2 * width, v.ds)[:, None]
    base = np.where(thin, 0.5 * (v.c1 + v.c2) * 0.9, base)
    return base * (0.95 + 0.07 * fbm(v.s * 2, v.t * 2, v.pid + v.seed))[:, None]


def shade_dots(v: ShaderContext) -> np.ndarray:
    period = 0.22 + 0.1 * hash01(v.pid, 3, v.seed)
    row = np.floor(v.t / period)
    ss = v.s + 0.5 * period * (row % 2)
    du = np.mod(ss, period) - 0.5 * period
    dv = np.mod(v.t, period) - 0.5 * period
    dot = (du * du + dv * dv) < (0.28 * period) ** 2
    base = np.where(dot[:, None], v.c2, v.c1)
    return base * (0.95 + 0.06 * fbm(v.s * 2, v.t * 2, v.pid + v.seed))[:, None]


def shade_planks(v: ShaderContext) -> np.ndarray:
    width = 0.12 + 0.08 * hash01(v.pid, 11, v.seed)
    length = 1.0 + 0.8 * hash01(v.pid, 13, v.seed)
    row = np.floor(v.t / width).astype(np.int64)
    offset = hash01(row, v.pid, v.seed + 5) * length
    col = np.floor((v.s + offset) / length).astype(np.int64)
    tone = 0.78 + 0.38 * hash01(row, col, v.seed + v.pid)
    grain = 0.07 * np.sin(2 * np.pi * (v.t / width * 3.0 + 2.5 * fbm(v.s * 0.7, v.t * 9.0, row + v.seed)))
    knots = 0.08 * (fbm(v.s * 4.0, v.t * 4.0, v.pid + v.seed + 3) - 0.5)
    seam = _near_line(v.t, width, v.dt) | _near_line(v.s + offset, length, v.ds)
    f = np.where(seam, 0.55, tone + grain + knots)
    return v.c1 * f[:, None]


def shade_wood(v: ShaderContext) -> np.ndarray:
    tone = 0.92 + 0.16 * hash01(v.pid, 17, v.seed)
    rings = np.sin(2 * np.pi * (v.s * 2.5 + 3.0 * fbm(v.s * 0.8, v.t * 5.0, v.pid + v.seed)))
    f = tone + 0.07 * rings + 0.05 * (fbm(v.s * 6, v.t * 14, v.pid + v.seed + 1) - 0.5)
    return v.c1 * f[:, None]


def shade_tiles(v: ShaderContext) -> np.ndarray:
    size = 0.2 + 0.04 * np.floor(6 * hash01(v.pid, 19, v.seed))
    ix, iy = np.floor(v.s / size).astype(np.int64), np.floor(v.t / size).astype(np.int64)
    tone = 0.9 + 0.14 * hash01(ix, iy, v.seed + v.pid)
    grout = _near_line(v.s, size, v.ds) | _near_line(v.t, size, v.dt)
    base = v.c1 * tone[:, None] + 0.03 * _grain(v)[:, None]
    return np.where(grout[:, None], v.c2, base)


def shade_checker(v: ShaderContext) -> np.ndarray:
    size = 0.3
    ix, iy = np.floor(v.s / size).astype(np.int64), np.floor(v.t / size).astype(np.int64)
    odd = ((ix + iy) % 2 == 1)[:, None]
    base = np.where(odd, v.c2, v.c1)
    return base * (0.95 + 0.08 * hash01(ix, iy, v.seed + v.pid))[:, None]


def shade_marble(v: ShaderContext) -> np.ndarray:
    n = fbm(v.s * 1.2, v.t * 1.2, v.pid + v.seed, octaves=4)
    vein = np.abs(np.sin(2 * np.pi * (v.s * 0.8 + v.t * 0.5 + 2.5 * n)))
    w = np.clip(1.0 - vein * 6.0, 0, 1) ** 2
    return v.c1 * (1 - 0.5 * w)[:, None] + v.c2 * (0.5 * w)[:, None]


def shade_brick(v: ShaderContext) -> np.ndarray:
    bh, bw = 0.08, 0.24
    row = np.floor(v.t / bh).astype(np.int64)
    ss = v.s + 0.5 * bw * (row % 2)
    col = np.floor(ss / bw).astype(np.int64)
    tone = 0.75 + 0.4 * hash01(row, col, v.seed + v.pid)
    mortar = _near_line(v.t, bh, v.dt) | _near_line(ss, bw, v.ds)
    base = v.c1 * tone[:, None] + 0.04 * _grain(v)[:, None]
    return np.where(mortar[:, None], v.c2, base)


def shade_fabric(v: ShaderContext) -> np.ndarray:
    n = fbm(v.s * 5, v.t * 5, v.pid + v.seed)
    weave = 0.04 * np.sin(2 * np.pi * v.s / 0.083) * np.sin(2 * np.pi * v.t / 0.091)
    f = 0.88 + 0.2 * n + weave + 0.05 * _grain(v)
    return v.c1 * f[:, None]


def shade_carpet(v: ShaderContext) -> np.ndarray:
    f = 0.85 + 0.2 * fbm(v.s * 3, v.t * 3, v.pid + v.seed) + 0.12 * _grain(v)
    return v.c1 * f[:, None]


def shade_rug(v: ShaderContext) -> np.ndarray:
    p = 0.3
    du = np.abs(np.mod(v.s, p) / p - 0.5)
    dv = np.abs(np.mod(v.t, p) / p - 0.5)
    diamond = (du + dv) < 0.28
    ring = np.abs(du + dv - 0.38) < 0.06
    base = np.where(diamond[:, None], v.c2, v.c1)
    base = np.where(ring[:, None], 0.5 * (v.c1 + v.c2) + 0.15, base)
    return base * (0.9 + 0.15 * _grain(v) + 0.1 * fbm(v.s * 4, v.t * 4, v.pid + v.seed))[:, None]


def shade_metal(v: ShaderContext) -> np.ndarray:
    f = 0.9 + 0.12 * np.sin(2 * np.pi * (v.t * 0.7 + v.s * 0.3)) + 0.04 * _grain(v)
    return v.c1 * f[:, None]


def shade_ceramic(v: ShaderContext) -> np.ndarray:
    return v.c1 * (0.96 + 0.05 * fbm(v.s * 3, v.t * 3, v.pid + v.seed))[:, None]


def shade_glass(v: ShaderContext) -> np.ndarray:
    streak = 0.08 * np.clip(np.sin(2 * np.pi * (v.s + v.t) * 1.3), 0, 1)
    return v.c1 * (0.95 + 0.05 * fbm(v.s, v.t, v.pid + v.seed))[:, None] + streak[:, None]


def shade_sky(v: ShaderContext) -> np.ndarray:
    cloud = np.clip((fbm(v.s * 1.5, v.t * 2.5, v.pid + v.seed, octaves=4) - 0.45) * 3.0, 0, 1)
    sky = v.c1 * (0.9 + 0.2 * fbm(v.s * 0.5, v.t * 0.5, v.pid + v.seed + 1))[:, None]
    return sky * (1 - cloud[:, None]) + np.array([0.97, 0.97, 0.98]) * cloud[:, None]


def shade_art(v: ShaderContext) -> np.ndarray:
    n1 = fbm(v.s * 2.5, v.t * 2.5, v.pid + v.seed, octaves=2)
    n2 = fbm(v.s * 4.0 + 3, v.t * 4.0, v.pid + v.seed + 9, octaves=2)
    c3 = np.clip(1.0 - v.c1 * 0.8, 0, 1)
    out = np.where((n1 > 0.55)[:, None], v.c2, v.c1)
    return np.where((n2 > 0.62)[:, None], c3, out)


def shade_screen(v: ShaderContext) -> np.ndarray:
    n1 = fbm(v.s * 2, v.t * 2, v.pid + v.seed)
    n2 = fbm(v.s * 2 + 5, v.t * 2, v.pid + v.seed + 3)
    rgb = np.stack([0.2 + 0.6 * n1, 0.25 + 0.5 * n2, 0.35 + 0.5 * (1 - n1)], -1)
    return 0.15 * v.c1 + 0.75 * rgb


def shade_leaf(v: ShaderContext) -> np.ndarray:
    f = 0.75 + 0.4 * fbm(v.s * 8, v.t * 8, v.pid + v.seed) + 0.1 * _grain(v)
    return v.c1 * f[:, None]


def shade_fire(v: ShaderContext) -> np.ndarray:
    n = fbm(v.s * 6, v.t * 4, v.pid + v.seed)
    return v.c1 * (1 - n)[:, None] + v.c2 * n[:, None]


def shade_plain(v: ShaderContext) -> np.ndarray:
    return v.c1 * (0.96 + 0.06 * fbm(v.s * 2, v.t * 2, v.pid + v.seed))[:, None]


SHADERS: dict[str, Shader] = {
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
