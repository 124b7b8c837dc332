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
and where each piece goes), :mod:`.furniture` and :mod:`.fixtures` (pieces as closed boxes), :mod:`.palette`
(colours and materials), :mod:`.shell` (the room's mesh: shell, baseboards, pieces), :mod:`.geometry`
(subdivided surfaces, hidden-face culling) and :mod:`.textures` (the shaders).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from ..geometry import inside_polygon, polygon_distance
from ..mesh import Mesh
from . import prompt as prompt_words
from .fixtures import _door, _painting, _window
from .furniture import _BUILDERS, _Parts
from .geometry import HIDDEN_TOLERANCE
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
from .shell import CELL_SIZE, MAX_FACES, _circle, _kinks, _room_mesh, _shaped_room_mesh

__all__ = [
    "build_room", "SyntheticRoom", "detect_room_type", "furniture_in_prompt", "inside_polygon", "ROOM_TYPES",
    "FURNITURE_KINDS", "COLOR_WORDS", "WALL_CLEARANCE", "CLEAR_RADIUS", "CELL_SIZE", "MAX_FACES",
    "HIDDEN_TOLERANCE", "MAX_FURNITURE_HEIGHT", "MAX_TALL_HEIGHT", "TALL_KINDS",
]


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


# ----------------------------------------------------------------------------------------------------------
# Rooms that are not boxes: their true planes (SyntheticRoom.planes); their mesh is built in .shell
# ----------------------------------------------------------------------------------------------------------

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


def _edge_top(room: SyntheticRoom, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(k, 3) the top edge of the wall p -> q, from p to q, with a corner where the ceiling kinks."""
    f = np.array([0.0, *_kinks(room.ceiling_planes, p, q), 1.0])
    xz = p + f[:, None] * (q - p)
    return np.c_[xz[:, 0], room.ceiling_height(xz), xz[:, 1]]
