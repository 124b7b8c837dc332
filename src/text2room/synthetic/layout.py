"""Layout of the synthetic rooms: the footprint (a box or an L) around the first camera and the placement
of each piece against a wall, in a corner or free-standing, clear of the camera and of the pieces before it.

Floor-plan points are (x, z) in metres; a piece's direction ``a`` (2,) is its local +x, its front (local +z)
is ``rot90(a) = (-a_z, a_x)``; boxes are (2, 3) world AABBs (min, max corner).
"""

from __future__ import annotations

from typing import cast

import numpy as np

from ..geometry import inside_polygon, polygon_distance
from .furniture import _Parts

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

WALL_CLEARANCE = 1.4
"""Metres: the first camera (the origin) stands at least this far from every wall."""
CLEAR_RADIUS = 1.1
"""Metres: no piece comes within this of the vertical through the origin."""


def _rect_overlap(a: np.ndarray, b: np.ndarray, gap: float) -> np.ndarray:
    """a (n, 2, 3), b (m, 2, 3) AABBs -> (n, m) overlap in 3D, x/z grown by ``gap``."""
    g = np.array([gap, 0.0, gap])
    return cast(np.ndarray, ((a[:, None, 0] < b[None, :, 1] + g) & (a[:, None, 1] > b[None, :, 0] - g)).all(-1))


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


def _choose_layout(n_pieces: int, tokens: set[str], floor_y: float, rng) -> _Layout:
    """The footprint of a room for ``n_pieces`` pieces, moved so that the first camera stands at the origin.

    A box with sides drawn from [3.8, 5.0] m, growing to [4.6, 5.6] m from 4 to 9 pieces; an L (asked for
    with "L-shaped", else drawn with probability 0.4 unless the prompt says square or rectangular) is 0.6 m
    larger with a 1-2 m corner cut out. The origin is a random point of a 5 cm grid at least
    ``WALL_CLEARANCE + 0.02`` m from every wall; after 30 L-shapes without one, boxes are tried.
    """
    grow = min(1.0, max(0.0, 0.2 * (n_pieces - 4)))
    want_l = ("l" in tokens and "shaped" in tokens) or (rng.random() < 0.4 and not {"square", "rectangular"} & tokens)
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
        good = g[inside_polygon(g, poly) & (polygon_distance(g, poly) >= WALL_CLEARANCE + 0.02)]
        if len(good):
            origin = good[int(rng.integers(len(good)))]
            x0, x1, z0, z1 = trial.rect
            rect = (x0 - origin[0], x1 - origin[0], z0 - origin[1], z1 - origin[1])
            if cut is not None:
                cut = (cut[0] - origin[0], cut[1] - origin[0], cut[2] - origin[1], cut[3] - origin[1])
            return _Layout(rect, cut, floor_y)
    raise AssertionError("no footprint leaves the first camera clear of the walls")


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
        for p, q in zip(poly, np.roll(poly, -1, axis=0), strict=True):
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
