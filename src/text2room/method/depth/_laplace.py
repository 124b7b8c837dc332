"""The linear solve behind :func:`~.alignment.harmonic_correction`: the 4-neighbour Laplace equation on
the unknown pixels of a mask, with Dirichlet values at known neighbours, Neumann (no coupling) elsewhere and a
small ``eps`` on the diagonal.

The unknown pixels are split into 4-connected components, each an independent system:

* a component with no known neighbour has a zero right-hand side, so its solution is exactly 0;
* a small or thin component is solved directly, by a banded Cholesky factorisation in the row-major order
  of its pixels;
* a large component is solved on its bounding box by conjugate gradients preconditioned with one geometric
  multigrid V-cycle: 2x2 piecewise-constant aggregation with Galerkin coarse operators (still 5-point stencils)
  down to one cell, one red-black Gauss-Seidel sweep before and the reversed sweep after the coarse correction
  (so the preconditioner is symmetric), the correction over-weighted by 2 (a piecewise-constant prolongation
  underestimates smooth corrections by that factor). It stops when the max-norm of the true residual is at
  most :data:`RESIDUAL_TOLERANCE` times that of the right-hand side, and falls back to a sparse direct solve
  (SuperLU) when it converges too slowly (:data:`STALL_CHECK`, :data:`MAX_ITERATIONS`).

All kernels are serial plain loops with a fixed order of operations: the result does not depend on the
number of threads or on timing.

Why hand-written rather than a library's algebraic multigrid: on the first 30 harmonic corrections of a default
512² run (1,900 to 217,000 unknowns each), this solver took 0.62 s in all (its own system build included), at
most 1.4e-13 from SuperLU's exact solve; pyamg 5.4 (CG with a V-cycle, ``tol`` 1e-12) took 8.2 s with
Ruge-Stüben and 23 s with smoothed aggregation, scipy's CG preconditioned by pyamg's smoothed aggregation
20.9 s (at most 1e-12 to 3e-12 from the exact solve), SuperLU itself 7.5 s, and building the sparse matrix with
numpy alone 0.64 s (2 shared CPU cores; the ratios are the figure: 13x, 37x, 34x)::

    python bench/harmonic_solve.py --capture DIR --frames 30
    python bench/laplace_solver.py --inputs DIR --repeats 3
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np

RESIDUAL_TOLERANCE = 1e-13
"""Conjugate gradients stop at ``max|b - A x| <= RESIDUAL_TOLERANCE * max|b|``. Since every row of ``A`` has
``eps`` more on its diagonal than the sum of its off-diagonal magnitudes, ``||A^-1||_inf <= 1 / eps``, so the
error is at most ``1e-13 max|b| / eps`` (``1e-7 max|b|`` at ``eps = 1e-6``); measured on real frames it is
below 1e-12."""
MAX_ITERATIONS = 100
STALL_CHECK = (20, 1e-4)
"""Conjugate gradients give up (and the component is solved by SuperLU) when the residual after 20
iterations is not below 1e-4 times the first: on real frames it is below 1e-10 times by then (convergence
about 0.3 per iteration), but a long corridor (a spiral) defeats the 2x2 aggregation."""
BAND_COST_LIMIT = 5e5
"""A component is solved directly when ``pixels * band**2`` (twice the factorisation's multiply-adds) is at
most this: about where the banded solve stops being faster than the multigrid one (a disc of 600 pixels)."""
OVERCORRECTION = 2.0
"""The coarse-grid correction's weight (a 2x2 piecewise-constant prolongation gets smooth errors half right:
2 needs 26 iterations on the largest real regions, 1 about 110)."""
_KERNELS: SimpleNamespace | None = None
_LOCK = threading.Lock()


def kernels() -> SimpleNamespace:
    """The kernels of :mod:`._laplace_kernels`, imported (and compiled, or loaded from numba's disk
    cache) once per process."""
    global _KERNELS
    if _KERNELS is not None:
        return _KERNELS
    with _LOCK:
        if _KERNELS is None:
            from . import _laplace_kernels as m

            _KERNELS = SimpleNamespace(components=m.components, band_solve=m.band_solve, fine_level=m.fine_level,
                                       pcg=m.pcg)
    return _KERNELS


def solve(c: np.ndarray, known: np.ndarray, unknown: np.ndarray, eps: float) -> None:
    """Write into ``c`` ((H, W) float64, C-contiguous) the solution at the ``unknown`` pixels, with Dirichlet
    values ``c`` at the ``known`` pixels (``unknown`` and ``known`` disjoint (H, W) bool)."""
    k = kernels()
    known = np.ascontiguousarray(known, np.bool_)
    unknown = np.ascontiguousarray(unknown, np.bool_)
    label, rank, sizes, boxes, touches, band = k.components(unknown, known)
    direct = sizes.astype(np.float64) * band.astype(np.float64) ** 2 <= BAND_COST_LIMIT
    if (touches & direct).any():
        k.band_solve(label, rank, touches & direct, sizes, band, known, c, eps)
    for comp in np.flatnonzero(touches & ~direct):
        i0, i1, j0, j1 = (int(v) for v in boxes[comp])
        D, F = k.fine_level(label, int(comp), known, c, eps, i0, i1, j0, j1)
        x, converged = k.pcg(D, F, RESIDUAL_TOLERANCE * float(np.abs(F).max()), MAX_ITERATIONS, OVERCORRECTION,
                             *STALL_CHECK)
        if not converged:  # (not seen on real frames) a sparse direct solve
            x = _sparse_solve(D, F)
        mine = label[i0:i1, j0:j1] == comp
        c[i0:i1, j0:j1][mine] = x[1:-1, 1:-1][mine]


def _sparse_solve(D: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The system of ``fine_level``'s (D, F) solved by SuperLU."""
    from scipy import sparse
    from scipy.sparse import linalg as splinalg

    cells = D != 0
    n = int(cells.sum())
    idx = np.full(D.shape, -1, np.int64)
    idx[cells] = np.arange(n)
    rows, cols = [np.arange(n)], [np.arange(n)]
    for a, b in ((np.s_[:, :-1], np.s_[:, 1:]), (np.s_[:-1], np.s_[1:])):  # east and south neighbours
        pair = cells[a] & cells[b]
        p, q = idx[a][pair], idx[b][pair]
        rows += [p, q]
        cols += [q, p]
    vals = np.concatenate([D[cells], -np.ones(sum(len(r) for r in rows[1:]))])
    A = sparse.csc_matrix((vals, (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    x = np.zeros_like(F)
    x[cells] = splinalg.spsolve(A, F[cells])
    return x
