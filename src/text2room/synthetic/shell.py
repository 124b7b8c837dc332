"""The mesh of a synthetic room (:func:`_room_mesh`, :func:`_shaped_room_mesh`): the shell (floor, ceiling and
walls facing into the room), the baseboards and the placed pieces as closed boxes, subdivided and textured
(:mod:`.geometry`, :mod:`.textures`) with the faces that touch another solid culled.

Metres, world frame of :mod:`text2room.camera` (+y up); floor-plan points are (x, z).
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import inside_polygon
from ..mesh import Mesh
from .geometry import _cull_hidden_faces, _Geometry, _lines, trapezoids
from .layout import _Layout, _ShapedLayout, ceiling_heights

CELL_SIZE = 0.04
"""Metres: the finest subdivision of a surface (coarser when the room would pass :data:`MAX_FACES`)."""
MAX_FACES = 600_000


def _room_mesh(layout: _Layout, poly: np.ndarray, room_h: float, pieces: list, pal: dict,
               rng) -> tuple[Mesh, np.ndarray, list[np.ndarray], list[str]]:
    """(mesh, (M,) object id per face, (2, 3) box per baseboard and part, kind per box) of the shell and the
    pieces, hidden faces culled. ``poly``: the footprint (``layout.polygon()``); ``room_h``: metres from the
    floor to the (flat) ceiling."""
    floor_y = layout.floor_y
    ceiling_y = floor_y + room_h
    geo = _Geometry(_cell_size(poly, room_h, pieces), int(rng.integers(1 << 20)))
    _add_shell(geo, layout, poly, room_h, pal, rng)
    boxes, box_kinds, box_pids = _add_baseboards(geo, poly, floor_y, pal)
    part_object = _add_pieces(geo, pieces, boxes, box_kinds, box_pids)
    mesh = geo.build()
    mesh, kept = _cull_hidden_faces(mesh, geo.face_pid, boxes, box_pids, shell=(poly, floor_y, ceiling_y),
                                    return_kept=True)
    return mesh, part_object[geo.face_pid[kept]], boxes, box_kinds


def _cell_size(poly: np.ndarray, room_h: float, pieces: list) -> float:
    """Metres: :data:`CELL_SIZE`, or coarser where the room's surface area would pass :data:`MAX_FACES`."""
    floor_area = float(abs(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])) / 2)
    perimeter = float(np.sum(np.linalg.norm(np.roll(poly, -1, 0) - poly, axis=1)))
    area = 2 * floor_area + perimeter * room_h
    for _, parts, _ in pieces:
        for p in parts:
            d = p.hi - p.lo
            area += 2 * (d[0] * d[1] + d[1] * d[2] + d[0] * d[2])
    return max(CELL_SIZE, math.sqrt(2.0 * area / (0.9 * MAX_FACES)))


def _add_shell(geo: _Geometry, layout: _Layout, poly: np.ndarray, room_h: float, pal: dict, rng) -> None:
    """The floor and the ceiling ``room_h`` metres above it (the L's cut-out corner left out) and the walls;
    draws whether the floor's planks run along x."""
    cell = geo.cell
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
    fy, cy = layout.floor_y, layout.floor_y + room_h
    # floor: normal +y = z x x
    geo.grid([0, fy, 0], [0, 0, 1], [1, 0, 0], zs, xs, pal["floor_mat"], c1=pal["floor"], c2=pal["floor_c2"],
             pid=1, s0=0.0, t0=0.0, keep=keep)
    if planks_along_x:  # swap the texture axes of the floor chunk (s along x)
        P, S, T, ds, dt, *rest = geo.chunks[-1]
        geo.chunks[-1] = (P, T, S, dt, ds, *rest)
    # ceiling: normal -y = x x z
    geo.grid([0, cy, 0], [1, 0, 0], [0, 0, 1], xs, zs, "paint", c1=pal["ceiling"], c2=pal["ceiling"], pid=2,
             s0=0.0, t0=0.0, keep=keep.T)
    # walls: normal inward (polygon is counter-clockwise in (x, z))
    s_acc = 0.0
    for p, q in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        L = float(np.linalg.norm(q - p))
        a = (q - p) / L
        su = np.linspace(0, L, max(1, int(math.ceil(L / cell - 1e-6))) + 1)
        sv = np.linspace(0, room_h, max(1, int(math.ceil(room_h / cell - 1e-6))) + 1)
        geo.grid([p[0], fy, p[1]], [a[0], 0, a[1]], [0, 1, 0], su, sv, pal["wall_mat"], c1=pal["walls"],
                 c2=pal["wall_c2"], pid=3, s0=s_acc, t0=0.0)
        s_acc += L


def _add_baseboards(geo: _Geometry, poly: np.ndarray, floor_y: float, pal: dict) -> tuple[list, list, list]:
    """8 cm high, 1.5 cm deep boards along the walls: (boxes (2, 3), kinds, part ids), to which
    :func:`_add_pieces` appends."""
    boxes, box_kinds, box_pids = [], [], []
    base_col = pal["white"] * 0.95
    for p, q in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        L = float(np.linalg.norm(q - p))
        a = (q - p) / L
        if abs(a[0]) > 1e-9 and abs(a[1]) > 1e-9:  # a box along an angled or curved wall would stick out
            continue
        n = np.array([-a[1], a[0]])
        c = [p, q, p + 0.015 * n, q + 0.015 * n]
        mn, mx = np.min(c, 0), np.max(c, 0)
        lo, hi = np.array([mn[0], floor_y, mn[1]]), np.array([mx[0], floor_y + 0.08, mx[1]])
        geo.box(lo, hi, "plain", base_col, pid=4)
        boxes.append(np.stack([lo, hi]))
        box_kinds.append("baseboard")
        box_pids.append(4)
    return boxes, box_kinds, box_pids


def _add_pieces(geo: _Geometry, pieces: list, boxes: list, box_kinds: list, box_pids: list) -> np.ndarray:
    """Every part of every piece as a box (part ids from 10); returns the lookup part id -> piece number."""
    pid = 10
    pid_object = {}  # part id -> piece number (1, 2, ...); the shell's ids (1-4) are object 0
    for piece, (kind, parts, world) in enumerate(pieces, start=1):
        for part, wb in zip(parts, world, strict=True):
            pid_object[pid] = piece
            mat = "plain" if part.mat == "dark_plain" else part.mat
            if mat == "wood" and float(np.mean(part.c1)) > 0.8:  # white-painted wood: no grain
                mat = "paint"
            geo.box(wb[0], wb[1], mat, part.c1, c2=part.c2, pid=pid)
            boxes.append(wb)
            box_kinds.append(kind)
            box_pids.append(pid)
            pid += 1
    lookup = np.zeros(pid + 1, np.int64)
    for part_id, piece in pid_object.items():
        lookup[part_id] = piece
    return lookup


# ----------------------------------------------------------------------------------------------------------
# Rooms that are not boxes: angled and curved walls, columns, sloped and gabled ceilings
# ----------------------------------------------------------------------------------------------------------

COLUMN_SEGMENTS = 48
"""Sides of the polygon that stands for a round column (its flats are 0.5 mm deep at a radius of 0.25 m)."""


def _circle(centre: np.ndarray, r: float, n: int = COLUMN_SEGMENTS) -> np.ndarray:
    """(n, 2) counter-clockwise polygon on the circle (its vertices on it) in (x, z)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.asarray(centre, float) + r * np.stack([np.cos(a), np.sin(a)], -1)


def _kinks(planes: np.ndarray | None, p: np.ndarray, q: np.ndarray) -> list[float]:
    """Fractions in (0, 1) along p -> q where the lowest ceiling plane changes (a gable's ridge)."""
    if planes is None or len(planes) < 2:
        return []
    out = []
    for i in range(len(planes)):
        for j in range(i + 1, len(planes)):
            d = planes[i] - planes[j]
            f0, f1 = float(p @ d[:2] + d[2]), float(q @ d[:2] + d[2])
            if (f0 < 0 < f1) or (f1 < 0 < f0):
                out.append(f0 / (f0 - f1))
    return sorted(out)


def _shaped_room_mesh(layout: _ShapedLayout, pieces: list, pal: dict,
                      rng) -> tuple[Mesh, np.ndarray, list[np.ndarray], list[str]]:
    """:func:`_room_mesh` for a :class:`~.layout._ShapedLayout`: the shell meshed by :func:`_add_shaped_shell`,
    baseboards along the walls that run along x or z only."""
    poly, floor_y = layout.poly, layout.floor_y
    lo, hi = poly.min(0), poly.max(0)
    grid = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 41), np.linspace(lo[1], hi[1], 41)), -1).reshape(-1, 2)
    top = float(ceiling_heights(layout.planes, np.concatenate([poly, grid[inside_polygon(grid, poly)]])).max())
    geo = _Geometry(_cell_size(poly, top - floor_y, pieces), int(rng.integers(1 << 20)))
    _add_shaped_shell(geo, layout, pal, rng)
    boxes, box_kinds, box_pids = _add_baseboards(geo, poly, floor_y, pal)
    part_object = _add_pieces(geo, pieces, boxes, box_kinds, box_pids)
    mesh = geo.build()
    mesh, kept = _cull_hidden_faces(mesh, geo.face_pid, boxes, box_pids,
                                    shell=(poly, floor_y, float(mesh.vertices[:, 1].max())), return_kept=True)
    return mesh, part_object[geo.face_pid[kept]], boxes, box_kinds


def _add_shaped_shell(geo: _Geometry, layout: _ShapedLayout, pal: dict, rng) -> None:
    """Floor and ceiling as trapezoid strips of the footprint less the columns (cut along a gable's ridge),
    the ceiling lifted onto its planes; walls (and the columns' sides) as vertical strips up to the ceiling.
    Draws whether the floor's planks run along x."""
    cell, fy, planes = geo.cell, layout.floor_y, layout.planes
    planks_along_x = rng.random() < 0.5
    columns = [_circle(c, r) for c, r in layout.columns]
    rings = [layout.poly] + columns
    axis, cuts = 0, []
    if len(planes) == 2:  # slab across the ridge, cut at it
        axis = 0 if abs(planes[0, 0] - planes[1, 0]) > abs(planes[0, 1] - planes[1, 1]) else 1
        d = planes[0] - planes[1]
        cuts = [-d[2] / d[axis]]
    swap = [axis, 1 - axis]
    for u0, u1, lo, hi in trapezoids([r[:, swap] for r in rings], cuts):
        nu = max(1, int(math.ceil((u1 - u0) / cell - 1e-6)))
        nv = max(1, int(math.ceil(float(np.max(hi - lo)) / cell - 1e-6)))
        f = np.linspace(0, 1, nu + 1)[:, None]
        u = np.broadcast_to(u0 + f * (u1 - u0), (nu + 1, nv + 1))
        bottom, width = lo[0] + f * (lo[1] - lo[0]), (hi[0] - lo[0]) + f * ((hi[1] - lo[1]) - (hi[0] - lo[0]))
        w = bottom + np.linspace(0, 1, nv + 1)[None, :] * width
        x, z = (u, w) if axis == 0 else (w, u)
        S, T = (x, z) if planks_along_x else (z, x)
        geo.sheet(np.stack([x, np.full_like(x, fy), z], -1), S, T, pal["floor_mat"], pal["floor"],
                  c2=pal["floor_c2"], pid=1, normal=(0, 1, 0))
        y = ceiling_heights(planes, np.stack([x.ravel(), z.ravel()], -1)).reshape(x.shape)
        geo.sheet(np.stack([x, y, z], -1), x, z, "paint", pal["ceiling"], c2=pal["ceiling"], pid=2,
                  normal=(0, -1, 0))
    s_acc = 0.0
    for ring, mat, c1, c2 in [(layout.poly, pal["wall_mat"], pal["walls"], pal["wall_c2"])] + [
            (c[::-1], "paint", pal["white"], pal["white"]) for c in columns]:
        for p, q in zip(ring, np.roll(ring, -1, axis=0), strict=True):
            L = float(np.linalg.norm(q - p))
            a = (q - p) / L
            su = _lines(0.0, L, cell, [k * L for k in _kinks(planes, p, q)])
            xz = p + su[:, None] * a
            h = ceiling_heights(planes, xz) - fy
            nv = max(1, int(math.ceil(float(h.max()) / cell - 1e-6)))
            t = np.linspace(0, 1, nv + 1)[None, :]
            P = np.stack([np.broadcast_to(xz[:, :1], (len(su), nv + 1)), fy + t * h[:, None],
                          np.broadcast_to(xz[:, 1:], (len(su), nv + 1))], -1)
            S = np.broadcast_to(s_acc + su[:, None], (len(su), nv + 1))
            geo.sheet(P, S, t * h[:, None], mat, c1, c2=c2, pid=3, normal=(-a[1], 0, a[0]))
            s_acc += L
