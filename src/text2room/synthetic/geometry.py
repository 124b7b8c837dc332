"""Geometry of the synthetic rooms: subdivided, per-vertex textured surfaces packed into a
:class:`~text2room.mesh.Mesh`, polygon tests in the floor plane and the culling of hidden faces.

Coordinates are metres in the world frame of :mod:`text2room.camera` (+y up); floor-plan points are (x, z).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Literal, overload

import numpy as np

from ..geometry import inside_polygon
from ..mesh import Mesh
from .textures import SHADERS, ShaderContext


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
    segs = [np.linspace(p, q, max(1, int(math.ceil((q - p) / cell - 1e-6))) + 1)[:-1]
            for p, q in zip(pts[:-1], pts[1:], strict=True)]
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

    def grid(self, origin, du, dv, su, sv, mat, *, c1, c2=None, pid=0, s0=None, t0=None, keep=None):
        """Vertices origin + su_i du + sv_j dv (du, dv unit); normal du x dv; ``keep`` (nu, nv) cell mask.

        Material ``mat`` with colours ``c1``, ``c2`` (RGB; ``c2`` None: ``c1``) and surface id ``pid``;
        texture coordinates start at ``s0``, ``t0`` (metres; None: the origin's along ``du``, ``dv``)."""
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

    def quad(self, origin, u, v, mat, c1, *, c2=None, pid=0):
        u, v = np.asarray(u, float), np.asarray(v, float)
        lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
        su = np.linspace(0, lu, max(1, int(math.ceil(lu / self.cell - 1e-6))) + 1)
        sv = np.linspace(0, lv, max(1, int(math.ceil(lv / self.cell - 1e-6))) + 1)
        self.grid(origin, u / lu, v / lv, su, sv, mat, c1=c1, c2=c2, pid=pid)

    def box(self, lo, hi, mat, c1, *, c2=None, pid=0):
        """Closed axis-aligned box with outward normals, every face subdivided."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        d = hi - lo
        X, Y, Z = np.eye(3)
        self.quad(lo, Z * d[2], Y * d[1], mat, c1, c2=c2, pid=pid)  # -x
        self.quad([hi[0], lo[1], lo[2]], Y * d[1], Z * d[2], mat, c1, c2=c2, pid=pid)  # +x
        self.quad(lo, X * d[0], Z * d[2], mat, c1, c2=c2, pid=pid)  # -y
        self.quad([lo[0], hi[1], lo[2]], Z * d[2], X * d[0], mat, c1, c2=c2, pid=pid)  # +y
        self.quad(lo, Y * d[1], X * d[0], mat, c1, c2=c2, pid=pid)  # -z
        self.quad([lo[0], lo[1], hi[2]], X * d[0], Y * d[1], mat, c1, c2=c2, pid=pid)  # +z

    def sheet(self, P, S, T, mat, c1, *, c2=None, pid=0, normal=None):
        """A mapped grid: vertices ``P`` (nu + 1, nv + 1, 3) with texture coordinates ``S``, ``T`` (nu + 1,
        nv + 1), two triangles per cell; faces turned to face along ``normal`` (3,) when given, zero-area
        triangles (a cell that narrows to a point) dropped."""
        P = np.asarray(P, float)
        nu, nv = P.shape[0] - 1, P.shape[1] - 1
        P = P.reshape(-1, 3)
        faces = _grid_faces(nu, nv)
        tri = P[faces]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(cross, axis=1)
        faces = faces[area2 > 1e-10]
        if normal is not None and len(faces) and float((cross[area2 > 1e-10] @ np.asarray(normal, float)).sum()) < 0:
            faces = faces[:, [0, 2, 1]]
        S, T = np.asarray(S, float).reshape(-1), np.asarray(T, float).reshape(-1)
        Sg, Tg = S.reshape(nu + 1, nv + 1), T.reshape(nu + 1, nv + 1)
        ds = np.repeat(np.abs(np.diff(Sg, axis=0)).mean() if nu else 0.0, len(P))
        dt = np.repeat(np.abs(np.diff(Tg, axis=1)).mean() if nv else 0.0, len(P))
        c2 = c1 if c2 is None else c2
        self.chunks.append((P, S, T, ds, dt, faces + self.n_vertices, self._mat(mat), np.asarray(c1, float),
                            np.asarray(c2, float), int(pid), len(P)))
        self.n_vertices += len(P)
        self.n_faces += len(faces)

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
            context = ShaderContext(S[sel], T[sel], c1[sel], c2[sel], pid[sel], ds[sel], dt[sel], self.seed)
            colors[sel] = SHADERS[name](context)
        return Mesh(P, np.clip(colors, 0, 1), faces)


def trapezoids(rings: list[np.ndarray], cuts=()) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
    """The region inside the closed polygons ``rings`` (even-odd rule: an outline and its holes), cut into
    trapezoids between vertical lines (constant first coordinate u) at every vertex and at ``cuts``:
    [(u0, u1, lo (2,), hi (2,))], ``lo``/``hi`` the second coordinate of the lower/upper side at u0 and u1."""
    edges = np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], 1) for r in rings])  # (E, 2, 2)
    us = np.unique(np.round(np.concatenate([np.concatenate(rings)[:, 0], np.asarray(cuts, float)]), 9))
    out = []
    for u0, u1 in zip(us[:-1], us[1:], strict=True):
        if u1 - u0 < 1e-9:
            continue
        a, b = edges[:, 0], edges[:, 1]
        spans = (np.minimum(a[:, 0], b[:, 0]) <= u0 + 1e-9) & (np.maximum(a[:, 0], b[:, 0]) >= u1 - 1e-9)
        spans &= np.abs(b[:, 0] - a[:, 0]) > 1e-12
        e = edges[spans]
        w = [e[:, 0, 1] + (u - e[:, 0, 0]) * (e[:, 1, 1] - e[:, 0, 1]) / (e[:, 1, 0] - e[:, 0, 0]) for u in (u0, u1)]
        order = np.argsort(w[0] + w[1])
        w0, w1 = w[0][order], w[1][order]
        for k in range(0, len(order) - 1, 2):
            out.append((float(u0), float(u1), np.array([w0[k], w1[k]]), np.array([w0[k + 1], w1[k + 1]])))
    return out


HIDDEN_TOLERANCE = 0.008
"""Metres: a face whose corners all lie within this of the inside of another box is hidden (touching parts),
and so is a part's face whose corners, moved this far along its normal, all leave the room (it touches the
floor, a wall or the ceiling)."""


@overload
def _cull_hidden_faces(mesh: Mesh, face_pid: np.ndarray, boxes: list, box_pids: list,
                       shell: tuple[np.ndarray, float, float] | None = None,
                       return_kept: Literal[False] = False) -> Mesh: ...
@overload
def _cull_hidden_faces(mesh: Mesh, face_pid: np.ndarray, boxes: list, box_pids: list,
                       shell: tuple[np.ndarray, float, float] | None = None, *,
                       return_kept: Literal[True]) -> tuple[Mesh, np.ndarray]: ...
def _cull_hidden_faces(mesh: Mesh, face_pid: np.ndarray, boxes: list, box_pids: list,
                       shell: tuple[np.ndarray, float, float] | None = None,
                       return_kept: bool = False) -> Mesh | tuple[Mesh, np.ndarray]:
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
    # a face lies in an axis-aligned box iff its corners' per-axis minimum and maximum do: one box at a time,
    # over the faces whose minimum x can pass (sorted by it); the same comparisons, in the same floats, as
    # corner by corner against every box
    lo, hi = tri.min(1), tri.max(1)  # (M, 3)
    order = np.argsort(lo[:, 0], kind="stable")
    x_sorted = lo[order, 0]
    reach = float(tol.max(initial=0.0)) + 1e-5  # wider than any face's own bound, so no candidate is missed
    for b in range(len(B)):
        i0, i1 = np.searchsorted(x_sorted, [B[b, 0, 0] - reach, B[b, 1, 0] + reach])
        f = order[i0:i1]
        inside = ((lo[f] > B[b, 0] - tol[f] - 1e-6) & (hi[f] < B[b, 1] + tol[f] + 1e-6)).all(1)
        hidden[f[inside & (face_pid[f] != pids[b])]] = True
    if shell is not None:  # a part's face whose corners, moved the tolerance along its normal, leave the room
        footprint, floor_y, ceiling_y = shell
        part = np.flatnonzero(face_pid > 3)
        moved = (tri[part] + HIDDEN_TOLERANCE * normals[part, None, :]).reshape(-1, 3)
        out = ~inside_polygon(moved[:, [0, 2]], footprint) | (moved[:, 1] < floor_y) | (moved[:, 1] > ceiling_y)
        hidden[part[out.reshape(-1, 3).all(1)]] = True
    out = Mesh(mesh.vertices, mesh.colors, mesh.faces[~hidden]).compact()
    return (out, ~hidden) if return_kept else out
