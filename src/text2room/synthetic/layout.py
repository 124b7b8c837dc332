"""Layout of the synthetic rooms: the footprint (a box or an L) around the first camera and the placement
of each piece against a wall, in a corner or free-standing, clear of the camera and of the pieces before it.

Floor-plan points are (x, z) in metres; a piece's direction ``a`` (2,) is its local +x, its front (local +z)
is ``rot90(a) = (-a_z, a_x)``; boxes are (2, 3) world AABBs (min, max corner).
"""

from __future__ import annotations

import math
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


def _boxes_in_polygon(lo: np.ndarray, hi: np.ndarray, poly: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """(n,) True where the xz rectangles [lo, hi] (n, 2) lie inside the polygon (K, 2): their corners inside
    and no edge of the polygon through their interior (shrunk by ``eps``)."""
    corners = np.stack([lo, np.stack([hi[:, 0], lo[:, 1]], -1), hi, np.stack([lo[:, 0], hi[:, 1]], -1)], 1)
    ok = inside_polygon(corners.reshape(-1, 2), poly).reshape(-1, 4).all(1)
    blo, bhi = lo + eps, hi - eps
    for p, q in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        d = q - p
        t0, t1 = np.zeros(len(lo)), np.ones(len(lo))
        for ax in (0, 1):
            if abs(d[ax]) < 1e-12:
                outside = (p[ax] <= blo[:, ax]) | (p[ax] >= bhi[:, ax])
                t1 = np.where(outside, -1.0, t1)
                continue
            ta, tb = (blo[:, ax] - p[ax]) / d[ax], (bhi[:, ax] - p[ax]) / d[ax]
            t0, t1 = np.maximum(t0, np.minimum(ta, tb)), np.minimum(t1, np.maximum(ta, tb))
        ok &= ~(t0 < t1)
    return np.asarray(ok, bool)


def ceiling_heights(planes: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """(n,) world y of the ceiling above points (n, 2) in (x, z): the lowest of the ``planes`` (P, 3) rows
    (a, b, c) with y = a x + b z + c (one row: flat or mono-pitch; two: gabled)."""
    xz = np.asarray(xz, float).reshape(-1, 2)
    pl = np.asarray(planes, float).reshape(-1, 3)
    return (xz @ pl[:, :2].T + pl[:, 2]).min(1)


class _ShapedLayout(_Layout):
    """A footprint that is not a box or an L (angled walls, a bay, a curved wall), round columns, or a ceiling
    that is not flat: the polygon (K, 2) counter-clockwise in (x, z), ``curved`` (K,) True for the edges
    (from vertex k to k + 1) that approximate a curved wall, ``columns`` [(centre (2,), radius)], and the
    ceiling ``planes`` (P, 3) of :func:`ceiling_heights` (world y)."""

    def __init__(self, poly, curved, columns, planes, floor_y):
        poly = np.asarray(poly, float)
        lo, hi = poly.min(0), poly.max(0)
        super().__init__((lo[0], hi[0], lo[1], hi[1]), None, floor_y)
        self.poly, self.curved = poly, np.asarray(curved, bool)
        self.columns = [(np.asarray(c, float), float(r)) for c, r in columns]
        self.planes = np.asarray(planes, float).reshape(-1, 3)
        self.bay_edge: int | None = None
        """The edge of ``poly`` that is the front wall of a bay (its window goes there), if any."""

    def polygon(self) -> np.ndarray:
        return self.poly.copy()

    def inside(self, boxes: np.ndarray) -> np.ndarray:
        return _boxes_in_polygon(boxes[:, 0, [0, 2]], boxes[:, 1, [0, 2]], self.poly)

    def under_ceiling(self, boxes: np.ndarray, gap: float = 0.1) -> np.ndarray:
        """(n,) True where boxes (n, 2, 3) stay ``gap`` metres below the ceiling (its lowest point over a box
        is at a corner: the ceiling is the minimum of planes)."""
        lo, hi = boxes[:, 0], boxes[:, 1]
        corners = np.stack([lo[:, [0, 2]], hi[:, [0, 2]], np.stack([lo[:, 0], hi[:, 2]], -1),
                            np.stack([hi[:, 0], lo[:, 2]], -1)], 1).reshape(-1, 2)
        return np.asarray(hi[:, 1] + gap <= ceiling_heights(self.planes, corners).reshape(-1, 4).min(1), bool)


#: metres: columns stand this far from the first camera's vertical (beyond every preset's cameras) and
#: from the walls
COLUMN_CLEARANCE, COLUMN_WALL_GAP = 1.6, 0.4


def _arc(p: np.ndarray, q: np.ndarray, sagitta: float, seg: float = 0.1) -> np.ndarray:
    """Points of a circular arc from ``p`` to ``q`` (exclusive of both) bulging ``sagitta`` metres to the right
    of p -> q (outward for a counter-clockwise polygon), about ``seg`` metres apart."""
    c = 0.5 * float(np.linalg.norm(q - p))
    R = (c * c + sagitta * sagitta) / (2 * sagitta)
    a = (q - p) / (2 * c)
    out = np.array([a[1], -a[0]])  # right of p -> q
    centre = 0.5 * (p + q) - (R - sagitta) * out
    half = math.asin(c / R)
    n = max(4, int(math.ceil(2 * half * R / seg)))
    ang = np.linspace(-half, half, n + 1)[1:-1]
    # angle 0 points along ``out``; from p (-half) to q (+half) turning from -a towards +a
    return centre + R * (np.cos(ang)[:, None] * out + np.sin(ang)[:, None] * a)


def _shaped_polygon(shape: dict, W: float, D: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """(polygon (K, 2) in [0, W] x [0, D] (and a bay beyond z = D), curved (K,)) for ``shape``'s footprint."""
    kind = shape.get("footprint")
    if kind == "trapezoid":  # the wall at x = W leans in by 1.0-1.8 m over the room's depth
        t = rng.uniform(1.0, 1.8)
        pts = [[0, 0], [W, 0], [W - t, D], [0, D]]
    elif kind == "pentagon":  # the corner (W, D) cut off, not at 45 degrees
        c1, c2 = rng.uniform(1.0, 1.8, 2)
        pts = [[0, 0], [W, 0], [W, D - c1], [W - c2, D], [0, D]]
    elif kind == "bay":  # a bay 2.8-3.2 m wide and 0.5-0.6 m deep, its sides at 45 degrees, in the wall z = D
        bw, e = rng.uniform(2.8, min(3.2, W - 0.6)), rng.uniform(0.5, 0.6)
        b0 = rng.uniform(0.3, W - bw - 0.3)
        pts = [[0, 0], [W, 0], [W, D], [b0 + bw, D], [b0 + bw - e, D + e], [b0 + e, D + e], [b0, D], [0, D]]
    else:
        pts = [[0, 0], [W, 0], [W, D], [0, D]]
    poly = np.array(pts, float)
    curved = np.zeros(len(poly), bool)
    if shape.get("curved_wall"):  # the wall x = 0 (from (0, D) to (0, 0), the last edge) bows out by 0.5-0.9 m
        arc = _arc(poly[-1], poly[0], rng.uniform(0.5, 0.9))
        poly = np.concatenate([poly, arc])
        curved = np.concatenate([curved[:-1], np.ones(len(arc) + 1, bool)])
    return poly, curved


def _choose_shaped_layout(n_pieces: int, shape: dict, floor_y: float, room_h: float, camera_height: float,
                          rng) -> _ShapedLayout:
    """The footprint, columns and ceiling of a room that :func:`~.prompt.room_shape` asks for, moved so that
    the first camera stands at the origin (as :func:`_choose_layout`; rooms with columns are 0.6 m larger).

    Ceilings (heights above the floor): 'sloped' (mono-pitch, along x or z) from 1.6-2.0 m at the low wall
    to 2.9-3.3 m at the high one; 'gabled': eaves at 1.8-2.2 m on two opposite walls, the ridge (parallel to
    the other walls, within 0.3 m of the middle) at 3.1-3.6 m; else flat at ``room_h``. The eaves are raised
    where needed so that the ceiling stays 0.75 m above the first camera within ``WALL_CLEARANCE`` of it.
    Columns: radius 0.15-0.25 m, ``COLUMN_CLEARANCE`` + radius from the origin, ``COLUMN_WALL_GAP`` + radius
    from the walls and 2 radii + 0.6 m apart.
    """
    grow = min(1.0, max(0.0, 0.2 * (n_pieces - 4)))
    extra = 0.6 if shape.get("columns") else 0.0
    for _ in range(40):
        W, D = rng.uniform(3.8 + 0.8 * grow, 5.0 + 0.6 * grow, 2) + extra
        poly, curved = _shaped_polygon(shape, W, D, rng)
        for _ in range(int(rng.integers(4))):  # a quarter turn about (0, 0): (x, z) -> (z, -x) keeps the winding
            poly = np.stack([poly[:, 1], -poly[:, 0]], -1)
        lo, hi = poly.min(0), poly.max(0)
        g = np.stack(np.meshgrid(np.arange(lo[0] + 0.05, hi[0], 0.05), np.arange(lo[1] + 0.05, hi[1], 0.05)),
                     -1).reshape(-1, 2)
        good = g[inside_polygon(g, poly) & (polygon_distance(g, poly) >= WALL_CLEARANCE + 0.02)]
        if not len(good):
            continue
        poly = poly - good[int(rng.integers(len(good)))]
        columns: list[tuple[np.ndarray, float]] = []
        for _ in range(int(shape.get("columns") or 0)):
            r = float(rng.uniform(0.15, 0.25))
            lo, hi = poly.min(0), poly.max(0)
            g = np.stack(np.meshgrid(np.arange(lo[0], hi[0], 0.05), np.arange(lo[1], hi[1], 0.05)), -1).reshape(-1, 2)
            ok = inside_polygon(g, poly) & (polygon_distance(g, poly) >= COLUMN_WALL_GAP + r)
            ok &= np.linalg.norm(g, axis=1) >= COLUMN_CLEARANCE + r
            for c, rc in columns:
                ok &= np.linalg.norm(g - c, axis=1) >= r + rc + 0.6
            if ok.any():
                columns.append((g[rng.choice(np.flatnonzero(ok))], r))
        if len(columns) < int(shape.get("columns") or 0):
            continue
        planes = _ceiling_planes(shape.get("ceiling"), poly, floor_y, room_h, camera_height, rng)
        layout = _ShapedLayout(poly, curved, columns, planes, floor_y)
        layout.bay_edge = 4 if shape.get("footprint") == "bay" else None
        return layout
    raise AssertionError("no footprint leaves the first camera clear of the walls")


def _ceiling_planes(kind, poly: np.ndarray, floor_y: float, room_h: float, camera_height: float,
                    rng) -> np.ndarray:
    """(P, 3) ceiling planes (a, b, c), y = a x + b z + c, for a footprint around the origin (see
    :func:`_choose_shaped_layout`)."""
    if kind not in ("sloped", "gabled"):
        return np.array([[0.0, 0.0, floor_y + room_h]])
    axis, sign = int(rng.integers(2)), float(rng.choice([-1.0, 1.0]))
    u = sign * poly[:, axis]  # the direction the ceiling rises (sloped) or the axis across the ridge (gabled)
    u0, u1 = float(u.min()), float(u.max())
    need = camera_height + 0.75  # over the floor, within WALL_CLEARANCE of the origin (u in [-1.4, 1.4])

    def plane(slope: float, h0: float, at: float) -> np.ndarray:  # height h0 + slope (u - at) over the floor
        row = np.zeros(3)
        row[axis] = slope * sign
        row[2] = floor_y + h0 - slope * at
        return row

    if kind == "sloped":
        h_lo, h_hi = rng.uniform(1.6, 2.0), rng.uniform(2.9, 3.3)
        f = (-WALL_CLEARANCE - u0) / (u1 - u0)
        h_lo = max(h_lo, (need - f * h_hi) / (1 - f))
        return np.array([plane((h_hi - h_lo) / (u1 - u0), h_lo, u0)])
    h_e, h_r = rng.uniform(1.8, 2.2), rng.uniform(3.1, 3.6)
    ur = 0.5 * (u0 + u1) + rng.uniform(-0.3, 0.3)
    for end, near in ((u0, -WALL_CLEARANCE), (u1, WALL_CLEARANCE)):
        f = (near - end) / (ur - end)  # in [0, 1] when the ridge lies beyond the camera's clear region
        if 0 <= f < 1:
            h_e = max(h_e, (need - f * h_r) / (1 - f))
        else:  # the camera region reaches past the ridge: the ridge must give the headroom
            h_r = max(h_r, need)
    return np.array([plane((h_r - h_e) / (ur - u0), h_e, u0), plane(-(h_r - h_e) / (u1 - ur), h_e, u1)])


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


def _candidates(layout: _Layout, poly: np.ndarray, local: np.ndarray, mode: str, rng, *, step=0.05, wall_gap=0.005,
                only_edge: int | None = None):
    """Candidate placements (anchors (N, 2), directions a (N, 2), world AABBs (N, 2, 3) of ``local``); against
    the walls along x or z only (edge ``only_edge`` of ``poly`` alone when given)."""
    lo, hi = local
    anchors, dirs = [], []
    if mode in ("wall", "corner"):
        for k, (p, q) in enumerate(zip(poly, np.roll(poly, -1, axis=0), strict=True)):
            L = float(np.linalg.norm(q - p))
            a = (q - p) / L
            if abs(a[0]) > 1e-9 and abs(a[1]) > 1e-9:  # pieces are axis-aligned boxes: only along x or z walls
                continue
            if only_edge is not None and k != only_edge:
                continue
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


def _place(layout: _Layout, poly, kind: str, parts: _Parts, rng, *, mode=None, reserve_front=0.0,
           ignore_kinds=(), near=(), clear_radius=CLEAR_RADIUS, only_edge: int | None = None):
    """Choose a placement for a piece; returns (anchor, a) or None."""
    mode = mode or _PLACEMENT[kind]
    lo = np.min([p.lo for p in parts], axis=0)
    hi = np.max([p.hi for p in parts], axis=0)
    wall_gap = 0.003 if kind in ("door", "window", "painting") else 0.005
    anchors, dirs, body = _candidates(layout, poly, np.stack([lo, hi]), mode, rng, wall_gap=wall_gap,
                                      only_edge=only_edge)
    if not len(anchors):
        return None
    reserve = body
    if reserve_front > 0:
        _, _, reserve = _candidates(layout, poly, np.stack([lo, hi + [0, 0, reserve_front]]), mode, rng,
                                    wall_gap=wall_gap, only_edge=only_edge)
        if mode == "free":  # same random grid offset is needed: recompute from the anchors
            reserve = body
    ok = layout.inside(reserve)
    if isinstance(layout, _ShapedLayout):
        ok &= layout.under_ceiling(body)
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
