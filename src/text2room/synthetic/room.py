"""Procedural ground-truth rooms for the synthetic backend: ``build_room(prompt, seed)``.

A room is a box or L-shaped shell (floor, walls and ceiling facing into the room) plus furniture made of
closed boxes (outward normals), chosen from the prompt's words. Shape words (:func:`.prompt.room_shape`) give
rooms that are not boxes instead: an angled wall, a cut corner or a bay, a curved wall, round columns, a
sloped (attic) or gabled ceiling (:func:`~.layout._choose_shaped_layout`); their floor and ceiling are meshed
as trapezoid strips that follow the walls exactly, and :meth:`SyntheticRoom.planes` lists the true planes.
Every surface is subdivided into cells of about 4 cm and coloured per vertex with procedural patterns (planks,
tiles, wallpaper, fabric, ...), so a room has on the order of 100k-300k triangles. World frame as in
:mod:`text2room.camera` (+y up); the first camera stands at the origin, ``camera_height`` above the floor.
Faces that touch another solid (the wall behind a wardrobe, the wardrobe's back) are culled: the mesh is the
surface of the union of the solids.

The steps live beside this module: :mod:`.prompt` (what the prompt asks for), :mod:`.layout` (the footprint
and where each piece goes), :mod:`.furniture` (pieces as closed boxes), :mod:`.palette` (colours and
materials), :mod:`.geometry` (subdivided surfaces, hidden-face culling) and :mod:`.textures` (the shaders).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from ..geometry import inside_polygon, polygon_distance
from ..mesh import Mesh
from . import prompt as prompt_words
from .furniture import _BUILDERS, _door, _painting, _Parts, _window
from .geometry import HIDDEN_TOLERANCE, _cull_hidden_faces, _Geometry, _lines, trapezoids
from .layout import (
    _NEAR,
    _ORDER,
    CLEAR_RADIUS,
    MAX_FURNITURE_HEIGHT,
    MAX_TALL_HEIGHT,
    TALL_KINDS,
    WALL_CLEARANCE,
    _choose_layout,
    _choose_shaped_layout,
    _Layout,
    _place,
    _ShapedLayout,
    _to_world,
    ceiling_heights,
)
from .palette import _fixture_style, _kind_style, _palette, _style_type
from .prompt import COLOR_WORDS, FURNITURE_KINDS, ROOM_TYPES, detect_room_type, furniture_in_prompt

__all__ = [
    "build_room", "SyntheticRoom", "detect_room_type", "furniture_in_prompt", "inside_polygon", "ROOM_TYPES",
    "FURNITURE_KINDS", "COLOR_WORDS", "WALL_CLEARANCE", "CLEAR_RADIUS", "CELL_SIZE", "MAX_FACES",
    "HIDDEN_TOLERANCE", "MAX_FURNITURE_HEIGHT", "MAX_TALL_HEIGHT", "TALL_KINDS",
]

CELL_SIZE = 0.04
"""Metres: the finest subdivision of a surface (coarser when the room would pass :data:`MAX_FACES`)."""
MAX_FACES = 600_000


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
    ceiling_planes: np.ndarray | None = None
    """(P, 3) rows (a, b, c): the ceiling is y = min over rows of a x + b z + c (one row: flat or
    mono-pitch, two: gabled); ``None``: flat at ``ceiling_y``, which is always the ceiling's highest point."""
    columns: list = field(default_factory=list)
    """[(centre (2,) in (x, z), radius)] of round columns from floor to ceiling, metres."""
    curved: np.ndarray | None = None
    """(K,) True for the footprint edges (vertex k to k + 1) that approximate a curved wall."""

    def ceiling_height(self, xz: np.ndarray) -> np.ndarray:
        """(n,) world y of the ceiling above points (n, 2) in (x, z)."""
        xz = np.asarray(xz, float).reshape(-1, 2)
        if self.ceiling_planes is None:
            return np.full(len(xz), float(self.ceiling_y))
        return ceiling_heights(self.ceiling_planes, xz)

    def planes(self) -> list[dict]:
        """The true planar elements of the shell: [{"name", "normal" (3,) into the room, "offset" (n . x =
        offset on the plane), "polygon" (k, 3) its outline, "holes" [(m, 3)] outlines cut out of it}] for the
        floor (name 'floor'), each ceiling plane ('ceiling' or 'ceiling_0', 'ceiling_1') and each straight
        wall ('wall_k' for footprint edge k); curved walls and columns are not planes and are left out."""
        poly, fy = self.footprint, float(self.floor_y)
        rings = [_circle(c, r) for c, r in self.columns]
        out = [{"name": "floor", "normal": [0.0, 1.0, 0.0], "offset": fy,
                "polygon": np.c_[poly[:, 0], np.full(len(poly), fy), poly[:, 1]],
                "holes": [np.c_[h[:, 0], np.full(len(h), fy), h[:, 1]] for h in rings]}]
        rows = np.array([[0.0, 0.0, float(self.ceiling_y)]]) if self.ceiling_planes is None else self.ceiling_planes
        for i, row in enumerate(rows):
            region = poly
            for j, other in enumerate(rows):
                if j != i:  # where row i is the lower one: (row_i - row_j) . (x, z, 1) <= 0
                    region = _clip_half_plane(region, row - other)
            if len(region) < 3:
                continue
            n = np.array([row[0], -1.0, row[1]])
            n /= np.linalg.norm(n)

            def lift(xz, row=row):
                return np.c_[xz[:, 0], xz @ row[:2] + row[2], xz[:, 1]]

            out.append({"name": "ceiling" if len(rows) == 1 else f"ceiling_{i}", "normal": n.tolist(),
                        "offset": float(-row[2] / np.linalg.norm([row[0], -1.0, row[1]])),
                        "polygon": lift(region), "holes": [lift(h) for h in rings]})
        curved = np.zeros(len(poly), bool) if self.curved is None else self.curved
        for k, (p, q) in enumerate(zip(poly, np.roll(poly, -1, axis=0), strict=True)):
            if curved[k]:
                continue
            a = (q - p) / np.linalg.norm(q - p)
            n = np.array([-a[1], 0.0, a[0]])
            top = _edge_top(self, p, q)
            polygon = np.concatenate([[[p[0], fy, p[1]], [q[0], fy, q[1]]], top[::-1]])
            out.append({"name": f"wall_{k}", "normal": n.tolist(), "offset": float(n[0] * p[0] + n[2] * p[1]),
                        "polygon": polygon, "holes": []})
        for pl in out:
            pl["polygon"] = np.asarray(pl["polygon"], float)
        return out

    def shell_info(self) -> dict:
        """The shell as plain JSON-able data (what ``run.json`` records under "room"): ``floor_y``,
        ``ceiling_y`` (the highest point), ``footprint``, ``ceiling_planes``, ``columns`` and ``planes``."""
        rows = np.array([[0.0, 0.0, float(self.ceiling_y)]]) if self.ceiling_planes is None else self.ceiling_planes
        return {
            "floor_y": float(self.floor_y), "ceiling_y": float(self.ceiling_y),
            "footprint": np.asarray(self.footprint).tolist(),
            "ceiling_planes": np.asarray(rows, float).tolist(),
            "columns": [{"center": [float(c[0]), float(c[1])], "radius": float(r)} for c, r in self.columns],
            "planes": [{"name": p["name"], "normal": [float(x) for x in p["normal"]], "offset": float(p["offset"]),
                        "polygon": np.asarray(p["polygon"]).tolist(),
                        "holes": [np.asarray(h).tolist() for h in p["holes"]]} for p in self.planes()],
        }

    @property
    def camera_height(self) -> float:
        """Metres from the floor up to the first camera (the origin)."""
        return -self.floor_y

    @property
    def height(self) -> float:
        """Metres from the floor to the ceiling."""
        return self.ceiling_y - self.floor_y

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) min/max corner of the room's interior."""
        lo, hi = self.footprint.min(0), self.footprint.max(0)
        return np.array([[lo[0], self.floor_y, lo[1]], [hi[0], self.ceiling_y, hi[1]]])

    def wall_distance(self, xz: np.ndarray) -> np.ndarray:
        """(n,) distance of points (n, 2) in (x, z) to the nearest wall or column (ignores inside/outside)."""
        d = polygon_distance(xz, self.footprint)
        for c, r in self.columns:
            d = np.minimum(d, np.abs(np.linalg.norm(np.asarray(xz, float).reshape(-1, 2) - c, axis=1) - r))
        return d

    def inside_footprint(self, xz: np.ndarray) -> np.ndarray:
        """(n,) True where points (n, 2) in (x, z) lie inside the walls (and outside every column)."""
        ok = inside_polygon(xz, self.footprint)
        for c, r in self.columns:
            ok &= np.linalg.norm(np.asarray(xz, float).reshape(-1, 2) - c, axis=1) > r
        return ok

    def contains(self, points: np.ndarray, margin: float = 0.1) -> np.ndarray:
        """(n,) True where points (n, 3) lie in the free space: inside the walls by ``margin``, between floor
        and ceiling by ``margin``, and at least ``margin`` outside every furniture box."""
        pts = np.asarray(points, float).reshape(-1, 3)
        xz = pts[:, [0, 2]]
        ok = self.inside_footprint(xz) & (self.wall_distance(xz) >= margin)
        ok &= (pts[:, 1] >= self.floor_y + margin) & (pts[:, 1] <= self.ceiling_height(xz) - margin)
        if len(self.boxes):
            idx = np.flatnonzero(ok)
            for start in range(0, len(idx), 4096):
                sel = idx[start:start + 4096]
                p = pts[sel, None, :]
                inside = cast(np.ndarray,
                              ((p > self.boxes[None, :, 0] - margin) & (p < self.boxes[None, :, 1] + margin)).all(-1))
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


def build_room(prompt: str, seed: int = 0) -> SyntheticRoom:
    """A procedural ground-truth room for ``prompt``; deterministic for (prompt, seed).

    Box or L-shaped footprint of about 3.6-5 m; the origin is the first camera position (>= 1.4 m from every
    wall, ``camera_height`` in [1.3, 1.6] m above the floor); furniture from the prompt's words (else the room
    type's defaults) against the walls, outside a clear cylinder of radius 1.1 m around the origin's vertical.
    A prompt with shape words (:func:`.prompt.room_shape`) gets that shape instead; every other prompt draws
    exactly what it drew before shapes existed.
    """
    prompt = str(prompt)
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(prompt.encode("utf-8"))])
    tokens = set(prompt_words._tokens(prompt))
    room_type = detect_room_type(prompt)
    requested = _requested_furniture(prompt, room_type, rng)
    style_type = _style_type(room_type, requested)
    hints = prompt_words._color_hints(prompt)

    camera_height = float(rng.uniform(1.3, 1.6))
    floor_y = -camera_height
    room_h = float(rng.uniform(2.5, 2.9))
    ceiling_y = floor_y + room_h

    shape = prompt_words.room_shape(prompt)
    shaped = prompt_words.asks_for_shape(shape)  # else exactly the draws of a box or an L room
    layout = (_choose_shaped_layout(len(requested), shape, floor_y, room_h, camera_height, rng) if shaped
              else _choose_layout(len(requested), tokens, floor_y, rng))
    poly = layout.polygon()
    pal = _palette(rng, room_type, style_type, hints, tokens)
    furnisher = _Furnisher(layout, poly, pal, hints, rng)
    extra: dict = {}
    if isinstance(layout, _ShapedLayout):
        for c, r in layout.columns:  # furniture keeps clear of the columns
            box = np.array([[c[0] - r, floor_y, c[1] - r], [c[0] + r, floor_y + 9.0, c[1] + r]])
            layout.placed.append(("column", box, False))
        extra = {"ceiling_planes": layout.planes, "columns": layout.columns, "curved": layout.curved}
    furnisher.put_furniture(requested)
    fixtures = furnisher.put_fixtures(style_type, tokens)
    if isinstance(layout, _ShapedLayout):
        mesh, face_object, boxes, box_kinds = _shaped_room_mesh(layout, furnisher.pieces, pal, rng)
        ceiling_y = float(mesh.vertices[:, 1].max())
    else:
        mesh, face_object, boxes, box_kinds = _room_mesh(layout, poly, room_h, furnisher.pieces, pal, rng)
    return SyntheticRoom(
        face_object=face_object,
        mesh=mesh, prompt=prompt, room_type=room_type, furniture=furnisher.furniture, floor_y=floor_y,
        ceiling_y=ceiling_y, footprint=poly, boxes=np.stack(boxes) if boxes else np.zeros((0, 2, 3)),
        box_kinds=box_kinds, fixtures=fixtures, requested=list(requested), seed=int(seed), **extra,
    )


# ----------------------------------------------------------------------------------------------------------
# The steps of build_room, in the order they draw from the room's random generator
# ----------------------------------------------------------------------------------------------------------

def _requested_furniture(prompt: str, room_type: str, rng) -> list[str]:
    """Kinds to place, one entry per piece, in placement order: the furniture the prompt names, else the room
    type's defaults plus (with probability 0.7) one of its extras."""
    counts = furniture_in_prompt(prompt)
    if counts:
        return [k for k in _ORDER for _ in range(counts.get(k, 0))]
    base, extras = prompt_words._DEFAULTS[room_type]
    requested = list(base)
    if rng.random() < 0.7:
        requested.append(extras[int(rng.integers(len(extras)))])
    return sorted(requested, key=_ORDER.index)


class _Furnisher:
    """Places the pieces of a room one at a time, each clear of those placed before it."""

    def __init__(self, layout: _Layout, poly: np.ndarray, pal: dict, hints: dict, rng):
        self.layout, self.poly, self.pal, self.hints, self.rng = layout, poly, pal, hints, rng
        self.pieces: list[tuple[str, _Parts, np.ndarray]] = []  # kind, local parts, world AABBs per part
        self.furniture: list[str] = []  # the kinds of furniture placed (fixtures are not listed)

    def put(self, kind, builder, *, mode=None, reserve_front=0.0, ignore=(), tries=(1.0, 0.85, 0.7), record=True,
            only_edge=None, **kw) -> bool:
        """Build ``kind`` at each scale of ``tries`` until :func:`~.layout._place` finds it a place; keep
        ``reserve_front`` metres in front of it free (a door's swing). False when it fits nowhere."""
        rng, layout = self.rng, self.layout
        st = _kind_style(kind, self.pal, self.hints, rng) if kind in _BUILDERS else _fixture_style(self.pal, rng)
        for k in tries:
            parts = builder(rng, st, k, **kw)
            where = _place(layout, self.poly, kind, parts, rng, mode=mode, reserve_front=reserve_front,
                           ignore_kinds=ignore, near=_NEAR.get(kind, ()), only_edge=only_edge)
            if where is None:
                continue
            anchor, a = where
            world = _to_world(parts, anchor, a, layout.floor_y)
            res = np.stack([world[:, 0].min(0), world[:, 1].max(0)])
            if reserve_front > 0:
                n = np.array([-a[1], a[0]])
                ext = np.array([n[0], 0, n[1]]) * reserve_front
                res = np.stack([np.minimum(res[0], res[0] + ext), np.maximum(res[1], res[1] + ext)])
            layout.placed.append((kind, res, kind == "rug"))
            self.pieces.append((kind, parts, world))
            if record:
                self.furniture.append(kind)
            return True
        return False

    def put_furniture(self, requested: list[str]) -> None:
        for kind in requested:
            self.put(kind, _BUILDERS[kind], ignore=("table", "coffee_table", "chair") if kind == "rug" else ())

    def put_fixtures(self, style_type: str, tokens: set[str]) -> list[str]:
        """A door, windows (1-2, bathrooms 0-1, at least one when the prompt names one) and 0-2 paintings (at
        least 2 when the prompt names art); returns the fixtures placed."""
        rng = self.rng
        fixtures: list[str] = []
        bay = getattr(self.layout, "bay_edge", None)
        if bay is not None and self.put("window", _window, mode="wall", tries=(1.0, 1.0, 1.0), record=False,
                                        only_edge=bay, curtains=bool(tokens & {"curtain", "curtains", "drapes"})):
            fixtures.append("window")  # a bay window: in the bay's front wall, before anything else takes it
        if self.put("door", _door, mode="wall", reserve_front=0.7, tries=(1.0,), record=False):
            fixtures.append("door")
        n_windows = int(rng.integers(0, 2)) if style_type == "bathroom" else int(rng.integers(1, 3))
        curtains = bool(tokens & {"curtain", "curtains", "drapes"})
        for _ in range(max(n_windows, 1 if {"window", "windows"} & tokens else 0)):
            if self.put("window", _window, mode="wall", tries=(1.0, 1.0), record=False, curtains=curtains):
                fixtures.append("window")
        n_paint = int(rng.integers(0, 3))
        if tokens & {"painting", "paintings", "picture", "pictures", "poster", "posters", "art", "artwork"}:
            n_paint = max(n_paint, 2)
        for _ in range(n_paint):
            if self.put("painting", _painting, mode="wall", tries=(1.0, 1.0), record=False):
                fixtures.append("painting")
        return fixtures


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


def _clip_half_plane(poly: np.ndarray, row: np.ndarray) -> np.ndarray:
    """The part of polygon (K, 2) where row . (x, z, 1) <= 0 (Sutherland-Hodgman)."""
    f = poly @ row[:2] + row[2]
    out = []
    for k in range(len(poly)):
        j = (k + 1) % len(poly)
        if f[k] <= 0:
            out.append(poly[k])
        if (f[k] < 0 < f[j]) or (f[j] < 0 < f[k]):
            t = f[k] / (f[k] - f[j])
            out.append(poly[k] + t * (poly[j] - poly[k]))
    return np.array(out).reshape(-1, 2)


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


def _edge_top(room: SyntheticRoom, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(k, 3) the top edge of the wall p -> q, from p to q, with a corner where the ceiling kinks."""
    f = np.array([0.0, *_kinks(room.ceiling_planes, p, q), 1.0])
    xz = p + f[:, None] * (q - p)
    return np.c_[xz[:, 0], room.ceiling_height(xz), xz[:, 1]]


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
