"""Procedural textures of the synthetic rooms: per-vertex shaders (planks, tiles, wallpaper, fabric, ...).

A *shader* colours the vertices of one material. It takes per-vertex arrays: surface coordinates ``s, t``
in metres, base colours ``c1`` and ``c2`` (n, 3), a per-surface id ``pid`` (n,) that varies the pattern per
surface, the grid steps ``ds, dt`` (n,) of the surface's subdivision (so line features such as grout land on
one row of vertices) and a room seed; it returns (n, 3) colours (clipped later). :data:`SHADERS` maps a
material name to its shader.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

Shader = Callable[..., np.ndarray]
"""``shader(s, t, c1, c2, pid, ds, dt, seed) -> (n, 3)`` colours (see the module docstring)."""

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
