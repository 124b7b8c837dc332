"""numba kernels of the fusion step's loops over the faces and vertices in view, whose cost must not grow
with the mesh: mesh fusion's triangulation, stretch filters and face replacement
(:mod:`text2room.method.fusion.mesh`, and the growable mesh's live rows), and consensus fusion's observation
weights, depth edges and vertex update (:mod:`text2room.method.fusion.consensus`).

Conventions as in :mod:`text2room.camera`: camera frame OpenCV (x right, y down, z forward), z-depth in
metres, pixel (i, j) has its centre at (u, v) = (j + 0.5, i + 0.5); shared machinery in
:mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..._numba import compile_once


def _compile(numba) -> SimpleNamespace:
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

    @numba.njit(cache=True)
    def live_rows(rows, alive, out):
        # out: the rows with alive[k], in order, cast to out's dtype (rows[alive].astype(out.dtype))
        n = 0
        for k in range(rows.shape[0]):
            if alive[k]:
                for c in range(rows.shape[1]):
                    out[n, c] = rows[k, c]
                n += 1

    return SimpleNamespace(replace_by_centroid=replace_by_centroid, refine=refine, grid_faces=grid_faces,
                           emit_grid_faces=emit_grid_faces, observation_weights=observation_weights,
                           log_depth_edges=log_depth_edges, live_rows=live_rows)


kernels = compile_once(_compile)
