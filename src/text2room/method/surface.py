"""Postprocess (§3.4, last paragraph): clean the fused mesh, Poisson surface reconstruction, decimation.

Poisson (open3d's screened Poisson, Kazhdan et al.) runs on the mesh's vertices with area-weighted vertex
normals — which point towards the cameras that created them, i.e. into the room — and their colours. It
closes what the completion stage left open and returns a watertight surface.
"""

from __future__ import annotations

import time

import numpy as np

from ..mesh import Mesh


def clean_mesh(mesh: Mesh, min_component_faces: int = 50) -> Mesh:
    """Drop duplicate and degenerate faces, connected components under ``min_component_faces``, unused vertices."""
    if not mesh.n_faces:
        return mesh.compact()
    from ._surface_kernels import kernels

    faces = mesh.faces
    area2 = np.empty(len(faces))  # twice the area, float64
    kernels().face_area2(mesh.vertices, faces, area2)
    distinct = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[distinct & (area2 > 1e-12)]
    faces = faces[first_faces(faces, mesh.n_vertices)]
    mesh = Mesh(mesh.vertices, mesh.colors, faces).compact()
    if min_component_faces > 1 and mesh.n_faces:
        labels = face_components(mesh)
        counts = np.bincount(labels)
        mesh = Mesh(mesh.vertices, mesh.colors, mesh.faces[counts[labels] >= min_component_faces]).compact()
    return mesh


def first_faces(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """(M,) bool: True at the first of every set of faces (M, 3) with the same three corners, in any order
    (the first indices of ``np.unique(np.sort(faces, axis=1), axis=0, return_index=True)``), by a compiled
    bucket pass over each face's lowest corner, O(M)."""
    from ._surface_kernels import kernels

    keep = np.zeros(len(faces), bool)
    if len(faces):
        kernels().first_triples(np.ascontiguousarray(np.sort(faces, axis=1), np.int64), int(n_vertices), keep)
    return keep


def face_components(mesh: Mesh) -> np.ndarray:
    """(M,) int component label of each face (faces sharing a vertex are connected); labels numbered as
    scipy's ``connected_components`` of the vertex graph numbers them (by each component's lowest vertex,
    unused vertices included), by a compiled union-find."""
    from ._surface_kernels import kernels

    if not mesh.n_faces:
        return np.zeros(0, np.int64)
    vertex_label = kernels().vertex_components(np.ascontiguousarray(mesh.faces, np.int64), int(mesh.n_vertices))
    return vertex_label[mesh.faces[:, 0]]


def vertex_normals(mesh: Mesh) -> np.ndarray:
    """(N, 3) area-weighted unit vertex normals (zero for unused vertices)."""
    from ._surface_kernels import kernels

    vn = np.zeros((mesh.n_vertices, 3))
    kernels().vertex_cross_sums(mesh.vertices, mesh.faces, vn)  # per vertex, the sum of its faces' 2 x area x normal
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return np.divide(vn, norm, out=np.zeros_like(vn), where=norm > 0)


def poisson_reconstruct(
    mesh: Mesh, depth: int = 10, density_quantile: float = 0.0, max_points: int = 2_000_000, seed: int = 0,
    voxel_cells: float = 0.0,
) -> Mesh:
    """Screened Poisson surface reconstruction of the mesh's coloured, oriented vertices.

    ``voxel_cells`` > 0: the vertices are first averaged per cubic voxel of that many of Poisson's finest
    octree cells (:func:`poisson_cell_size`; :func:`voxel_average`), which evens out their density and
    averages the layers that overlapping frames leave where their depths disagree. Then (or with 0 at once)
    at most ``max_points`` of them are kept, drawn at random with ``seed``.

    Single-threaded: open3d's multi-threaded solver gives a slightly different mesh on every call (a few
    faces more or less), and a run must repeat byte for byte."""
    from .._o3d import o3d

    if mesh.n_faces == 0:
        raise ValueError("cannot run Poisson reconstruction on an empty mesh")
    normals = vertex_normals(mesh)
    ok = np.linalg.norm(normals, axis=1) > 0
    pts, cols, nrm = mesh.vertices[ok].astype(np.float64), mesh.colors[ok].astype(np.float64), normals[ok]
    if voxel_cells > 0:
        pts, cols, nrm = voxel_average(pts, cols, nrm, voxel_cells * poisson_cell_size(pts, depth))
    if len(pts) > max_points:
        pick = np.random.default_rng(seed).choice(len(pts), max_points, replace=False)
        pts, cols, nrm = pts[pick], cols[pick], nrm[pick]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.normals = o3d.utility.Vector3dVector(nrm)
    pcd.colors = o3d.utility.Vector3dVector(np.clip(cols, 0, 1))
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        out, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            pcd, depth=depth, scale=POISSON_SCALE, linear_fit=False, n_threads=1)
    if density_quantile > 0:
        d = np.asarray(densities)
        out.remove_vertices_by_mask(d < np.quantile(d, density_quantile))
    return Mesh.from_open3d(out)


POISSON_SCALE = 1.1
"""Poisson's octree cube over the points' bounding box: its longest side times this (open3d's default)."""


def poisson_cell_size(points: np.ndarray, depth: int) -> float:
    """Edge length, in the points' units (metres), of the finest octree cells of a depth-``depth`` Poisson
    reconstruction of ``points`` (N, 3): the octree cube is ``POISSON_SCALE`` times the bounding box's longest
    side, split ``2**depth`` times along each axis."""
    extent = float(np.max(points.max(0) - points.min(0))) if len(points) else 0.0
    return POISSON_SCALE * extent / 2**depth


def voxel_average(points: np.ndarray, colors: np.ndarray, normals: np.ndarray, size: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One point per occupied cubic voxel of edge ``size`` (grid anchored at the points' minimum corner) and
    normal orientation (the normal's dominant axis and its sign: 6 classes, so that the two sides of a thin
    part are not merged): the mean position and colour of its points and the normalised sum of their unit
    normals. Ordered by grid index, then class; deterministic (one stable sort, sums in point order).
    Returns (points, colors, normals) float64, (K, 3) each."""
    if size <= 0 or len(points) == 0:
        return points, colors, normals
    cell = np.floor((points - points.min(0)) / size).astype(np.int64)
    axis = np.abs(normals).argmax(1)  # and by the normal's dominant axis and its sign: the two sides of a
    side = normals[np.arange(len(normals)), axis] > 0  # thin part (a table top) stay apart
    key = np.column_stack([cell, axis * 2 + side])
    order = np.lexsort(key.T[::-1])  # (stable: equal keys keep the points' order)
    ranked = key[order]
    start = np.flatnonzero(np.r_[True, (ranked[1:] != ranked[:-1]).any(1)])
    count = np.diff(np.r_[start, len(ranked)])[:, None].astype(np.float64)

    def total(a):
        return np.add.reduceat(np.asarray(a, np.float64)[order], start, axis=0)

    p, c, n = total(points) / count, total(colors) / count, total(normals)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    keep = norm[:, 0] > 1e-9
    return p[keep], c[keep], n[keep] / norm[keep]


def decimate(mesh: Mesh, target_faces: int) -> Mesh:
    """Quadric decimation to about ``target_faces`` faces (open3d)."""
    if target_faces >= mesh.n_faces:
        return mesh
    o = mesh.to_open3d().simplify_quadric_decimation(int(target_faces))
    return Mesh.from_open3d(o)


def is_watertight(mesh: Mesh) -> bool:
    """Every edge shared by exactly two faces with opposite orientation (trimesh's definition)."""
    return mesh.n_faces > 0 and bool(component_watertightness(mesh)[1].all())


def _half_edges(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The (3M, 2) half-edges of ``faces`` — every face's (v0, v1), then every (v1, v2), then every (v2, v0),
    so half-edge ``j * M + i`` belongs to face ``i`` — and, per half-edge, how many half-edges lie on its
    undirected edge and how many of those run it from the lower to the higher vertex index (a well-oriented
    interior edge: 2 and 1). Counted by a compiled bucket pass over the lower vertex (O(M))."""
    from ._surface_kernels import kernels

    half = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    shared = np.empty(len(half), np.int64)
    forward = np.empty(len(half), np.int64)
    if len(half):
        kernels().edge_counts(np.ascontiguousarray(half[:, 0]), np.ascontiguousarray(half[:, 1]),
                              int(n_vertices), shared, forward)
    return half, shared, forward


def fill_small_holes(mesh: Mesh, max_edges: int = 64) -> Mesh:
    """Close boundary loops of at most ``max_edges`` edges, oriented like their faces: a triangle for a
    3-loop, else a fan around a new vertex at the loop's centroid (which can never duplicate an edge)."""
    f = mesh.faces
    n = mesh.n_vertices
    half, shared, _ = _half_edges(f, n)
    boundary = half[shared == 1]  # edges of exactly one face
    if not len(boundary):
        return mesh
    out_edges: dict[int, list[int]] = {}
    for k, a in enumerate(boundary[:, 0].tolist()):
        out_edges.setdefault(a, []).append(k)
    used = np.zeros(len(boundary), bool)
    new_faces, new_vertices, new_colors = [], [], []
    for first in range(len(boundary)):  # walk loops edge by edge (a pinched vertex may start two edges)
        if used[first]:
            continue
        loop, k = [], first
        while not used[k] and len(loop) <= max_edges:
            used[k] = True
            loop.append(int(boundary[k, 0]))
            nxt = [e for e in out_edges.get(int(boundary[k, 1]), []) if not used[e]]
            if int(boundary[k, 1]) == loop[0] or not nxt:
                break
            k = nxt[0]
        if int(boundary[k, 1]) != loop[0] or len(loop) > max_edges:
            continue
        for simple in _simple_loops(loop):
            if len(simple) == 3:
                new_faces.append((simple[0], simple[2], simple[1]))
                continue
            c = n + len(new_vertices)
            new_vertices.append(mesh.vertices[simple].mean(0))
            new_colors.append(mesh.colors[simple].mean(0))
            new_faces += [(c, simple[(i + 1) % len(simple)], simple[i]) for i in range(len(simple))]
    if not new_faces:
        return mesh
    return Mesh(np.concatenate([mesh.vertices, np.array(new_vertices).reshape(-1, 3)]),
                np.concatenate([mesh.colors, np.array(new_colors).reshape(-1, 3)]),
                np.concatenate([f, np.array(new_faces)]))


def _simple_loops(loop: list[int]) -> list[list[int]]:
    """Split a closed vertex loop that passes a vertex more than once into simple loops."""
    out, stack, where = [], [], {}
    for v in loop + [loop[0]]:
        if v in where:
            i = where[v]
            sub = stack[i:]
            for u in sub[1:]:
                where.pop(u, None)
            del stack[i + 1:]
            if len(sub) >= 3:
                out.append(sub)
        else:
            where[v] = len(stack)
            stack.append(v)
    return out


def repair_non_manifold(mesh: Mesh) -> Mesh:
    """Make a Poisson surface watertight where marching cubes left a pinch (an edge shared by four faces):
    drop the offending faces (:func:`remove_non_manifold_edges`) and close the small holes that leaves."""
    m = remove_non_manifold_edges(mesh).compact()
    # an edge whose two faces run it the same way (orientation flips where the pinch was): drop both faces
    _, shared, forward = _half_edges(m.faces, m.n_vertices)
    flipped = ((shared == 2) & (forward != 1)).reshape(3, -1).any(0)
    if flipped.any():
        m = m.remove_faces(flipped).compact()
    return fill_small_holes(m)


def remove_non_manifold_edges(mesh: Mesh) -> Mesh:
    """Drop faces until no edge has more than two: open3d's ``TriangleMesh.remove_non_manifold_edges`` rule
    (per such edge, its smallest faces by area go until two remain, the first listed on a tie; faces of zero
    area go too; open3d repeats its pass until no such edge is left, which one pass already ensures), with the
    edges visited in a fixed order (by their vertex indices) rather than open3d's hash-map order, so that the
    result is the same on every machine; vertices are kept and colours clipped to [0, 1] (as the round trip
    through open3d does). On a 2.5M-face Poisson surface: about 1 s, against 17 s in open3d. (The two differ
    where a face lies on two non-manifold edges, which marching cubes' pinches often make: there the visiting
    order decides.)"""
    from ._surface_kernels import kernels

    faces = mesh.faces
    area = np.empty(len(faces))  # twice the area: only compared
    kernels().face_area2(mesh.vertices, faces, area)
    # one pass: after it an edge keeps at most two faces of non-zero area, and those of zero area go below;
    # only the half-edges on edges with more than two faces are grouped (by edge, in key order)
    half, shared, _ = _half_edges(faces, mesh.n_vertices)
    crowded = np.flatnonzero(shared > 2)
    n = np.int64(max(mesh.n_vertices, 1))
    key = np.minimum(half[crowded, 0], half[crowded, 1]) * n + np.maximum(half[crowded, 0], half[crowded, 1])
    rank = np.argsort(key, kind="stable")
    order, ranked = crowded[rank], key[rank]
    start = np.flatnonzero(np.r_[True, ranked[1:] != ranked[:-1]]) if len(ranked) else np.zeros(0, np.int64)
    count = np.diff(np.r_[start, len(ranked)])
    removed = area <= 0
    for b in range(len(start)):  # a few thousand edges at most: the per-edge rule, in key order
        on_edge = np.sort(order[start[b]:start[b] + count[b]] % len(faces))
        alive = on_edge[~removed[on_edge]]
        if len(alive) > 2:
            smallest = alive[np.lexsort((alive, area[alive]))[: len(alive) - 2]]  # (ties: the first listed)
            removed[smallest] = True
    return Mesh(mesh.vertices, np.clip(mesh.colors, 0, 1), faces[~removed])


def component_watertightness(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(M,) component label per face and (K,) bool per label: is that component watertight (every edge in
    exactly two faces, traversed in opposite directions)? Vectorised over all components at once."""
    labels = face_components(mesh)
    _, shared, forward = _half_edges(mesh.faces, mesh.n_vertices)
    bad_face = ~((shared == 2) & (forward == 1)).reshape(3, -1).all(0)
    k = labels.max() + 1 if len(labels) else 0
    watertight = np.bincount(labels, weights=bad_face, minlength=k) == 0
    return labels, watertight


def watertight_parts(mesh: Mesh) -> Mesh:
    """The Poisson surface without its open fragments: the largest component plus every other component
    that is watertight, after :func:`repair_non_manifold` where needed. (The largest component is open only
    where the scene itself is: a partial room meets Poisson's bounding box.)"""
    labels, watertight = component_watertightness(mesh)
    if not watertight.all():
        mesh = repair_non_manifold(mesh)
        labels, watertight = component_watertightness(mesh)
    largest = np.bincount(labels).argmax()
    keep = (labels == largest) | watertight[labels]
    return Mesh(mesh.vertices, mesh.colors, mesh.faces[keep]).compact()


def finalize_mesh(mesh: Mesh, config, seed: int = 0, timings: dict | None = None) -> Mesh:
    """The final mesh from a fused one (``config``: a :class:`~text2room.config.PostprocessConfig`): clean,
    Poisson (watertight parts kept when no density trimming opens it), optional decimation. ``timings``: if
    given, gets the seconds of each step (``clean``, ``poisson``, ``repair``, ``decimate``)."""
    t = timings if timings is not None else {}
    t0 = time.perf_counter()
    mesh = clean_mesh(mesh, config.min_component_faces)
    t["clean"] = time.perf_counter() - t0
    if config.poisson:
        t0 = time.perf_counter()
        mesh = poisson_reconstruct(mesh, config.poisson_depth, config.poisson_density_quantile, config.max_points, seed,
                                   config.poisson_voxel_cells)
        t["poisson"] = time.perf_counter() - t0
        if config.poisson_density_quantile == 0:
            t0 = time.perf_counter()
            mesh = watertight_parts(mesh)
            t["repair"] = time.perf_counter() - t0
    if config.decimate_faces:
        t0 = time.perf_counter()
        mesh = decimate(mesh, config.decimate_faces)
        t["decimate"] = time.perf_counter() - t0
    return mesh
