"""numba kernels of the per-frame work whose cost must not grow with the mesh: rasterising the fused mesh
(:class:`text2room.method.render.RasterRenderer`) and shading renders, culling it to a view, and the fusion step's
loops over the faces and vertices in view (:mod:`text2room.method.fusion`); and of the
final mesh's O(M) passes (:mod:`text2room.method.surface`) and the texture bake (:mod:`text2room.exports.texture`).
Plain
loops over arrays, most of them serial; a parallel kernel writes each output element from one loop iteration
only, so results do not depend on thread timing.

Conventions as in :mod:`text2room.camera`: camera frame OpenCV (x right, y down, z forward), z-depth in metres,
pixel (i, j) has its centre at (u, v) = (j + 0.5, i + 0.5).
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np

PARALLEL_LOCK = threading.Lock()
"""Held around every call of a parallel kernel: numba's own thread pool (the ``workqueue`` layer chosen below)
must not be entered from two threads at once, and a program may run rooms in threads."""
_NEAR = 1e-6  # metres: hits nearer than this to the camera plane are ignored
_EDGE_EPS = 1e-9  # barycentric slack, so that a pixel centre on a shared edge hits at least one of its faces
_BAND_ROWS = 16  # the rasteriser's bands of image rows, one thread each


def kernels() -> SimpleNamespace:
    """Compile (once per process; cached on disk where the package folder is writable) and return the kernels."""
    global _KERNELS
    if _KERNELS is not None:
        return _KERNELS
    with PARALLEL_LOCK:  # (one thread compiles; the others wait for it)
        if _KERNELS is None:
            _KERNELS = _compile()
    return _KERNELS


def _compile() -> SimpleNamespace:
    import numba

    # numba's own thread pool: no TBB/OpenMP version to match (numba.config's settings are made at import:
    # unknown to pyright)
    if numba.config.THREADING_LAYER == "default":  # pyright: ignore[reportPrivateImportUsage, reportAttributeAccessIssue]
        numba.config.THREADING_LAYER = "workqueue"  # pyright: ignore[reportPrivateImportUsage, reportAttributeAccessIssue]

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
                           cast_brute=cast_brute, shade=shade, **_fusion_kernels(numba),
                           **_mesh_kernels(numba))


_KERNELS = None


def _fusion_kernels(numba) -> dict:
    @numba.njit(cache=True)
    def replace_by_centroid(P, faces, index, fx, fy, cx, cy, region, rdepth, rel_tol, out):
        # faces whose centroid (camera frame) projects into region within rel_tol relative depth of the render
        H, W = region.shape
        for k in range(index.shape[0]):
            f = index[k]
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            z = (P[a, 2] + P[b, 2] + P[c, 2]) / 3.0
            if not z > 0.0:
                continue
            u = fx * ((P[a, 0] + P[b, 0] + P[c, 0]) / 3.0) / z + cx
            v = fy * ((P[a, 1] + P[b, 1] + P[c, 1]) / 3.0) / z + cy
            if not (u >= 0.0 and u < W and v >= 0.0 and v < H):
                continue
            i, j = int(np.floor(v)), int(np.floor(u))
            rd = rdepth[i, j]
            if region[i, j] and rd > 0 and abs(z - rd) <= rel_tol * rd:
                out[f] = True

    @numba.njit(cache=True)
    def refine(V, P, faces, index, n_weighted, weights, center, fx, fy, cx, cy, rdepth, observed, depth,
               pixel_w, tolerance, max_weight):
        # the consensus update of text2room.method.fusion.consensus.refine_vertices, on the camera-frame points P of the
        # view (updated with the vertices); returns the number of vertices moved
        n = V.shape[0]
        mark = np.zeros(n, np.bool_)
        for k in range(index.shape[0]):
            f = index[k]
            mark[faces[f, 0]] = True
            mark[faces[f, 1]] = True
            mark[faces[f, 2]] = True
        H, W = depth.shape
        moved = 0
        for q in range(min(n, n_weighted)):
            if not mark[q]:
                continue
            z = P[q, 2]
            if not z > 1e-3:
                continue
            u = fx * P[q, 0] / z + cx
            v = fy * P[q, 1] / z + cy
            if not (u >= 0.0 and u < W and v >= 0.0 and v < H):
                continue
            i, j = int(np.floor(v)), int(np.floor(u))
            rd = rdepth[i, j]
            if not (observed[i, j] and rd > 0 and abs(z - rd) <= tolerance * rd + 0.01):
                continue
            w = pixel_w[i, j]
            if not w > 0:
                continue
            Wv = weights[q]
            s = depth[i, j] / z  # the frame's point on the vertex's ray: c + (x - c) * s
            for r in range(3):
                x = np.float64(V[q, r])
                p = center[r] + (x - center[r]) * s
                V[q, r] = (Wv * x + w * p) / (Wv + w)
            scale = (Wv + w * s) / (Wv + w)
            P[q, 0] *= scale
            P[q, 1] *= scale
            P[q, 2] *= scale
            weights[q] = min(Wv + w, max_weight)
            moved += 1
        return moved

    @numba.njit(cache=True)
    def camera_grid(depth, fx, fy, cx, cy, out):
        # camera_rays(K) * depth[..., None] of text2room.camera, bit for bit: the camera-frame point of
        # every pixel, (H, W, 3) float64
        H, W = depth.shape
        for i in range(H):
            y = (np.float64(i) + 0.5 - cy) / fy
            for j in range(W):
                d = depth[i, j]
                out[i, j, 0] = ((np.float64(j) + 0.5 - cx) / fx) * d
                out[i, j, 1] = y * d
                out[i, j, 2] = 1.0 * d

    @numba.njit(cache=True, parallel=True)
    def grid_faces(mask, nearest, n_old, M, t, V, center, edge_threshold, normal_threshold, stretch, index, G,
                   status):  # mask, nearest, index: flat (H * W,); M: (H, W, 3)
        # fusion.fuse_frame's steps 1-3 over the (H, W) pixel grid (fusion._grid_faces_arrays): the vertex
        # index of each pixel (new vertices n_old, n_old + 1, ... for the mask's pixels in order, the render's
        # nearest vertex elsewhere), the float32 corner positions G (a new vertex: the frame's point M + t; an
        # old one: V) and the status (0: not a candidate, 1: dropped by the stretch filters, 2: kept) of the
        # faces (a, c, b) [status[0, q]] and (b, c, d) [status[1, q]] of every quad a = (i, j), b = (i, j + 1),
        # c = (i + 1, j), d = (i + 1, j + 1), q = i * (W - 1) + j. Returns the number of new vertices (-1, and
        # nothing done, if a pixel outside the mask names no vertex of the mesh: nearest >= n_old).
        H, W = M.shape[0], M.shape[1]
        n = n_old
        for p in range(H * W):
            if mask[p]:
                index[p] = n
                n += 1
            elif nearest[p] >= n_old:
                return -1  # not a vertex of the mesh
            else:
                index[p] = nearest[p]
        for i in numba.prange(H):
            for j in range(W):
                p = i * W + j
                x = index[p]
                if x >= n_old:
                    for r in range(3):
                        G[p, r] = np.float32(M[i, j, r] + t[r])
                elif x >= 0:
                    for r in range(3):
                        G[p, r] = V[x, r]
                else:
                    for r in range(3):
                        G[p, r] = 0.0
        for i in numba.prange(H - 1):
            for j in range(W - 1):
                for s in range(2):
                    if s == 0:  # (a, c, b)
                        p0, p1, p2 = i * W + j, (i + 1) * W + j, i * W + j + 1
                    else:  # (b, c, d)
                        p0, p1, p2 = i * W + j + 1, (i + 1) * W + j, (i + 1) * W + j + 1
                    i0, i1, i2 = index[p0], index[p1], index[p2]
                    code = 0  # a candidate has a new corner and no corner without a vertex
                    if (i0 >= n_old or i1 >= n_old or i2 >= n_old) and i0 >= 0 and i1 >= 0 and i2 >= 0:
                        code = 2
                    if code and stretch:
                        # fusion._stretch_filter_corners' float64 operations, in its order (np.linalg.norm of a
                        # 3-vector: the squares summed left to right; np.cross; the mean of the 3 corners)
                        ax, ay, az = np.float64(G[p0, 0]), np.float64(G[p0, 1]), np.float64(G[p0, 2])
                        bx, by, bz = np.float64(G[p1, 0]), np.float64(G[p1, 1]), np.float64(G[p1, 2])
                        cx, cy, cz = np.float64(G[p2, 0]), np.float64(G[p2, 1]), np.float64(G[p2, 2])
                        ex, ey, ez = ax - bx, ay - by, az - bz
                        fx, fy, fz = bx - cx, by - cy, bz - cz
                        gx, gy, gz = cx - ax, cy - ay, cz - az
                        if not (np.sqrt(ex * ex + ey * ey + ez * ez) <= edge_threshold
                                and np.sqrt(fx * fx + fy * fy + fz * fz) <= edge_threshold
                                and np.sqrt(gx * gx + gy * gy + gz * gz) <= edge_threshold):
                            code = 1
                        elif normal_threshold > -1:
                            ux, uy, uz = bx - ax, by - ay, bz - az
                            wx, wy, wz = cx - ax, cy - ay, cz - az
                            nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
                            vx = center[0] - (ax + bx + cx) / 3.0
                            vy = center[1] - (ay + by + cy) / 3.0
                            vz = center[2] - (az + bz + cz) / 3.0
                            denom = np.sqrt(nx * nx + ny * ny + nz * nz) * np.sqrt(vx * vx + vy * vy + vz * vz)
                            cos = (nx * vx + ny * vy + nz * vz) / denom if denom > 0 else -1.0
                            if not cos > normal_threshold:
                                code = 1
                    status[s, i * (W - 1) + j] = code
        return n - n_old

    @numba.njit(cache=True)
    def emit_grid_faces(index, status, H, W, n_old, n_new, covered):
        # the kept faces of grid_faces' status in the array code's order (every quad's first face, then
        # every quad's second), their new corners renumbered to the used new vertices only, the pixels of
        # those vertices, the number of candidates, and covered[i, j] (H, W): all four quads around pixel
        # (i, j) kept both faces
        Q = (H - 1) * (W - 1)
        n_candidates, n_kept = 0, 0
        quad_ok = np.empty(Q, np.bool_)
        for q in range(Q):
            s0, s1 = status[0, q], status[1, q]
            n_candidates += (s0 > 0) + (s1 > 0)
            n_kept += (s0 == 2) + (s1 == 2)
            quad_ok[q] = s0 == 2 and s1 == 2
        faces = np.empty((n_kept, 3), np.int64)
        used = np.zeros(n_new, np.bool_)
        k = 0
        for s in range(2):
            for i in range(H - 1):
                for j in range(W - 1):
                    if status[s, i * (W - 1) + j] != 2:
                        continue
                    if s == 0:  # (a, c, b)
                        p0, p1, p2 = i * W + j, (i + 1) * W + j, i * W + j + 1
                    else:  # (b, c, d)
                        p0, p1, p2 = i * W + j + 1, (i + 1) * W + j, (i + 1) * W + j + 1
                    faces[k, 0], faces[k, 1], faces[k, 2] = index[p0], index[p1], index[p2]
                    for r in range(3):
                        x = faces[k, r]
                        if x >= n_old:
                            used[x - n_old] = True
                    k += 1
        remap = np.empty(n_new, np.int64)
        n_used = 0
        for r in range(n_new):
            if used[r]:
                n_used += 1
            remap[r] = n_old + n_used - 1
        for k in range(n_kept):
            for r in range(3):
                x = faces[k, r]
                if x >= n_old:
                    faces[k, r] = remap[x - n_old]
        pixels = np.empty(n_used, np.int64)
        k = 0
        for p in range(H * W):
            x = index[p]
            if x >= n_old and used[x - n_old]:
                pixels[k] = p
                k += 1
        covered[:] = False
        for i in range(1, H - 1):
            for j in range(1, W - 1):
                q = i * (W - 1) + j
                covered[i, j] = quad_ok[q - W] and quad_ok[q - W + 1] and quad_ok[q - 1] and quad_ok[q]
        return faces, pixels, n_candidates

    @numba.njit(cache=True, parallel=True)
    def observation_weights(M, t, depth, edge_distance, center, e0, out):
        # consensus.observation_weights from the world points M + t (H, W, 3) of depth, the float32 distance
        # to the nearest depth edge and e0 (float32): np.gradient (central differences inside, one-sided at
        # the border), np.cross, the norms and the divisions of the array code, in its order
        H, W = depth.shape
        for i in numba.prange(H):
            for j in range(W):
                px, py, pz = M[i, j, 0] + t[0], M[i, j, 1] + t[1], M[i, j, 2] + t[2]
                j0, j1 = max(j - 1, 0), min(j + 1, W - 1)
                i0, i1 = max(i - 1, 0), min(i + 1, H - 1)
                ux = (M[i, j1, 0] + t[0]) - (M[i, j0, 0] + t[0])
                uy = (M[i, j1, 1] + t[1]) - (M[i, j0, 1] + t[1])
                uz = (M[i, j1, 2] + t[2]) - (M[i, j0, 2] + t[2])
                if j1 - j0 == 2:
                    ux, uy, uz = ux / 2.0, uy / 2.0, uz / 2.0
                vx = (M[i1, j, 0] + t[0]) - (M[i0, j, 0] + t[0])
                vy = (M[i1, j, 1] + t[1]) - (M[i0, j, 1] + t[1])
                vz = (M[i1, j, 2] + t[2]) - (M[i0, j, 2] + t[2])
                if i1 - i0 == 2:
                    vx, vy, vz = vx / 2.0, vy / 2.0, vz / 2.0
                nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
                rx, ry, rz = px - center[0], py - center[1], pz - center[2]
                denom = np.sqrt(nx * nx + ny * ny + nz * nz) * np.sqrt(rx * rx + ry * ry + rz * rz)
                cos = abs((nx * rx + ny * ry + nz * rz) / denom) if denom > 0 else 0.0
                edge = edge_distance[i, j] / e0
                if edge > np.float32(1.0):
                    edge = np.float32(1.0)
                d = depth[i, j]
                if d < 1e-3:
                    d = 1e-3
                out[i, j] = cos * np.float64(edge) / (d * d)

    @numba.njit(cache=True)
    def log_depth_edges(logd, threshold, out):
        # consensus.depth_edges from the log-depth: pixels with a jump larger than threshold to a 4-neighbour
        H, W = logd.shape
        for i in range(H):
            for j in range(W):
                x = logd[i, j]
                out[i, j] = ((j + 1 < W and abs(logd[i, j + 1] - x) > threshold)
                             or (j > 0 and abs(x - logd[i, j - 1]) > threshold)
                             or (i + 1 < H and abs(logd[i + 1, j] - x) > threshold)
                             or (i > 0 and abs(x - logd[i - 1, j]) > threshold))

    return {"replace_by_centroid": replace_by_centroid, "refine": refine, "camera_grid": camera_grid,
            "grid_faces": grid_faces, "emit_grid_faces": emit_grid_faces, "observation_weights": observation_weights,
            "log_depth_edges": log_depth_edges}


def _mesh_kernels(numba) -> dict:
    # the final mesh's O(M) passes (text2room.method.surface): the same float64 operations, in the same order, as
    # the numpy expressions they replace, without their (M, 3, 3) temporaries

    @numba.njit(cache=True)
    def face_area2(V, faces, out):
        # out[f] = |(b - a) x (c - a)| in float64 (np.linalg.norm(face_crosses(triangles(V, faces)), axis=1))
        for f in range(faces.shape[0]):
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            ax, ay, az = np.float64(V[a, 0]), np.float64(V[a, 1]), np.float64(V[a, 2])
            ux, uy, uz = np.float64(V[b, 0]) - ax, np.float64(V[b, 1]) - ay, np.float64(V[b, 2]) - az
            wx, wy, wz = np.float64(V[c, 0]) - ax, np.float64(V[c, 1]) - ay, np.float64(V[c, 2]) - az
            nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
            out[f] = np.sqrt(nx * nx + ny * ny + nz * nz)

    @numba.njit(cache=True)
    def vertex_cross_sums(V, faces, out):
        # out[v] += (b - a) x (c - a) of every face at v, in the order of np.add.at over corner 0, 1, then 2
        m = faces.shape[0]
        crosses = np.empty((m, 3))
        for f in range(m):
            a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
            ax, ay, az = np.float64(V[a, 0]), np.float64(V[a, 1]), np.float64(V[a, 2])
            ux, uy, uz = np.float64(V[b, 0]) - ax, np.float64(V[b, 1]) - ay, np.float64(V[b, 2]) - az
            wx, wy, wz = np.float64(V[c, 0]) - ax, np.float64(V[c, 1]) - ay, np.float64(V[c, 2]) - az
            crosses[f, 0], crosses[f, 1], crosses[f, 2] = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        for k in range(3):
            for f in range(m):
                v = faces[f, k]
                out[v, 0] += crosses[f, 0]
                out[v, 1] += crosses[f, 1]
                out[v, 2] += crosses[f, 2]

    @numba.njit(cache=True)
    def edge_counts(a, b, n_vertices, shared, forward):
        # per half-edge (a[k], b[k]): how many half-edges lie on its undirected edge, and how many of those run
        # from the lower to the higher vertex index; by buckets of the lower vertex (a counting sort), O(k)
        n = a.shape[0]
        start = np.zeros(n_vertices + 1, np.int64)
        for k in range(n):
            start[min(a[k], b[k]) + 1] += 1
        for v in range(n_vertices):
            start[v + 1] += start[v]
        fill = start[:-1].copy()
        members = np.empty(n, np.int64)
        for k in range(n):
            lo = min(a[k], b[k])
            members[fill[lo]] = k
            fill[lo] += 1
        for v in range(n_vertices):
            for p in range(start[v], start[v + 1]):
                k = members[p]
                hi = max(a[k], b[k])
                same, up = 0, 0
                for q in range(start[v], start[v + 1]):
                    m = members[q]
                    if max(a[m], b[m]) == hi:
                        same += 1
                        if a[m] < b[m]:
                            up += 1
                shared[k] = same
                forward[k] = up

    @numba.njit(cache=True)
    def compact_faces(faces, n_vertices, used, out):
        # used[v]: a face uses vertex v; out: faces renumbered to the used vertices, in vertex order (the
        # mask, cumsum and gather of Mesh.compact)
        for f in range(faces.shape[0]):
            used[faces[f, 0]] = True
            used[faces[f, 1]] = True
            used[faces[f, 2]] = True
        remap = np.empty(n_vertices, np.int64)
        count = 0
        for v in range(n_vertices):
            remap[v] = count
            if used[v]:
                count += 1
        for f in range(faces.shape[0]):
            out[f, 0], out[f, 1], out[f, 2] = remap[faces[f, 0]], remap[faces[f, 1]], remap[faces[f, 2]]

    @numba.njit(cache=True)
    def live_rows(rows, alive, out):
        # out: the rows with alive[k], in order, cast to out's dtype (rows[alive].astype(out.dtype))
        n = 0
        for k in range(rows.shape[0]):
            if alive[k]:
                for c in range(rows.shape[1]):
                    out[n, c] = rows[k, c]
                n += 1

    @numba.njit(cache=True)
    def first_triples(rows, n_values, keep):
        # keep[k]: row k (3 values in 0 .. n_values - 1, ascending within the row) is the first of its equal
        # rows; by buckets of the first value (a stable counting sort), each row compared with the earlier
        # rows of its bucket, O(M) for the small buckets of a mesh's faces
        n = rows.shape[0]
        start = np.zeros(n_values + 1, np.int64)
        for k in range(n):
            start[rows[k, 0] + 1] += 1
        for v in range(n_values):
            start[v + 1] += start[v]
        fill = start[:-1].copy()
        members = np.empty(n, np.int64)
        for k in range(n):
            members[fill[rows[k, 0]]] = k
            fill[rows[k, 0]] += 1
        for v in range(n_values):
            for p in range(start[v], start[v + 1]):
                k = members[p]
                first = True
                for q in range(start[v], p):
                    m = members[q]
                    if rows[m, 1] == rows[k, 1] and rows[m, 2] == rows[k, 2]:
                        first = False
                        break
                keep[k] = first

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

    @numba.njit(cache=True)
    def vertex_components(faces, n_vertices):
        # (n_vertices,) component label of each vertex, faces joining their corners (union-find), numbered in
        # the order of each component's lowest vertex: scipy.sparse.csgraph.connected_components' labels
        parent = np.arange(n_vertices)
        for f in range(faces.shape[0]):
            for e in range(2):
                x, y = faces[f, e], faces[f, e + 1]
                while parent[x] != x:  # (path halving)
                    parent[x] = parent[parent[x]]
                    x = parent[x]
                while parent[y] != y:
                    parent[y] = parent[parent[y]]
                    y = parent[y]
                if x != y:
                    if x < y:
                        parent[y] = x
                    else:
                        parent[x] = y
        label = np.empty(n_vertices, np.int64)
        count = 0
        for v in range(n_vertices):  # a root is its component's lowest vertex; children come after it
            r = v
            while parent[r] != r:
                r = parent[r]
            if r == v:
                label[v] = count
                count += 1
            else:
                label[v] = label[r]
        return label

    return {"face_area2": face_area2, "vertex_cross_sums": vertex_cross_sums, "edge_counts": edge_counts,
            "first_triples": first_triples, "compact_faces": compact_faces, "live_rows": live_rows,
            "uv_raster": uv_raster,
            "texel_points": texel_points, "texel_colors": texel_colors, "fill_outside": fill_outside,
            "vertex_components": vertex_components}
