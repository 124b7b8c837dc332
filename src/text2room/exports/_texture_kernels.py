"""numba kernels of the texture bake (:func:`text2room.exports.texture.bake_texture`): the rasterisation of
the UV layout, the texels' points and colours, and the fill outside the charts. Shared machinery in
:mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .._numba import EDGE_EPS as _EDGE_EPS
from .._numba import compile_once


def _compile(numba) -> SimpleNamespace:
    @numba.njit(cache=True)
    def uv_raster(P, faces, R, row0, face_of, bary):
        # the texture bake's coverage of texel rows row0 ... row0 + len(face_of) / R - 1: for every texel (i, j)
        # whose centre (j + 0.5, R - i - 0.5) lies in a face's UV triangle (P: (N, 2) float64 UVs in texels,
        # origin bottom left), that face (the first, on a shared edge) and the centre's barycentric weights of
        # the face's corners, at flat index (i - row0) * R + j
        for f in range(faces.shape[0]):
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            ax, ay = P[a, 0], P[a, 1]
            e1x, e1y = P[b, 0] - ax, P[b, 1] - ay
            e2x, e2y = P[c, 0] - ax, P[c, 1] - ay
            det = e1x * e2y - e1y * e2x
            if det == 0.0:
                continue
            inv = 1.0 / det
            xmin, xmax = min(ax, P[b, 0], P[c, 0]), max(ax, P[b, 0], P[c, 0])
            ymin, ymax = min(ay, P[b, 1], P[c, 1]), max(ay, P[b, 1], P[c, 1])
            row1 = row0 + face_of.shape[0] // R
            j0, j1 = max(0, int(np.ceil(xmin - 0.5))), min(R - 1, int(np.floor(xmax - 0.5)))
            i0, i1 = max(row0, int(np.ceil(R - ymax - 0.5))), min(row1 - 1, int(np.floor(R - ymin - 0.5)))
            for i in range(i0, i1 + 1):
                ry = R - i - 0.5 - ay
                for j in range(j0, j1 + 1):
                    p = (i - row0) * R + j
                    if face_of[p] >= 0:
                        continue
                    rx = j + 0.5 - ax
                    u = (rx * e2y - ry * e2x) * inv
                    v = (e1x * ry - e1y * rx) * inv
                    if u < -_EDGE_EPS or v < -_EDGE_EPS or u + v > 1.0 + _EDGE_EPS:
                        continue
                    face_of[p] = f
                    bary[p, 0], bary[p, 1], bary[p, 2] = 1.0 - u - v, u, v

    @numba.njit(cache=True, parallel=True)
    def texel_points(V, faces, face_of, bary, hit, out):
        # out[k] = the point of texel hit[k] (face face_of[hit[k]], its corners mixed in float64 with the weights
        # bary[hit[k]]), as float32
        for k in numba.prange(hit.shape[0]):
            p = hit[k]
            a, b, c = faces[face_of[p], 0], faces[face_of[p], 1], faces[face_of[p], 2]
            for ch in range(3):
                out[k, ch] = np.float32(bary[p, 0] * np.float64(V[a, ch]) + bary[p, 1] * np.float64(V[b, ch])
                                        + bary[p, 2] * np.float64(V[c, ch]))

    @numba.njit(cache=True, parallel=True)
    def texel_colors(colors, faces, ids, uvs, where, texture):
        # texture[where[k]] = the colours of face ids[k]'s corners mixed in float64 with the weights
        # (1 - u - v, u, v), (u, v) = uvs[k] (a ray-casting scene's primitive uvs), as float32
        for k in numba.prange(ids.shape[0]):
            f = ids[k]
            u, v = np.float64(uvs[k, 0]), np.float64(uvs[k, 1])
            w = 1.0 - u - v
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            for ch in range(3):
                texture[where[k], ch] = np.float32(w * np.float64(colors[a, ch]) + u * np.float64(colors[b, ch])
                                                   + v * np.float64(colors[c, ch]))

    @numba.njit(cache=True, parallel=True)
    def fill_outside(texture, inside, labels, inside_index):
        # each texel p not inside: texture[p] = texture[inside_index[labels[p] - 1]] (a nearest inside texel,
        # labels counting the inside texels from 1); the inside texels are only read
        for p in numba.prange(inside.shape[0]):
            if not inside[p]:
                q = inside_index[labels[p] - 1]
                for ch in range(3):
                    texture[p, ch] = texture[q, ch]

    return SimpleNamespace(uv_raster=uv_raster, texel_points=texel_points, texel_colors=texel_colors,
                           fill_outside=fill_outside)


kernels = compile_once(_compile)
