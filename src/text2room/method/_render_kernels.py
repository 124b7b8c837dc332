"""numba kernels of rendering the fused mesh (:mod:`text2room.method.render`), whose cost must not grow with
the mesh: the camera-frame points of the vertices, the rasteriser (:class:`~text2room.method.render.RasterRenderer`),
the frustum cull, the shading of renders and a brute-force ray cast for a handful of rays.

Conventions as in :mod:`text2room.camera`: camera frame OpenCV (x right, y down, z forward), z-depth in
metres, pixel (i, j) has its centre at (u, v) = (j + 0.5, i + 0.5); shared machinery in
:mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .._numba import EDGE_EPS as _EDGE_EPS
from .._numba import compile_once

_NEAR = 1e-6  # metres: hits nearer than this to the camera plane are ignored
_BAND_ROWS = 16  # the rasteriser's bands of image rows, one thread each


def _compile(numba) -> SimpleNamespace:
    # camera_point is a module global, not a closure cell: numba's cache key hashes a kernel's closure cells,
    # and a jitted function pickles differently in every process, so a kernel closing over it would be
    # compiled again (and its cache index grown) by every process
    global camera_point

    @numba.njit(cache=True, inline="always")
    def camera_point(V, R, t, k):  # vertex k of (N, 3) float32 world -> its float64 camera-frame point R V + t
        x, y, z = np.float64(V[k, 0]), np.float64(V[k, 1]), np.float64(V[k, 2])
        return (R[0, 0] * x + R[0, 1] * y + R[0, 2] * z + t[0], R[1, 0] * x + R[1, 1] * y + R[1, 2] * z + t[1],
                R[2, 0] * x + R[2, 1] * y + R[2, 2] * z + t[2])

    @numba.njit(cache=True, parallel=True)
    def to_camera_f64(vertices, R, t):  # (N, 3) float32 world -> (N, 3) float64 camera
        n = vertices.shape[0]
        out = np.empty((n, 3), np.float64)
        for k in numba.prange(n):
            out[k, 0], out[k, 1], out[k, 2] = camera_point(vertices, R, t, k)
        return out

    @numba.njit(cache=True, parallel=True)
    def rasterize(P, faces, index, fx, fy, cx, cy, W, H, zbuf, fid, bu, bv):
        # z-buffer of the faces index[k] in index order (a nearer hit replaces a farther one; on a tie the
        # first face stays), in three parallel passes whose result does not depend on the threads: each
        # face's pixel box; the faces listed per band of rows (in index order); each band drawn by one thread
        n = index.shape[0]
        box = np.empty((n, 4), np.int64)  # j0, j1, i0, i1 (i0 > i1: nothing to draw)
        for k in numba.prange(n):
            box[k, 2], box[k, 3] = 1, 0
            f = index[k]
            ia, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
            if P[ia, 2] <= _NEAR and P[ib, 2] <= _NEAR and P[ic, 2] <= _NEAR:
                continue
            # bounding box of the part of the triangle in front of the near plane, in pixels
            umin, umax, vmin, vmax = np.inf, -np.inf, np.inf, -np.inf
            for e in range(3):
                c0, c1 = faces[f, e], faces[f, (e + 1) % 3]
                x0, y0, z0 = P[c0, 0], P[c0, 1], P[c0, 2]
                x1, y1, z1 = P[c1, 0], P[c1, 1], P[c1, 2]
                if z0 > _NEAR:
                    u = fx * x0 / z0 + cx
                    v = fy * y0 / z0 + cy
                    umin, umax, vmin, vmax = min(umin, u), max(umax, u), min(vmin, v), max(vmax, v)
                if (z0 > _NEAR) != (z1 > _NEAR):  # the edge crosses the near plane
                    s = (_NEAR - z0) / (z1 - z0)
                    u = fx * (x0 + s * (x1 - x0)) / _NEAR + cx
                    v = fy * (y0 + s * (y1 - y0)) / _NEAR + cy
                    umin, umax, vmin, vmax = min(umin, u), max(umax, u), min(vmin, v), max(vmax, v)
            # pixel centres j + 0.5 in [umin, umax] (with a little slack: the ray test decides)
            j0 = max(0, int(np.ceil(umin - 0.5 - 1e-4)))
            j1 = min(W - 1, int(np.floor(umax - 0.5 + 1e-4)))
            i0 = max(0, int(np.ceil(vmin - 0.5 - 1e-4)))
            i1 = min(H - 1, int(np.floor(vmax - 0.5 + 1e-4)))
            if j0 <= j1 and i0 <= i1:
                box[k, 0], box[k, 1], box[k, 2], box[k, 3] = j0, j1, i0, i1
        rows = _BAND_ROWS
        nb = (H + rows - 1) // rows
        chunks = 64
        size = (n + chunks - 1) // chunks
        counts = np.zeros((chunks, nb), np.int64)
        for c in numba.prange(chunks):
            for k in range(c * size, min(n, (c + 1) * size)):
                if box[k, 2] <= box[k, 3]:
                    for b in range(box[k, 2] // rows, box[k, 3] // rows + 1):
                        counts[c, b] += 1
        start = np.empty((chunks, nb + 1), np.int64)  # band-major: a band's faces in index order
        total = 0
        for b in range(nb):
            for c in range(chunks):
                start[c, b] = total
                total += counts[c, b]
        start[0, nb] = total
        listed = np.empty(total, np.int64)
        for c in numba.prange(chunks):
            at = start[c, :nb].copy()
            for k in range(c * size, min(n, (c + 1) * size)):
                if box[k, 2] <= box[k, 3]:
                    for b in range(box[k, 2] // rows, box[k, 3] // rows + 1):
                        listed[at[b]] = k
                        at[b] += 1
        half = (nb + 1) // 2
        for t in numba.prange(nb):  # (even bands, then odd ones: neighbours go to different threads)
            b = 2 * t if t < half else 2 * (t - half) + 1
            r0, r1 = b * rows, min(H, (b + 1) * rows) - 1
            end = start[0, b + 1] if b + 1 < nb else total
            for q in range(start[0, b], end):
                k = listed[q]
                f = index[k]
                ia, ib, ic = faces[f, 0], faces[f, 1], faces[f, 2]
                ax, ay, az = P[ia, 0], P[ia, 1], P[ia, 2]
                e1x, e1y, e1z = P[ib, 0] - ax, P[ib, 1] - ay, P[ib, 2] - az
                e2x, e2y, e2z = P[ic, 0] - ax, P[ic, 1] - ay, P[ic, 2] - az
                tx, ty, tz = -ax, -ay, -az  # ray origin (the camera centre) minus corner a
                qvx, qvy, qvz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x  # t × e1
                tq = e2x * qvx + e2y * qvy + e2z * qvz
                for i in range(max(box[k, 2], r0), min(box[k, 3], r1) + 1):
                    dy = (i + 0.5 - cy) / fy
                    for j in range(box[k, 0], box[k, 1] + 1):
                        dx = (j + 0.5 - cx) / fx
                        # Möller–Trumbore with d = (dx, dy, 1)
                        px, py, pz = dy * e2z - e2y, e2x - dx * e2z, dx * e2y - dy * e2x  # d × e2
                        det = e1x * px + e1y * py + e1z * pz
                        if det == 0.0:
                            continue
                        inv = 1.0 / det
                        u = (tx * px + ty * py + tz * pz) * inv
                        if u < -_EDGE_EPS or u > 1.0 + _EDGE_EPS:
                            continue
                        v = (dx * qvx + dy * qvy + qvz) * inv
                        if v < -_EDGE_EPS or u + v > 1.0 + _EDGE_EPS:
                            continue
                        z = tq * inv
                        p = i * W + j
                        if z > _NEAR and z < zbuf[p]:
                            zbuf[p] = z
                            fid[p] = f
                            bu[p] = u
                            bv[p] = v

    @numba.njit(cache=True)
    def shade(fid, bu, bv, clipped, faces, colors, rgb, nearest):
        # per pixel that sees a face (fid >= 0), with barycentrics (1 - u - v, u, v) of the hit: its colour
        # interpolated there (float32 sums, as einsum makes them), clipped to [0, 1], and the corner of
        # largest weight (the first on a tie, as argmax). clipped: the rasteriser's float64 (u, v), clipped
        # to [0, 1] before the cast to float32; else a ray caster's float32 (u, v), unclipped
        one = np.float32(1.0)
        for p in range(fid.shape[0]):
            f = fid[p]
            if f < 0:
                continue
            if clipped:
                u = min(max(np.float64(bu[p]), 0.0), 1.0)
                v = min(max(np.float64(bv[p]), 0.0), 1.0)
                w0, w1, w2 = np.float32(min(max(1.0 - u - v, 0.0), 1.0)), np.float32(u), np.float32(v)
            else:
                w1, w2 = np.float32(bu[p]), np.float32(bv[p])
                w0 = (one - w1) - w2
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            for ch in range(3):
                x = w0 * colors[a, ch] + w1 * colors[b, ch]
                x = x + w2 * colors[c, ch]
                rgb[p, ch] = min(max(x, np.float32(0.0)), one)
            k, best = 0, w0
            if w1 > best:
                k, best = 1, w1
            if w2 > best:
                k = 2
            nearest[p] = faces[f, k]

    @numba.njit(cache=True, parallel=True)
    def frustum_cull(V, R, t, faces, use, planes, margin, P, inside):
        # the sorted indices of the faces where use is True that may lie in the frustum: a vertex is inside when
        # its camera-frame point (camera_point, as to_camera_f64) is within margin of every half-space, a
        # face when any corner is. P (N, 3) gets the camera-frame points of the kept faces' corners only (the
        # inside vertices, then the others of the kept faces); the other rows are left as they were. Counted
        # and filled per block of faces, so that the output does not depend on the threads
        n = V.shape[0]
        for k in numba.prange(n):
            p0, p1, p2 = camera_point(V, R, t, k)
            ok = p2 > -margin
            for q in range(4):
                if ok:
                    ok = planes[q, 0] * p0 + planes[q, 1] * p1 + planes[q, 2] * p2 > -margin
            inside[k] = ok
            if ok:
                P[k, 0], P[k, 1], P[k, 2] = p0, p1, p2
        m = faces.shape[0]
        blocks = 64
        size = (m + blocks - 1) // blocks
        keep = np.empty(m, np.bool_)
        counts = np.zeros(blocks + 1, np.int64)
        for b in numba.prange(blocks):
            c = 0
            for f in range(b * size, min(m, (b + 1) * size)):
                kf = use[f] and (inside[faces[f, 0]] or inside[faces[f, 1]] or inside[faces[f, 2]])
                keep[f] = kf
                c += kf
            counts[b + 1] = c
        offsets = np.cumsum(counts)
        out = np.empty(offsets[blocks], np.int64)
        for b in numba.prange(blocks):
            o = offsets[b]
            for f in range(b * size, min(m, (b + 1) * size)):
                if keep[f]:
                    out[o] = f
                    o += 1
        # the kept faces' corners outside the frustum (a corner shared by faces of two blocks is written by
        # both, with the same value)
        for b in numba.prange(blocks):
            for k in range(offsets[b], offsets[b + 1]):
                f = out[k]
                for e in range(3):
                    c = faces[f, e]
                    if not inside[c]:
                        P[c, 0], P[c, 1], P[c, 2] = camera_point(V, R, t, c)
        return out

    @numba.njit(cache=True)
    def cast_brute(V, faces, index, origins, dirs, t_hit, ids, uvs):
        # every ray against every face (Möller–Trumbore, float64): for a handful of rays, cheaper than a BVH
        for r in range(origins.shape[0]):
            ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
            dx, dy, dz = dirs[r, 0], dirs[r, 1], dirs[r, 2]
            for k in range(index.shape[0]):
                f = index[k]
                ax, ay, az = np.float64(V[faces[f, 0], 0]), np.float64(V[faces[f, 0], 1]), np.float64(V[faces[f, 0], 2])
                e1x, e1y, e1z = V[faces[f, 1], 0] - ax, V[faces[f, 1], 1] - ay, V[faces[f, 1], 2] - az
                e2x, e2y, e2z = V[faces[f, 2], 0] - ax, V[faces[f, 2], 1] - ay, V[faces[f, 2], 2] - az
                px, py, pz = dy * e2z - dz * e2y, dz * e2x - dx * e2z, dx * e2y - dy * e2x
                det = e1x * px + e1y * py + e1z * pz
                if det == 0.0:
                    continue
                inv = 1.0 / det
                tx, ty, tz = ox - ax, oy - ay, oz - az
                u = (tx * px + ty * py + tz * pz) * inv
                if u < 0.0 or u > 1.0:
                    continue
                qx, qy, qz = ty * e1z - tz * e1y, tz * e1x - tx * e1z, tx * e1y - ty * e1x
                v = (dx * qx + dy * qy + dz * qz) * inv
                if v < 0.0 or u + v > 1.0:
                    continue
                t = (e2x * qx + e2y * qy + e2z * qz) * inv
                if t > 0.0 and t < t_hit[r]:
                    t_hit[r], ids[r], uvs[r, 0], uvs[r, 1] = t, f, u, v

    return SimpleNamespace(to_camera=to_camera_f64, rasterize=rasterize, frustum_cull=frustum_cull,
                           cast_brute=cast_brute, shade=shade)


kernels = compile_once(_compile)
