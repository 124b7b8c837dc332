"""numba kernels of the final mesh's O(M) passes (:mod:`text2room.method.surface`): the same float64
operations, in the same order, as the numpy expressions they replace, without their (M, 3, 3)
temporaries; face areas, vertex normals' sums, edge counts, duplicate faces, connected components.
Shared machinery in :mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .._numba import compile_once


def _compile(numba) -> SimpleNamespace:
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

    return SimpleNamespace(face_area2=face_area2, vertex_cross_sums=vertex_cross_sums, edge_counts=edge_counts,
                           first_triples=first_triples, vertex_components=vertex_components)


kernels = compile_once(_compile)
