"""The structure stage's world-frame correction: a smooth displacement field that moves captured vertices onto
their planes (a trilinear grid, fitted by sparse least squares). Units: metres."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve


def _trilinear(points: np.ndarray, origin: np.ndarray, step: float, shape: np.ndarray):
    """(M, 8) node indices and weights of ``points`` in a grid of ``shape`` nodes, ``step`` m apart."""
    g = (points - origin) / step
    i0 = np.clip(np.floor(g).astype(np.int64), 0, shape - 2)
    f = np.clip(g - i0, 0.0, 1.0)
    idx, wts = [], []
    for c in range(8):
        o = np.array([(c >> 2) & 1, (c >> 1) & 1, c & 1])
        ii = i0 + o
        idx.append((ii[:, 0] * shape[1] + ii[:, 1]) * shape[2] + ii[:, 2])
        wts.append(np.prod(np.where(o == 1, f, 1.0 - f), axis=1))
    return np.stack(idx, 1), np.stack(wts, 1)


@dataclass
class Displacement:
    """A smooth displacement field: (G, 3) node displacements on a grid (``origin``, ``step`` m, ``shape``)."""

    origin: np.ndarray
    step: float
    shape: np.ndarray
    nodes: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(M, 3) displacement at ``points`` (trilinear; clamped at the grid's border), float64. One pass of a
        numba kernel (a 512² run's mesh has millions of vertices), with the floats of
        ``(nodes[idx] * w[..., None]).sum(1)`` over :func:`_trilinear`'s corners."""
        from ._kernels import kernels

        points = np.ascontiguousarray(points, np.float64)
        out = np.empty((len(points), 3))
        kernels().trilinear(points, np.asarray(self.origin, np.float64), float(self.step),
                            np.asarray(self.shape, np.int64), np.ascontiguousarray(self.nodes, np.float64), out)
        return out

    def apply(self, vertices: np.ndarray) -> np.ndarray:
        """Move ``vertices`` ((M, 3), C-contiguous, written in place) by the field; returns |u| per vertex (m,
        float64). The same floats as ``vertices += self(vertices).astype(vertices.dtype)``; for float32 vertices
        (the fused mesh's) in one parallel pass without the (M, 3) float64 copies."""
        from ..._numba import PARALLEL_LOCK
        from ._kernels import kernels

        if vertices.dtype != np.float32 or not vertices.flags.c_contiguous:
            moves = self(vertices.astype(np.float64))
            vertices += moves.astype(vertices.dtype)
            return np.linalg.norm(moves, axis=1)
        moved = np.empty(len(vertices))
        with PARALLEL_LOCK:
            kernels().displace(vertices, np.asarray(self.origin, np.float64), float(self.step),
                               np.asarray(self.shape, np.int64), np.ascontiguousarray(self.nodes, np.float64), moved)
        return moved


def fit_displacement(points: np.ndarray, normals: np.ndarray, residual: np.ndarray, bounds: np.ndarray,
                     *, step: float, smoothness: float, anchor: float = 1e-3) -> Displacement:
    """The smooth field u on a grid of ``step`` m over ``bounds`` ((2, 3) min, max) that minimises
    Σ_i w_i (n_i · u(p_i) - r_i)² + smoothness Σ_edges |u_a - u_b|² + anchor Σ |u_a|², with w_i = 1 / (the
    number of constraints in p_i's nearest node's cell), so that every node holds its data term to about 1:
    ``points`` (M, 3), their plane's ``normals`` (M, 3), ``residual`` (M,) the distance to move along them."""
    lo = bounds[0] - 0.5 * step
    shape = np.maximum(np.ceil((bounds[1] + 0.5 * step - lo) / step).astype(np.int64) + 1, 2)
    G = int(np.prod(shape))
    idx, w = _trilinear(points, lo, step, shape)
    nearest = idx[np.arange(len(points)), w.argmax(1)]
    per_node = np.bincount(nearest, minlength=G).astype(np.float64)
    row_w = np.sqrt(1.0 / per_node[nearest])
    M = len(points)
    rows = np.repeat(np.arange(M), 24)
    cols = (idx[:, :, None] * 3 + np.arange(3)[None, None, :]).reshape(M, 24).ravel()
    vals = (w[:, :, None] * normals[:, None, :]).reshape(M, 24) * row_w[:, None]
    A = sparse.csr_matrix((vals.ravel(), (rows, cols)), shape=(M, 3 * G))
    b = residual * row_w
    # membrane: each grid edge, each component
    grid = np.arange(G).reshape(shape)
    pairs = []
    for ax in range(3):
        a = np.take(grid, np.arange(shape[ax] - 1), axis=ax).ravel()
        c = np.take(grid, np.arange(1, shape[ax]), axis=ax).ravel()
        pairs.append(np.c_[a, c])
    e = np.concatenate(pairs)
    E = len(e)
    r = np.repeat(np.arange(3 * E), 2)
    cc = np.stack([3 * e[:, None, 0] + np.arange(3), 3 * e[:, None, 1] + np.arange(3)], -1).reshape(-1)
    vv = np.tile([1.0, -1.0], 3 * E) * np.sqrt(smoothness)
    L = sparse.csr_matrix((vv, (r, cc)), shape=(3 * E, 3 * G))
    H = (A.T @ A + L.T @ L + anchor * sparse.identity(3 * G)).tocsc()
    x = spsolve(H, A.T @ b)
    return Displacement(lo, step, shape, np.asarray(x).reshape(G, 3))
