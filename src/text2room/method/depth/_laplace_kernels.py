"""numba kernels of :mod:`text2room.method.depth._laplace` (a module of their own, imported when first needed: kernels
that call each other are cached on disk only as module-level functions)."""

from __future__ import annotations

import math

import numba
import numpy as np

njit = numba.njit(cache=True)


@njit
def components(unknown, known):
    """4-connected components of ``unknown``. Returns the label image (-1 elsewhere), each pixel's rank in its
    component in row-major order, and per component: its size, bounding box (i0, i1, j0, j1), whether it has
    a known neighbour, and its matrix bandwidth in row-major order (the largest rank difference of two
    neighbours)."""
    H, W = unknown.shape
    label = np.full((H, W), -1, np.int32)
    stack = np.empty(H * W, np.int32)
    m = 0
    for i0 in range(H):
        for j0 in range(W):
            if not unknown[i0, j0] or label[i0, j0] >= 0:
                continue
            label[i0, j0] = m
            stack[0] = i0 * W + j0
            top = 1
            while top > 0:
                top -= 1
                q = stack[top]
                i = q // W
                j = q - i * W
                if i > 0 and unknown[i - 1, j] and label[i - 1, j] < 0:
                    label[i - 1, j] = m
                    stack[top] = q - W
                    top += 1
                if i + 1 < H and unknown[i + 1, j] and label[i + 1, j] < 0:
                    label[i + 1, j] = m
                    stack[top] = q + W
                    top += 1
                if j > 0 and unknown[i, j - 1] and label[i, j - 1] < 0:
                    label[i, j - 1] = m
                    stack[top] = q - 1
                    top += 1
                if j + 1 < W and unknown[i, j + 1] and label[i, j + 1] < 0:
                    label[i, j + 1] = m
                    stack[top] = q + 1
                    top += 1
            m += 1
    sizes = np.zeros(m, np.int64)
    boxes = np.empty((m, 4), np.int64)
    boxes[:, 0] = H
    boxes[:, 1] = 0
    boxes[:, 2] = W
    boxes[:, 3] = 0
    touches = np.zeros(m, np.bool_)
    band = np.zeros(m, np.int64)
    rank = np.zeros((H, W), np.int32)
    for i in range(H):
        for j in range(W):
            k = label[i, j]
            if k < 0:
                continue
            r = sizes[k]
            rank[i, j] = r
            sizes[k] = r + 1
            boxes[k, 0] = min(boxes[k, 0], i)
            boxes[k, 1] = i + 1
            boxes[k, 2] = min(boxes[k, 2], j)
            boxes[k, 3] = max(boxes[k, 3], j + 1)
            if i > 0:
                if label[i - 1, j] == k:
                    band[k] = max(band[k], r - rank[i - 1, j])
                elif known[i - 1, j]:
                    touches[k] = True
            if j > 0:
                if label[i, j - 1] == k:
                    band[k] = max(band[k], 1)
                elif known[i, j - 1]:
                    touches[k] = True
            if (i + 1 < H and known[i + 1, j]) or (j + 1 < W and known[i, j + 1]):
                touches[k] = True
    return label, rank, sizes, boxes, touches, band


@njit
def _row(label, k, known, c, eps, i, j):
    """Pixel (i, j)'s row of component ``k``'s system: its diagonal (eps plus one per neighbour in the component
    or known; others, and the image border, are Neumann) and its right-hand side (the known neighbours'
    values), over the neighbours above, left, right and below, in that order."""
    H, W = label.shape
    d = eps
    s = 0.0
    for di, dj in ((-1, 0), (0, -1), (0, 1), (1, 0)):
        a, b = i + di, j + dj
        if a < 0 or a >= H or b < 0 or b >= W:
            continue
        if label[a, b] == k:
            d += 1.0
        elif known[a, b]:
            d += 1.0
            s += c[a, b]
    return d, s


@njit
def band_solve(label, rank, solve, sizes, band, known, c, eps):
    """Solve the components with ``solve[k]`` by a banded Cholesky factorisation in row-major order (the
    order of ``rank``; ``band``: their bandwidths in it, as :func:`components` gives them); write the
    solution into ``c``."""
    H, W = label.shape
    m = len(sizes)
    start = np.zeros(m + 1, np.int64)
    for k in range(m):
        start[k + 1] = start[k] + (sizes[k] if solve[k] else 0)
    cells = np.empty(start[m], np.int64)
    for i in range(H):
        for j in range(W):
            k = label[i, j]
            if k >= 0 and solve[k]:
                cells[start[k] + rank[i, j]] = i * W + j
    need = 0
    for k in range(m):
        if solve[k]:
            need = max(need, sizes[k] * (band[k] + 1))
    scratch = np.empty(need)
    f = np.empty(start[m])
    for k in range(m):
        if not solve[k]:
            continue
        n = sizes[k]
        base = start[k]
        b = band[k]
        B = scratch[:n * (b + 1)].reshape(n, b + 1)
        B[:] = 0.0
        # B[t, d] = A[t, t - d], d = 0..b; f[base + t]: the right-hand side, then the solution
        for t in range(n):
            q = cells[base + t]
            i = q // W
            j = q - i * W
            if i > 0 and label[i - 1, j] == k:  # the couplings to earlier pixels (the band below the diagonal)
                B[t, t - rank[i - 1, j]] = -1.0
            if j > 0 and label[i, j - 1] == k:
                B[t, 1] = -1.0
            B[t, 0], f[base + t] = _row(label, k, known, c, eps, i, j)
        # Cholesky, A = L L^T, L stored in B
        for t in range(n):
            lo = max(0, t - b)
            for u in range(lo, t):
                s = B[t, t - u]
                for r in range(max(lo, u - b), u):
                    s -= B[t, t - r] * B[u, u - r]
                B[t, t - u] = s / B[u, 0]
            s = B[t, 0]
            for r in range(lo, t):
                s -= B[t, t - r] * B[t, t - r]
            B[t, 0] = math.sqrt(s)
        for t in range(n):  # L y = f
            s = f[base + t]
            for r in range(max(0, t - b), t):
                s -= B[t, t - r] * f[base + r]
            f[base + t] = s / B[t, 0]
        for t in range(n - 1, -1, -1):  # L^T x = y
            s = f[base + t]
            for r in range(t + 1, min(n, t + b + 1)):
                s -= B[r, r - t] * f[base + r]
            f[base + t] = s / B[t, 0]
        for t in range(n):
            q = cells[base + t]
            i = q // W
            c[i, q - i * W] = f[base + t]


@njit
def fine_level(label, k, known, c, eps, i0, i1, j0, j1):
    """Diagonal and right-hand side of component ``k`` on its box, padded by one zero cell on each side
    (off-diagonals are -1 between neighbours that both have a diagonal)."""
    D = np.zeros((i1 - i0 + 2, j1 - j0 + 2))
    F = np.zeros((i1 - i0 + 2, j1 - j0 + 2))
    for i in range(i0, i1):
        for j in range(j0, j1):
            if label[i, j] != k:
                continue
            D[i - i0 + 1, j - j0 + 1], F[i - i0 + 1, j - j0 + 1] = _row(label, k, known, c, eps, i, j)
    return D, F


@njit
def coarsen(D, WX, WY, unit, Dc, WXc, WYc):
    """Galerkin operator P^T A P of 2x2 piecewise-constant aggregation into (zeroed) Dc, WXc, WYc.
    ``WX[i, j]``/``WY[i, j]``: the coupling of cell (i, j) to (i, j+1)/(i+1, j); ``unit``: all couplings
    are 1 between cells with a diagonal (the fine level; WX, WY unused)."""
    for i in range(1, D.shape[0] - 1):
        ic = (i + 1) // 2
        for j in range(1, D.shape[1] - 1):
            d = D[i, j]
            if d == 0.0:
                continue
            jc = (j + 1) // 2
            if unit:
                wx = 1.0 if D[i, j + 1] != 0.0 else 0.0
                wy = 1.0 if D[i + 1, j] != 0.0 else 0.0
            else:
                wx = WX[i, j]
                wy = WY[i, j]
            Dc[ic, jc] += d
            if j % 2 == 1:  # (i, j + 1) in the same 2x2 block
                Dc[ic, jc] -= 2.0 * wx
            else:
                WXc[ic, jc] += wx
            if i % 2 == 1:
                Dc[ic, jc] -= 2.0 * wy
            else:
                WYc[ic, jc] += wy


@njit
def _neighbours(x, WX, WY, unit, i, j):  # the coupled neighbours' sum, sum_q w_pq x_q
    if unit:
        return x[i, j - 1] + x[i, j + 1] + x[i - 1, j] + x[i + 1, j]
    return WX[i, j - 1] * x[i, j - 1] + WX[i, j] * x[i, j + 1] + WY[i - 1, j] * x[i - 1, j] + WY[i, j] * x[i + 1, j]


# Gauss-Seidel in red-black order: red cells have (i + j) even (padded indices), row i's first red column is
# 1 + (i + 1) % 2, its first black one 1 + i % 2. A red sweep leaves the residual zero at red cells, a black
# sweep at black cells, and a sweep of one colour does not read the old values of that colour: so the passes
# below skip the residual of the cells just swept, the prolongation onto the cells about to be swept, and the
# zeroing before the first sweep (exactly the same operator in exact arithmetic). Each pass runs its stages
# a row or two apart, so that it reads the arrays once.


@njit
def presmooth_restrict(x, f, ID, D, WX, WY, unit, fc):
    """x = a red then a black Gauss-Seidel sweep from zero on A x = f; fc = P^T (f - A x) (2x2 sums)."""
    h = x.shape[0] - 2
    w = x.shape[1] - 2
    fc[:] = 0.0
    for s in range(1, h + 3):
        i = s
        if i <= h:
            for j in range(1 + (i + 1) % 2, w + 1, 2):
                x[i, j] = f[i, j] * ID[i, j]
        i = s - 1
        if 1 <= i <= h:
            for j in range(1 + i % 2, w + 1, 2):
                x[i, j] = (f[i, j] + _neighbours(x, WX, WY, unit, i, j)) * ID[i, j]
        i = s - 2
        if i >= 1:
            ic = (i + 1) // 2
            for j in range(1 + (i + 1) % 2, w + 1, 2):
                d = D[i, j]
                if d != 0.0:
                    fc[ic, (j + 1) // 2] += f[i, j] - (d * x[i, j] - _neighbours(x, WX, WY, unit, i, j))


@njit
def prolong_postsmooth(x, f, ID, WX, WY, unit, xc, alpha):
    """x += alpha P xc, then a black and a red sweep; returns f . x (the new x)."""
    h = x.shape[0] - 2
    w = x.shape[1] - 2
    fx = 0.0
    for s in range(1, h + 3):
        i = s
        if i <= h:
            ic = (i + 1) // 2
            for j in range(1 + (i + 1) % 2, w + 1, 2):
                if ID[i, j] != 0.0:
                    x[i, j] += alpha * xc[ic, (j + 1) // 2]
        for i, first in ((s - 1, 1 + (s - 1) % 2), (s - 2, 1 + (s - 1) % 2)):  # black row s-1, red row s-2
            if 1 <= i <= h:
                for j in range(first, w + 1, 2):
                    v = (f[i, j] + _neighbours(x, WX, WY, unit, i, j)) * ID[i, j]
                    x[i, j] = v
                    fx += f[i, j] * v
    return fx


@njit
def level(buf, shapes, starts, lv):
    return buf[starts[lv]:starts[lv + 1]].reshape(shapes[lv, 0], shapes[lv, 1])


@njit
def vcycle(D, ID, WX, WY, X, Fb, shapes, starts, alpha):
    """X's level 0 ~ A^-1 (Fb's level 0) by one symmetric V-cycle from zero; returns their dot product. The
    levels' (padded) arrays lie one after another in the flat buffers, level lv at starts[lv]:starts[lv + 1],
    shaped shapes[lv]; level 0 has unit couplings (its WX, WY unused)."""
    L = len(shapes)
    for lv in range(L - 1):
        presmooth_restrict(level(X, shapes, starts, lv), level(Fb, shapes, starts, lv), level(ID, shapes, starts, lv),
                           level(D, shapes, starts, lv), level(WX, shapes, starts, lv), level(WY, shapes, starts, lv),
                           lv == 0, level(Fb, shapes, starts, lv + 1))
    x = level(X, shapes, starts, L - 1)
    f = level(Fb, shapes, starts, L - 1)
    idg = level(ID, shapes, starts, L - 1)
    fx = 0.0
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            x[i, j] = f[i, j] * idg[i, j]
            fx += f[i, j] * x[i, j]
    for lv in range(L - 2, -1, -1):
        fx = prolong_postsmooth(level(X, shapes, starts, lv), level(Fb, shapes, starts, lv),
                                level(ID, shapes, starts, lv), level(WX, shapes, starts, lv),
                                level(WY, shapes, starts, lv), lv == 0, level(X, shapes, starts, lv + 1), alpha)
    return fx


@njit
def direction(p, z, beta, D, q):
    """p = z + beta p, q = A p (fine level); returns p . q."""
    h = p.shape[0] - 2
    w = p.shape[1] - 2
    pq = 0.0
    for s in range(1, h + 2):
        if s <= h:
            for j in range(1, w + 1):
                p[s, j] = z[s, j] + beta * p[s, j]
        i = s - 1
        if i >= 1:
            for j in range(1, w + 1):
                d = D[i, j]
                if d != 0.0:
                    v = d * p[i, j] - (p[i, j - 1] + p[i, j + 1] + p[i - 1, j] + p[i + 1, j])
                    q[i, j] = v
                    pq += p[i, j] * v
    return pq


@njit
def residual(x, F, D, r):
    """r = F - A x (fine level); returns max |r|."""
    rmax = 0.0
    for i in range(1, x.shape[0] - 1):
        for j in range(1, x.shape[1] - 1):
            d = D[i, j]
            if d != 0.0:
                v = F[i, j] - (d * x[i, j] - (x[i, j - 1] + x[i, j + 1] + x[i - 1, j] + x[i + 1, j]))
                r[i, j] = v
                rmax = max(rmax, abs(v))
    return rmax


@njit
def pcg(D0, F, tol, maxit, alpha, check_at, check_ratio):
    """x with max|F - A x| <= tol by multigrid-preconditioned conjugate gradients, and whether it got there
    within ``maxit`` iterations (it gives up early, when the residual after ``check_at`` iterations is more
    than ``check_ratio`` times the first one). D0, F: the fine level's diagonal and right-hand side
    (``fine_level``)."""
    L = 1
    h, w = D0.shape[0] - 2, D0.shape[1] - 2
    while h > 1 or w > 1:
        h, w = (h + 1) // 2, (w + 1) // 2
        L += 1
    shapes = np.zeros((L, 2), np.int64)
    starts = np.zeros(L + 1, np.int64)
    h, w = D0.shape[0] - 2, D0.shape[1] - 2
    for lv in range(L):
        shapes[lv, 0], shapes[lv, 1] = h + 2, w + 2
        starts[lv + 1] = starts[lv] + (h + 2) * (w + 2)
        h, w = (h + 1) // 2, (w + 1) // 2
    n = starts[L]
    D = np.zeros(n)
    WX = np.zeros(n)
    WY = np.zeros(n)
    level(D, shapes, starts, 0)[:] = D0
    for lv in range(L - 1):
        coarsen(level(D, shapes, starts, lv), level(WX, shapes, starts, lv), level(WY, shapes, starts, lv),
                lv == 0, level(D, shapes, starts, lv + 1), level(WX, shapes, starts, lv + 1),
                level(WY, shapes, starts, lv + 1))
    ID = np.zeros(n)
    for t in range(n):
        if D[t] != 0.0:
            ID[t] = 1.0 / D[t]
    X = np.zeros(n)
    Fb = np.zeros(n)
    r = level(Fb, shapes, starts, 0)  # the residual is the V-cycle's level-0 right-hand side ...
    r[:] = F
    z = level(X, shapes, starts, 0)  # ... and the preconditioned residual its level-0 result
    x = np.zeros_like(F)
    q = np.zeros_like(F)
    p = np.zeros_like(F)
    rmax = 0.0
    for i in range(F.shape[0]):
        for j in range(F.shape[1]):
            rmax = max(rmax, abs(r[i, j]))
    if rmax <= tol:
        return x, True
    rmax0 = rmax
    rz = vcycle(D, ID, WX, WY, X, Fb, shapes, starts, alpha)
    beta = 0.0
    for it in range(maxit):
        pq = direction(p, z, beta, D0, q)
        if not pq > 0.0:
            break
        a = rz / pq
        rmax = 0.0
        for i in range(1, F.shape[0] - 1):
            for j in range(1, F.shape[1] - 1):
                x[i, j] += a * p[i, j]
                v = r[i, j] - a * q[i, j]
                r[i, j] = v
                rmax = max(rmax, abs(v))
        if rmax <= tol and residual(x, F, D0, r) <= tol:  # the true residual, not the recurrence's
            return x, True
        if it + 1 == check_at and rmax > check_ratio * rmax0:
            break
        rz2 = vcycle(D, ID, WX, WY, X, Fb, shapes, starts, alpha)
        beta = rz2 / rz
        rz = rz2
    return x, False
