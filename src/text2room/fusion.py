"""Mesh fusion (§3.3): back-project, triangulate, filter stretched faces, stitch to the existing mesh.

Each 2x2 pixel quad ``a=(i, j), b=(i, j+1), c=(i+1, j), d=(i+1, j+1)`` forms faces ``(a, c, b)`` and
``(b, c, d)``, wound so that the normal points towards the camera. Pixels inside the fusion mask get new
vertices (the aligned depth back-projected, Eq. 5); pixels outside it reuse the existing vertex that the
render saw there (the corner of the hit face nearest the hit point), so new faces continue the existing
surface at the mask border with no seam gap.

Filters (Fig. 5b): a face is dropped if any edge is longer than δ_edge (metres) or if ``n·v <= δ_sn``, with
``n`` its unit normal and ``v`` the unit direction from the face centroid to the camera centre — a face seen
head-on has ``n·v = 1``, one seen edge-on ``0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import View, project, unproject
from .mesh import Mesh
from .render import Render


@dataclass
class FusionResult:
    mesh: Mesh
    n_new_faces: int
    n_new_vertices: int
    n_removed_faces: int
    n_filtered_faces: int
    """Candidate faces dropped by the two stretch filters."""
    new_vertex_pixels: np.ndarray | None = None
    """(n_new_vertices,) flat pixel index (i * W + j) each new vertex was back-projected from, in order."""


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
    tri = vertices[faces].astype(np.float64)
    e0, e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]
    longest = np.sqrt(np.maximum.reduce([(e0**2).sum(1), (e1**2).sum(1), (e2**2).sum(1)]))
    keep = longest <= edge_threshold
    if normal_threshold > -1:
        n = np.cross(e0, tri[:, 2] - tri[:, 0])
        v = camera_center[None] - tri.mean(1)
        denom = np.linalg.norm(n, axis=1) * np.linalg.norm(v, axis=1)
        cos = np.divide((n * v).sum(1), denom, out=np.full(len(n), -1.0), where=denom > 0)
        keep &= cos > normal_threshold
    return keep


def faces_to_replace(mesh: Mesh, render: Render, view: View, region: np.ndarray, rel_tol: float,
                     candidates: np.ndarray | None = None) -> np.ndarray:
    """(M,) bool: faces that fall into ``region`` (H, W bool) and lie close to the rendered depth.

    These are replaced by the new content (supplement, completion stage). A face qualifies if a pixel of
    the region sees it, or if its centroid projects into the region within ``rel_tol`` relative depth of
    the render there. ``candidates``: indices of the faces that can lie in the view's frustum (e.g. a
    frustum-culled renderer's ``face_index``); only they are projected (None: all faces).
    """
    remove = np.zeros(mesh.n_faces, bool)
    seen = render.face_ids[region & (render.face_ids >= 0)]
    remove[seen] = True
    if mesh.n_faces and region.any():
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


def fuse(
    mesh: Mesh,
    render: Render,
    view: View,
    image: np.ndarray,
    depth: np.ndarray,
    fusion_mask: np.ndarray,
    edge_threshold: float = 0.1,
    normal_threshold: float = 0.1,
    stretch_removal: bool = True,
    replace_tolerance: float | None = 0.05,
    candidate_faces: np.ndarray | None = None,
) -> FusionResult:
    """Fuse a new frame into the mesh (the paper's Eq. 6: M_{t+1} = fuse(M_t, Î_t, d̂_t, m_t, E_t)).

    ``render``: what ``view`` saw of ``mesh`` (face ids, nearest vertices, holes). ``image``: (H, W, 3) in
    [0, 1]; ``depth``: (H, W) aligned z-depth > 0 in metres; ``fusion_mask``: (H, W) bool, pixels that get
    new geometry (must include every hole of ``render``). Where the mask covers observed pixels (a dilated
    completion mask) and a new face survives the filters, the existing faces seen there are replaced
    (removed) when ``replace_tolerance`` is not None. ``candidate_faces``: indices of the existing faces that
    can lie in the view's frustum (see :func:`faces_to_replace`; None: all).
    """
    H, W = fusion_mask.shape
    fusion_mask = fusion_mask | render.mask
    # 1. vertex index per pixel: new vertices inside the mask, existing ones outside
    n_old = mesh.n_vertices
    new_px = fusion_mask.ravel()
    index = np.where(fusion_mask, -1, render.nearest_vertex).ravel().copy()
    index[new_px] = n_old + np.arange(int(new_px.sum()))
    index = index.reshape(H, W)
    points = unproject(depth, view).reshape(-1, 3)[new_px].astype(np.float32)
    colors = np.asarray(image, np.float32).reshape(-1, 3)[new_px]
    all_vertices = np.concatenate([mesh.vertices, points])
    # 2. triangulate quads touching the mask; corners outside it stitch to existing vertices
    faces = triangulate_grid(index)
    quad = np.tile(np.arange((H - 1) * (W - 1)), 2)  # the 2x2 quad each face comes from
    touches_new = (faces >= n_old).any(1) & (faces >= 0).all(1)
    faces, quad = faces[touches_new], quad[touches_new]
    # 3. stretch filters
    n_candidates = len(faces)
    if stretch_removal and len(faces):
        keep = stretch_filter(all_vertices, faces, view.center, edge_threshold, normal_threshold)
        faces, quad = faces[keep], quad[keep]
    used = np.zeros(len(points), bool)
    used[faces[faces >= n_old] - n_old] = True
    # 4. remove the existing faces that the new content replaces: observed pixels inside the mask (a dilated
    #    mask) whose four surrounding quads survived the filters — where the new content was dropped, the
    #    old surface stays
    n_removed = 0
    if replace_tolerance is not None:
        quad_ok = np.pad((np.bincount(quad, minlength=(H - 1) * (W - 1)) == 2).reshape(H - 1, W - 1), 1)
        covered = quad_ok[:-1, :-1] & quad_ok[:-1, 1:] & quad_ok[1:, :-1] & quad_ok[1:, 1:]
        replaced = fusion_mask & ~render.mask & covered
        if replaced.any():
            drop = faces_to_replace(mesh, render, view, replaced, replace_tolerance, candidate_faces)
            n_removed = int(drop.sum())
            mesh = mesh.remove_faces(drop)  # vertices stay, so the indices above remain valid
    # 5. keep only new vertices that a face uses
    remap = np.arange(n_old + len(points))
    remap[n_old:] = n_old + np.cumsum(used) - 1
    faces = remap[faces]
    out = Mesh(
        np.concatenate([mesh.vertices, points[used]]),
        np.concatenate([mesh.colors, colors[used]]),
        np.concatenate([mesh.faces, faces]),
    )
    return FusionResult(out, len(faces), int(used.sum()), n_removed, n_candidates - len(faces),
                        np.flatnonzero(new_px)[used])
