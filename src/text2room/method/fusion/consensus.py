"""Consensus fusion: every frame that sees a surface again moves it towards its own prediction.

The paper's fusion (§3.3) keeps the depth of the first frame that saw a surface: later frames are aligned
*to* it, and its error (a monocular model's smooth distortion, a piece of furniture put too near) stays in
the mesh for good. Here new content enters the mesh exactly as in the paper (same masks, same stitching,
same stretch filters), and in addition each frame's prediction over the *observed* part of the image —
aligned to the current mesh by the paper's two-number fit only, so that it keeps its own, independent error
rather than copying the mesh's — is a new observation of the vertices it sees. A vertex's position is the
running weighted mean of all its observations, each moved along its own camera ray::

    x_v <- (W_v x_v + w p) / (W_v + w),    W_v <- min(W_v + w, W_max)

with ``p = c + (x_v - c) d / z_v`` the point of the frame's ray through ``x_v`` at the predicted z-depth ``d``
(``c`` the camera centre, ``z_v`` the vertex's z-depth in the frame), and the weight

    w = cos(θ) / z² · min(1, e / e0)

for a prediction of z-depth ``z`` (monocular error grows with depth), seen at angle ``θ`` to the surface
normal, ``e`` pixels from the nearest depth edge of the prediction (depth bleeds across edges;
``e0 = edge_radius · W``). A surface seen by n frames ends near the mean of n independent predictions, and
since every frame is aligned to that consensus rather than to the last frame, scale errors do not random-walk.

All depths are z-depth in metres along the camera's +z (OpenCV frame); images (H, W).
"""

from __future__ import annotations

import cv2
import numpy as np

from ...camera import View, project, unproject, unproject_parts
from ...geometry import jump_adjacent
from ...mesh import Mesh
from ..depth.alignment import MIN_DISPARITY
from ..render import Render

#: a vertex counts as seen in a frame when its z-depth is within this fraction (plus 1 cm) of the render's
VISIBILITY_TOLERANCE = 0.03


def depth_edges(depth: np.ndarray, threshold: float = 0.05) -> np.ndarray:
    """(H, W) bool: pixels next to a jump in log-depth larger than ``threshold`` (a depth discontinuity)."""
    from ._kernels import kernels

    logd = np.log(np.maximum(np.asarray(depth, np.float64), 1e-6))  # (numpy's log: the kernel compares)
    edges = np.empty(logd.shape, bool)
    kernels().log_depth_edges(logd, float(threshold), edges)
    return edges


def _depth_edges_arrays(depth: np.ndarray, threshold: float = 0.05) -> np.ndarray:
    """:func:`depth_edges` in numpy (the reference)."""
    return jump_adjacent(np.log(np.maximum(np.asarray(depth, np.float64), 1e-6)), threshold)


def depth_edge_distance(depth: np.ndarray, threshold: float = 0.05) -> np.ndarray:
    """(H, W) float32 distance in pixels to the nearest jump in log-depth larger than ``threshold``."""
    edges = depth_edges(depth, threshold)
    if not edges.any():
        return np.full(edges.shape, np.float32(max(edges.shape)))
    return cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 3)


def observation_weights(depth: np.ndarray, view: View, edge_radius: float = 0.02) -> np.ndarray:
    """(H, W) float64 reliability of a depth map's pixels: ``cos θ / z² · min(1, e / e0)`` (module docstring).

    ``depth``: (H, W) z-depth > 0 in metres; ``edge_radius``: ``e0`` as a fraction of the image width."""
    from ..._numba import PARALLEL_LOCK
    from ._kernels import kernels

    depth = np.ascontiguousarray(depth, np.float64)
    rotated, translation = unproject_parts(depth, view)
    e0 = max(1.0, edge_radius * depth.shape[1])
    distance = np.ascontiguousarray(depth_edge_distance(depth))
    # the array code divides the float32 distances by e0 as numpy's promotion says (float32 for a Python float)
    e0 = np.result_type(distance.dtype, e0).type(e0)
    out = np.empty(depth.shape)
    weights = kernels().observation_weights
    with PARALLEL_LOCK:
        weights(rotated, np.ascontiguousarray(translation, np.float64), depth, distance,
                np.asarray(view.center, np.float64), e0, out)
    return out


def _observation_weights_arrays(depth: np.ndarray, view: View, edge_radius: float = 0.02) -> np.ndarray:
    """:func:`observation_weights` in numpy (the reference; the same array bit for bit)."""
    depth = np.asarray(depth, np.float64)
    points = unproject(depth, view).astype(np.float64)
    du = np.gradient(points, axis=1)
    dv = np.gradient(points, axis=0)
    normal = np.cross(du, dv)
    ray = points - view.center[None, None]
    denom = np.linalg.norm(normal, axis=-1) * np.linalg.norm(ray, axis=-1)
    cos = np.abs(np.divide((normal * ray).sum(-1), denom, out=np.zeros(depth.shape), where=denom > 0))
    e0 = max(1.0, edge_radius * depth.shape[1])
    edge = np.minimum(1.0, depth_edge_distance(depth) / e0)
    return cos * edge / np.maximum(depth, 1e-3) ** 2


def refine_vertices(
    mesh: Mesh,
    weights: np.ndarray,
    render: Render,
    view: View,
    depth: np.ndarray,
    pixel_weights: np.ndarray,
    *,
    observed: np.ndarray,
    max_weight: float = 50.0,
    candidate_faces: np.ndarray | None = None,
    inplace: bool = False,
    camera_points: np.ndarray | None = None,
) -> tuple[Mesh, np.ndarray, int]:
    """Move the vertices ``view`` sees towards the frame's prediction (the running mean of the module docstring).

    ``weights``: (N,) accumulated weight per vertex of ``mesh``; ``render``: what ``view`` saw of ``mesh``;
    ``depth``: (H, W) the frame's prediction aligned to the mesh (z-depth, metres); ``pixel_weights``: (H, W)
    from :func:`observation_weights`; ``observed``: (H, W) bool pixels whose prediction may be used (the
    frame's observed region). ``candidate_faces``: the faces that can lie in the frustum (None: all).
    Returns (mesh, weights, number of vertices moved); the inputs are not modified, unless ``inplace``
    (then ``mesh.vertices`` and ``weights`` are updated and returned). ``camera_points``: with ``inplace``,
    optionally the (N, 3) float64 camera-frame vertices for ``view`` (e.g. a
    :class:`~text2room.method.render.RasterRenderer`'s); the update then runs as one compiled loop and moves them too.
    """
    if mesh.n_vertices == 0:
        return mesh, weights, 0
    if inplace and camera_points is not None:
        from ._kernels import kernels

        k = view.intrinsics
        index = np.arange(mesh.n_faces) if candidate_faces is None else np.asarray(candidate_faces, np.int64)
        moved = kernels().refine(mesh.vertices, camera_points, mesh.faces, index, len(weights), weights,
                                 np.asarray(view.center, np.float64), float(k.fx), float(k.fy), float(k.cx),
                                 float(k.cy), np.asarray(render.depth), np.asarray(observed, bool),
                                 np.asarray(depth, np.float64), np.asarray(pixel_weights, np.float64),
                                 VISIBILITY_TOLERANCE, float(max_weight))
        return mesh, weights, int(moved)
    faces = mesh.faces if candidate_faces is None else mesh.faces[np.asarray(candidate_faces, np.int64)]
    mark = np.zeros(mesh.n_vertices, bool)  # the vertices of those faces, ascending (np.unique's order,
    mark[faces.ravel()] = True              # without its sort)
    cand = np.flatnonzero(mark[: len(weights)])
    x = mesh.vertices[cand].astype(np.float64)
    uv, z = project(x, view)
    H, W = depth.shape
    j, i = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
    ok = (z > 1e-3) & (i >= 0) & (i < H) & (j >= 0) & (j < W)
    cand, x, z, i, j = cand[ok], x[ok], z[ok], i[ok], j[ok]
    rd = render.depth[i, j]
    seen = observed[i, j] & (rd > 0) & (np.abs(z - rd) <= VISIBILITY_TOLERANCE * rd + 0.01)
    cand, x, z, i, j = cand[seen], x[seen], z[seen], i[seen], j[seen]
    w = pixel_weights[i, j]
    keep = w > 0
    cand, x, z, i, j, w = cand[keep], x[keep], z[keep], i[keep], j[keep], w[keep]
    if len(cand) == 0:
        return mesh, weights, 0
    c = view.center[None].astype(np.float64)
    p = c + (x - c) * (depth[i, j].astype(np.float64) / z)[:, None]
    W_v = weights[cand]
    x_new = (W_v[:, None] * x + w[:, None] * p) / (W_v + w)[:, None]
    vertices = mesh.vertices if inplace else mesh.vertices.copy()
    vertices[cand] = x_new.astype(vertices.dtype)
    weights = weights if inplace else weights.copy()
    weights[cand] = np.minimum(W_v + w, max_weight)
    return (mesh if inplace else Mesh(vertices, mesh.colors, mesh.faces)), weights, len(cand)


def refine_from_frame(
    mesh: Mesh,
    weights: np.ndarray,
    render: Render,
    view: View,
    predicted: np.ndarray,
    *,
    scale: float,
    shift: float,
    new_region: np.ndarray,
    edge_radius: float,
    max_weight: float,
    candidate_faces: np.ndarray | None = None,
    camera_points: np.ndarray | None = None,
) -> int:
    """One frame's consensus update (the pipeline's step 6a), in place: its own prediction of the pixels it
    observed, aligned by the two-number fit only, refines the vertices they see (:func:`refine_vertices`).

    ``predicted``: (H, W) the depth model's z-depth in metres; ``scale``, ``shift``: the frame's fit in
    disparity (γ, β in 1/m; aligned depth ``1 / (γ / d̂ + β)``); ``new_region``: (H, W) bool, the pixels whose
    depth came from the prediction (observed: neither those nor the render's holes). The fit, least squares
    in disparity, is centred in log-depth on the rendered depth of the observed pixels. ``mesh.vertices``,
    ``weights`` and ``camera_points`` (see :func:`refine_vertices`) are updated; returns the vertices moved."""
    stiff = 1.0 / np.maximum(scale / predicted.astype(np.float64) + shift, MIN_DISPARITY)
    observed = ~new_region & ~render.mask
    # the fit is least squares in disparity, biased in depth for a multiplicative error: centre it
    # in log-depth (a bias repeated over hundreds of updates would shrink the scene)
    stiff = stiff * np.exp(np.median(np.log(render.depth[observed] / stiff[observed])))
    _, _, moved = refine_vertices(mesh, weights, render, view, stiff, observation_weights(stiff, view, edge_radius),
                                  observed=observed, max_weight=max_weight, candidate_faces=candidate_faces,
                                  inplace=True, camera_points=camera_points)
    return moved
