"""Mesh fusion (§3.3): back-project, triangulate, filter stretched faces, stitch to the existing mesh.

Each 2x2 pixel quad ``a=(i, j), b=(i, j+1), c=(i+1, j), d=(i+1, j+1)`` forms faces ``(a, c, b)`` and
``(b, c, d)``, wound so that the normal points towards the camera. Pixels inside the fusion mask get new
vertices (the aligned depth back-projected, Eq. 5); pixels outside it reuse the existing vertex that the
render saw there (the corner of the hit face nearest the hit point), so new faces continue the existing
surface at the mask border with no seam gap.

Filters (Fig. 5b): a face is dropped if any edge is longer than δ_edge (metres) or if ``n·v <= δ_sn``, with
``n`` its unit normal and ``v`` the unit direction from the face centroid to the camera centre — a face seen
head-on has ``n·v = 1``, one seen edge-on ``0``.

This is :class:`~text2room.method.fusion.MeshFusion`; consensus fusion (:mod:`.consensus`) builds on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...camera import View, project, unproject, unproject_parts
from ...config import FusionConfig
from ...geometry import edge_lengths, face_crosses
from ...mesh import Mesh
from ..render import Render


@dataclass
class FusionResult:
    mesh: Mesh | None
    """The fused mesh (None from :func:`fuse_frame`, whose result is applied with :meth:`FusedMesh.add`)."""
    n_new_faces: int
    n_new_vertices: int
    n_removed_faces: int
    n_filtered_faces: int
    """Candidate faces dropped by the two stretch filters."""
    new_vertex_pixels: np.ndarray | None = None
    """(n_new_vertices,) flat pixel index (i * W + j) each new vertex was back-projected from, in order."""
    new_vertices: np.ndarray | None = None
    """(n_new_vertices, 3) float32 world points appended after the existing vertices."""
    new_colors: np.ndarray | None = None
    new_faces: np.ndarray | None = None
    """(n_new_faces, 3) int64 faces appended after the kept ones; indices into the existing vertices followed
    by ``new_vertices``."""
    replaced: np.ndarray | None = None
    """(M,) bool over the input mesh's faces: those the new content replaces (removed), or None."""


class FusedMesh:
    """The mesh under construction, in growable buffers, so that a frame costs what it adds, not the mesh's size.

    Appending vertices and faces is amortised O(added) (capacity doubles); removing faces only marks them
    dead (a face's slot keeps its index until :meth:`compact_slots`, which runs when the dead outnumber the
    live). :meth:`view` is the buffers as a :class:`Mesh` *with* the dead faces (so that face ids stay valid
    within a frame), :attr:`alive` says which slots are live, and :meth:`to_mesh` is the live mesh, exactly the
    one that appending and removing on a plain :class:`Mesh` would give (the live faces keep their order).
    Vertices are never removed. ``weights`` are the consensus weights per vertex (see
    :mod:`text2room.method.fusion.consensus`).
    """

    def __init__(self, mesh: Mesh | None = None, weights: np.ndarray | None = None):
        mesh = Mesh() if mesh is None else mesh
        self.n_vertices, self.n_slots, self.n_dead = mesh.n_vertices, mesh.n_faces, 0
        self._v = _with_capacity(mesh.vertices, self.n_vertices)
        self._c = _with_capacity(mesh.colors, self.n_vertices)
        w = np.zeros(self.n_vertices) if weights is None else np.asarray(weights, np.float64)[: self.n_vertices]
        w = np.concatenate([w, np.zeros(self.n_vertices - len(w))])  # a state made by hand: no observations yet
        self._w = _with_capacity(w, self.n_vertices)
        self._f = _with_capacity(mesh.faces, self.n_slots)
        self._alive = _with_capacity(np.ones(self.n_slots, bool), self.n_slots)

    @property
    def n_faces(self) -> int:
        """Live faces."""
        return self.n_slots - self.n_dead

    @property
    def alive(self) -> np.ndarray:
        """(slots,) bool view: True for the live face slots of :meth:`view`."""
        return self._alive[: self.n_slots]

    @property
    def weights(self) -> np.ndarray:
        """(N,) float64 view of the per-vertex consensus weights (writable)."""
        return self._w[: self.n_vertices]

    def view(self) -> Mesh:
        """The buffers as a mesh, dead face slots included (no copy: writes to its vertices go to the buffer)."""
        n = self.n_vertices
        return Mesh.trusted(self._v[:n], self._c[:n], self._f[: self.n_slots])

    def to_mesh(self) -> Mesh:
        """The live mesh (a copy): every vertex, the live faces in order."""
        n = self.n_vertices
        return Mesh.trusted(self._v[:n].copy(), self._c[:n].copy(), self.live_faces())

    def live_faces(self, dtype: type = np.int64, out: np.ndarray | None = None) -> np.ndarray:
        """(F, 3) a copy of the live faces in slot order, as ``dtype`` (or written into ``out``, (F, 3))."""
        from ._kernels import kernels

        out = np.empty((self.n_faces, 3), dtype) if out is None else out
        kernels().live_rows(self._f[: self.n_slots], self.alive, out)
        return out

    def add(self, result: FusionResult, weights: np.ndarray | None = None) -> None:
        """Apply a :func:`fuse_frame` result made on :meth:`view`: kill the replaced faces, append the new
        vertices (with ``weights``, default 0) and faces."""
        if result.replaced is not None:
            newly = result.replaced & self.alive
            self.alive[newly] = False
            self.n_dead += int(newly.sum())
        new_vertices, new_colors, new_faces = result.new_vertices, result.new_colors, result.new_faces
        if new_vertices is None or new_colors is None or new_faces is None:
            raise TypeError("FusedMesh.add needs new_vertices, new_colors and new_faces (a fuse_frame result)")
        n_new = len(new_vertices)
        w = np.zeros(n_new) if weights is None else weights
        self._v = _append(self._v, self.n_vertices, new_vertices)
        self._c = _append(self._c, self.n_vertices, new_colors)
        self._w = _append(self._w, self.n_vertices, w)
        self.n_vertices += n_new
        self._f = _append(self._f, self.n_slots, new_faces)
        self._alive = _append(self._alive, self.n_slots, np.ones(len(new_faces), bool))
        self.n_slots += len(new_faces)

    def compact_slots(self) -> bool:
        """Drop the dead face slots (renumbers the faces; call between frames) when they outnumber the live
        ones (and 100k). Returns whether it did."""
        if self.n_dead <= max(self.n_faces, 100_000):
            return False
        n = self.n_faces
        buf = np.empty((max(2 * n, 1024), 3), self._f.dtype)  # (as _with_capacity, gathered straight into it)
        self.live_faces(out=buf[:n])
        self._f, self.n_slots, self.n_dead = buf, n, 0
        self._alive = _with_capacity(np.ones(n, bool), n)
        return True


def _with_capacity(a: np.ndarray, n: int) -> np.ndarray:
    """A buffer holding ``a[:n]`` with room to grow."""
    buf = np.empty((max(2 * n, 1024),) + a.shape[1:], a.dtype)
    buf[:n] = a[:n]
    return buf


def _append(buf: np.ndarray, n: int, rows: np.ndarray) -> np.ndarray:
    """Write ``rows`` after the first ``n`` rows of ``buf`` (grown, by doubling, if needed); returns the buffer."""
    end = n + len(rows)
    if end > len(buf):
        grown = np.empty((max(2 * len(buf), end),) + buf.shape[1:], buf.dtype)
        grown[:n] = buf[:n]
        buf = grown
    buf[n:end] = rows
    return buf


def triangulate_grid(index: np.ndarray) -> np.ndarray:
    """(F, 3) faces of a (H, W) grid of vertex indices, two per 2x2 quad, camera-facing winding."""
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, :-1].ravel(), index[1:, 1:].ravel()
    return np.concatenate([np.stack([a, c, b], 1), np.stack([b, c, d], 1)])


def stretch_filter(
    vertices: np.ndarray, faces: np.ndarray, camera_center: np.ndarray, edge_threshold: float, normal_threshold: float
) -> np.ndarray:
    """(F,) bool: True for faces that pass both filters (no edge > ``edge_threshold``, ``n·v > normal_threshold``).

    A ``normal_threshold`` of -1 (or below) disables the grazing-angle filter, as in the reference presets.
    """
    return _stretch_filter_corners(vertices[faces].astype(np.float64), camera_center, edge_threshold, normal_threshold)


def _stretch_filter_corners(tri: np.ndarray, camera_center: np.ndarray, edge_threshold: float,
                            normal_threshold: float) -> np.ndarray:
    """:func:`stretch_filter` of faces given by their (F, 3, 3) float64 corners."""
    keep = edge_lengths(tri).max(1) <= edge_threshold
    if normal_threshold > -1:
        n = face_crosses(tri)
        v = camera_center[None] - tri.mean(1)
        denom = np.linalg.norm(n, axis=1) * np.linalg.norm(v, axis=1)
        cos = np.divide((n * v).sum(1), denom, out=np.full(len(n), -1.0), where=denom > 0)
        keep &= cos > normal_threshold
    return keep


def faces_to_replace(mesh: Mesh, render: Render, view: View, region: np.ndarray, rel_tol: float, *,
                     candidates: np.ndarray | None = None, camera_points: np.ndarray | None = None) -> np.ndarray:
    """(M,) bool: faces that fall into ``region`` (H, W bool) and lie close to the rendered depth.

    These are replaced by the new content (supplement, completion stage). A face qualifies if a pixel of
    the region sees it, or if its centroid projects into the region within ``rel_tol`` relative depth of
    the render there. ``candidates``: indices of the faces that can lie in the view's frustum (e.g. a
    frustum-culled renderer's ``face_index``); only they are projected (None: all faces). ``camera_points``:
    optionally the (N, 3) float64 camera-frame vertices for ``view``; the centroids are then projected from
    them in one compiled loop.
    """
    remove = np.zeros(mesh.n_faces, bool)
    seen = render.face_ids[region & (render.face_ids >= 0)]
    remove[seen] = True
    if mesh.n_faces and region.any() and camera_points is not None:
        from ._kernels import kernels

        k = view.intrinsics
        index = np.arange(mesh.n_faces) if candidates is None else np.asarray(candidates, np.int64)
        kernels().replace_by_centroid(camera_points, mesh.faces, index, float(k.fx), float(k.fy), float(k.cx),
                                      float(k.cy), np.asarray(region, bool), np.asarray(render.depth),
                                      float(rel_tol), remove)
    elif mesh.n_faces and region.any():
        index = np.arange(mesh.n_faces) if candidates is None else np.asarray(candidates, np.int64)
        centroids = mesh.vertices[mesh.faces[index]].mean(1)
        uv, z = project(centroids, view)
        j, i = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
        ok = (z > 0) & (i >= 0) & (i < view.height) & (j >= 0) & (j < view.width)
        cand = np.nonzero(ok)[0]
        ii, jj = i[cand], j[cand]
        rd = render.depth[ii, jj]
        close = region[ii, jj] & (rd > 0) & (np.abs(z[cand] - rd) <= rel_tol * rd)
        remove[index[cand[close]]] = True
    return remove


def fuse(mesh: Mesh, render: Render, view: View, image: np.ndarray, depth: np.ndarray, fusion_mask: np.ndarray,
         **options) -> FusionResult:
    """Fuse a new frame into the mesh (the paper's Eq. 6: M_{t+1} = fuse(M_t, Î_t, d̂_t, m_t, E_t)).

    ``render``: what ``view`` saw of ``mesh`` (face ids, nearest vertices, holes). ``image``: (H, W, 3) in
    [0, 1]; ``depth``: (H, W) aligned z-depth > 0 in metres; ``fusion_mask``: (H, W) bool, pixels that get
    new geometry (must include every hole of ``render``). Where the mask covers observed pixels (a dilated
    completion mask) and a new face survives the filters, the existing faces seen there are replaced
    (removed) when ``replace_tolerance`` is not None. ``candidate_faces``: indices of the existing faces that
    can lie in the view's frustum (see :func:`faces_to_replace`; None: all).

    ``options``: those of :func:`fuse_frame` (the stretch filters' thresholds, ``replace_tolerance``,
    ``candidate_faces``). Returns the new mesh in ``result.mesh``; :func:`fuse_frame` is the same without
    building it (for :class:`FusedMesh`).
    """
    r = fuse_frame(mesh, render, view, image, depth, fusion_mask, **options)
    assert r.new_vertices is not None and r.new_colors is not None and r.new_faces is not None  # (fuse_frame's)
    kept = mesh.remove_faces(r.replaced) if r.replaced is not None else mesh  # vertices stay: indices remain valid
    r.mesh = Mesh(np.concatenate([kept.vertices, r.new_vertices]), np.concatenate([kept.colors, r.new_colors]),
                  np.concatenate([kept.faces, r.new_faces]))
    return r


def fuse_frame(
    mesh: Mesh,
    render: Render,
    view: View,
    image: np.ndarray,
    depth: np.ndarray,
    fusion_mask: np.ndarray,
    *,
    config: FusionConfig | None = None,
    edge_threshold: float | None = None,
    normal_threshold: float | None = None,
    stretch_removal: bool | None = None,
    replace_tolerance: float | None = 0.05,
    candidate_faces: np.ndarray | None = None,
    camera_points: np.ndarray | None = None,
) -> FusionResult:
    """What :func:`fuse` adds and removes, without touching ``mesh`` (arguments as there): the new vertices,
    colours and faces (``result.new_*``) and the replaced faces (``result.replaced``); ``result.mesh`` is None.
    Costs the frame's pixels and ``candidate_faces``, not the mesh's size. ``config``: the ``fusion`` settings
    (None: the defaults); ``edge_threshold`` (δ_edge in metres), ``normal_threshold`` (δ_sn, see the module
    docstring) and ``stretch_removal``, when not None, replace its values. ``camera_points``: see
    :func:`faces_to_replace`."""
    c = config if config is not None else FusionConfig()
    edge_threshold = c.edge_threshold if edge_threshold is None else edge_threshold
    normal_threshold = c.surface_normal_threshold if normal_threshold is None else normal_threshold
    stretch_removal = c.stretch_removal if stretch_removal is None else stretch_removal
    fusion_mask = fusion_mask | render.mask
    # 1.-3. and 5.: a vertex per pixel, the faces of the quads touching the mask, the stretch filters, the new
    #    vertices that a face uses
    faces, pixels, points, n_candidates, covered = _grid_faces(
        mesh.vertices, render.nearest_vertex, fusion_mask, depth, view, edge_threshold=edge_threshold,
        normal_threshold=normal_threshold, stretch_removal=stretch_removal)
    # 4. the existing faces that the new content replaces: observed pixels inside the mask (a dilated mask)
    #    whose four surrounding quads survived the filters — where the new content was dropped, the old
    #    surface stays
    drop, n_removed = None, 0
    if replace_tolerance is not None:
        replaced = fusion_mask & ~render.mask & covered
        if replaced.any():
            drop = faces_to_replace(mesh, render, view, replaced, replace_tolerance, candidates=candidate_faces,
                                    camera_points=camera_points)
            n_removed = int(drop.sum())
    colors = np.asarray(image).reshape(-1, 3)[pixels].astype(np.float32)
    return FusionResult(None, len(faces), len(pixels), n_removed, n_candidates - len(faces), pixels, points,
                        colors, faces, drop)


def _grid_faces(vertices: np.ndarray, nearest_vertex: np.ndarray, fusion_mask: np.ndarray, depth: np.ndarray,
                view: View, *, edge_threshold: float, normal_threshold: float, stretch_removal: bool):
    """:func:`fuse_frame`'s new vertices and faces (steps 1-3 and 5), in compiled loops; the same arrays as
    :func:`_grid_faces_arrays`, bit for bit. ``vertices``: the mesh's; ``nearest_vertex``: the render's (a
    vertex of the mesh, or -1, at each pixel outside the mask); ``fusion_mask``: (H, W) bool, holes included.
    Returns the (K, 3) int64 kept faces (new corners numbered after the mesh's vertices, used ones only), the
    (n,) flat pixel index and (n, 3) float32 world point of each used new vertex, the number of candidate faces
    (before the stretch filters) and (H, W) bool: the pixels whose four surrounding quads kept both faces."""
    from ..._numba import PARALLEL_LOCK
    from ._kernels import kernels

    H, W = fusion_mask.shape
    n_old = len(vertices)
    rotated, translation = unproject_parts(depth, view)
    mask = np.ascontiguousarray(fusion_mask, bool).ravel()
    nearest = np.ascontiguousarray(nearest_vertex, np.int64).ravel()
    index = np.empty(H * W, np.int64)
    corners = np.empty((H * W, 3), np.float32)
    status = np.empty((2, (H - 1) * (W - 1)), np.int8)
    k = kernels()
    with PARALLEL_LOCK:
        n_new = k.grid_faces(mask, nearest, n_old, rotated, np.ascontiguousarray(translation, np.float64),
                             np.ascontiguousarray(vertices, np.float32), np.asarray(view.center, np.float64),
                             float(edge_threshold), float(normal_threshold), bool(stretch_removal), index, corners,
                             status)
    if n_new < 0:
        raise ValueError(f"render.nearest_vertex names vertices beyond the mesh's {n_old} outside the fusion mask")
    covered = np.empty((H, W), bool)
    faces, pixels, n_candidates = k.emit_grid_faces(index, status, H, W, n_old, n_new, covered)
    return faces, pixels, corners[pixels], int(n_candidates), covered


def _grid_faces_arrays(vertices: np.ndarray, nearest_vertex: np.ndarray, fusion_mask: np.ndarray,
                       depth: np.ndarray, view: View, *, edge_threshold: float, normal_threshold: float,
                       stretch_removal: bool):
    """:func:`_grid_faces` in numpy (the reference)."""
    H, W = fusion_mask.shape
    # 1. vertex index per pixel: new vertices inside the mask, existing ones outside
    n_old = len(vertices)
    new_px = fusion_mask.ravel()
    index = np.where(fusion_mask, -1, nearest_vertex).ravel().copy()
    index[new_px] = n_old + np.arange(int(new_px.sum()))
    index = index.reshape(H, W)
    points = unproject(depth, view).reshape(-1, 3)[new_px].astype(np.float32)
    # 2. triangulate quads touching the mask; corners outside it stitch to existing vertices
    faces = triangulate_grid(index)
    quad = np.tile(np.arange((H - 1) * (W - 1)), 2)  # the 2x2 quad each face comes from
    touches_new = (faces >= n_old).any(1) & (faces >= 0).all(1)
    faces, quad = faces[touches_new], quad[touches_new]
    # 3. stretch filters
    n_candidates = len(faces)
    if stretch_removal and len(faces):
        old = faces < n_old
        tri = np.empty(faces.shape + (3,), np.float32)
        tri[old] = vertices[faces[old]]
        tri[~old] = points[faces[~old] - n_old]
        keep = _stretch_filter_corners(tri.astype(np.float64), view.center, edge_threshold, normal_threshold)
        faces, quad = faces[keep], quad[keep]
    used = np.zeros(len(points), bool)
    used[faces[faces >= n_old] - n_old] = True
    # the pixels whose four surrounding quads kept both faces
    quad_ok = np.pad((np.bincount(quad, minlength=(H - 1) * (W - 1)) == 2).reshape(H - 1, W - 1), 1)
    covered = quad_ok[:-1, :-1] & quad_ok[:-1, 1:] & quad_ok[1:, :-1] & quad_ok[1:, 1:]
    # 5. keep only new vertices that a face uses
    remap = n_old + np.cumsum(used) - 1
    new = faces >= n_old
    faces = faces.copy()
    faces[new] = remap[faces[new] - n_old]
    return faces, np.flatnonzero(new_px)[used], points[used], n_candidates, covered
