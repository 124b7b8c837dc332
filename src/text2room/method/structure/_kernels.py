"""numba kernels of the structure stage's passes over every vertex and face of the fused mesh, which would
otherwise cost seconds per call on a 512² run's millions of faces: the area-weighted vertex normals
(:func:`text2room.method.structure.vertex_normals`) and the displacement field's trilinear evaluation
(:class:`text2room.method.structure.Displacement`), also fused with its application to a float32 mesh in place
(parallel: one vertex per iteration). Each does numpy's arithmetic in numpy's order, so the floats
are those of the plain-array versions they replace. They read the fused mesh's own buffers (float32 vertices,
the face slots with their dead ones skipped) instead of float64 or live-only copies: on a 512² run such a copy is
hundreds of MB of fresh memory, whose first touch costs more than the pass itself. Shared machinery in
:mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..._numba import compile_once


def _compile(numba) -> SimpleNamespace:
    @numba.njit(cache=True)
    def corner_sums(V, faces, alive, out, used):
        # out[v] += (b - a) x (c - a) of each face with alive[f] at each of its corners, corner 0 of every such
        # face first, then corner 1, then corner 2 (np.bincount's order over the concatenated corners of the
        # live faces), in float64 whatever V's float type; used[v] = True at their corners
        for corner in range(3):
            for f in range(faces.shape[0]):
                if not alive[f]:
                    continue
                i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
                x0, y0, z0 = np.float64(V[i0, 0]), np.float64(V[i0, 1]), np.float64(V[i0, 2])
                a0, a1, a2 = np.float64(V[i1, 0]) - x0, np.float64(V[i1, 1]) - y0, np.float64(V[i1, 2]) - z0
                b0, b1, b2 = np.float64(V[i2, 0]) - x0, np.float64(V[i2, 1]) - y0, np.float64(V[i2, 2]) - z0
                q = faces[f, corner]
                out[q, 0] += a1 * b2 - a2 * b1
                out[q, 1] += a2 * b0 - a0 * b2
                out[q, 2] += a0 * b1 - a1 * b0
                used[q] = True

    @numba.njit(cache=True)
    def unit_rows(out):
        # out[v] /= |out[v]| in place, zeros where the norm is not positive (numpy's sqrt of the squares summed
        # in order, then np.divide(..., where=norm > 0) into zeros)
        for v in range(out.shape[0]):
            x, y, z = out[v, 0], out[v, 1], out[v, 2]
            norm = np.sqrt(x * x + y * y + z * z)
            if norm > 0:
                out[v, 0], out[v, 1], out[v, 2] = x / norm, y / norm, z / norm
            else:
                out[v, 0], out[v, 1], out[v, 2] = 0.0, 0.0, 0.0

    @numba.njit(cache=True)
    def masked_bounds(V, used):
        # (2, 3) float64: the min and max of the rows of V with used[v] (inf / -inf if none)
        out = np.empty((2, 3))
        for a in range(3):
            out[0, a], out[1, a] = np.inf, -np.inf
        for v in range(V.shape[0]):
            if used[v]:
                for a in range(3):
                    x = np.float64(V[v, a])
                    if x < out[0, a]:
                        out[0, a] = x
                    if x > out[1, a]:
                        out[1, a] = x
        return out

    @numba.njit(cache=True)
    def trilinear(points, origin, step, shape, nodes, out):
        # out[m] = the trilinear interpolation of nodes ((G, 3), a grid of shape's nodes step apart from origin,
        # node (i, j, k) at row (i * shape[1] + j) * shape[2] + k) at points[m], clamped at the grid's border
        for m in range(points.shape[0]):
            i0 = np.empty(3, np.int64)
            f = np.empty(3)
            for a in range(3):
                g = (points[m, a] - origin[a]) / step
                i = min(max(np.int64(np.floor(g)), 0), shape[a] - 2)
                i0[a] = i
                f[a] = min(max(g - i, 0.0), 1.0)
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for c in range(8):
                o0, o1, o2 = (c >> 2) & 1, (c >> 1) & 1, c & 1
                w = (f[0] if o0 else 1.0 - f[0]) * (f[1] if o1 else 1.0 - f[1])
                w = w * (f[2] if o2 else 1.0 - f[2])
                row = ((i0[0] + o0) * shape[1] + (i0[1] + o1)) * shape[2] + (i0[2] + o2)
                s0 += nodes[row, 0] * w
                s1 += nodes[row, 1] * w
                s2 += nodes[row, 2] * w
            out[m, 0] = s0
            out[m, 1] = s1
            out[m, 2] = s2

    @numba.njit(cache=True, parallel=True)
    def displace(V, origin, step, shape, nodes, moved):
        # V[m] += float32(the trilinear displacement at V[m]) in place (V float32: numpy's V += u.astype(float32)
        # on trilinear's floats), moved[m] = |u(V[m])| (float64); one vertex per iteration (no thread writes
        # another's row)
        for m in numba.prange(V.shape[0]):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            g0 = (V[m, 0] - origin[0]) / step
            g1 = (V[m, 1] - origin[1]) / step
            g2 = (V[m, 2] - origin[2]) / step
            i0 = min(max(np.int64(np.floor(g0)), 0), shape[0] - 2)
            i1 = min(max(np.int64(np.floor(g1)), 0), shape[1] - 2)
            i2 = min(max(np.int64(np.floor(g2)), 0), shape[2] - 2)
            f0 = min(max(g0 - i0, 0.0), 1.0)
            f1 = min(max(g1 - i1, 0.0), 1.0)
            f2 = min(max(g2 - i2, 0.0), 1.0)
            for c in range(8):
                o0, o1, o2 = (c >> 2) & 1, (c >> 1) & 1, c & 1
                w = (f0 if o0 else 1.0 - f0) * (f1 if o1 else 1.0 - f1)
                w = w * (f2 if o2 else 1.0 - f2)
                row = ((i0 + o0) * shape[1] + (i1 + o1)) * shape[2] + (i2 + o2)
                s0 += nodes[row, 0] * w
                s1 += nodes[row, 1] * w
                s2 += nodes[row, 2] * w
            V[m, 0] = V[m, 0] + np.float32(s0)
            V[m, 1] = V[m, 1] + np.float32(s1)
            V[m, 2] = V[m, 2] + np.float32(s2)
            moved[m] = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)

    return SimpleNamespace(corner_sums=corner_sums, unit_rows=unit_rows, masked_bounds=masked_bounds,
                           trilinear=trilinear, displace=displace)


kernels = compile_once(_compile)
