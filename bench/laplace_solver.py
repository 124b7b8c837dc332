"""The harmonic correction's solve: the hand-written multigrid PCG (:mod:`text2room.method.depth._laplace`, what
:func:`...alignment.harmonic_correction` runs) against algebraic multigrid from a library, on the same
systems ``(L + eps I) c = b`` over a frame's unknown region pixels (the frames of a default 512² run, or
generated masks shaped like them).

Solvers, each timed as a frame pays for it (building the system, the solver's set-up and the solve):

* ``hand-written``: ``alignment.harmonic_correction`` (4-connected components; small ones by banded Cholesky,
  large ones by CG with a geometric 2x2-aggregation V-cycle; stops at ``max|r| <= 1e-13 max|b|``);
* ``pyamg SA+CG``: ``pyamg.smoothed_aggregation_solver`` on the assembled matrix, pyamg's own CG with its
  V-cycle (``tol``: ``||r||_2 <= tol ||b||_2``);
* ``pyamg RS+CG``: the same with classical Ruge-Stüben AMG;
* ``scipy CG+SA``: ``scipy.sparse.linalg.cg`` preconditioned by the smoothed-aggregation V-cycle;
* ``spsolve``: SuperLU on the assembled matrix, the exact answer the others are measured against;
* ``assembly only``: building the matrix with numpy (:func:`assemble`), which each library solver pays first.

Per input: the unknowns, each solver's median time over ``--repeats`` (run alternately), its largest absolute
difference from ``spsolve`` and its max-norm residual relative to ``max|b|``; then the median and the total
over the inputs. Prints figures; asserts nothing. Needs ``pip install pyamg``. The figures of the first 30
frames of a default run, and the decision they support (keep the hand-written solver), are in
:mod:`text2room.method.depth._laplace`'s docstring.

    python bench/laplace_solver.py                          # generated 512² masks (a few seconds)
    python bench/harmonic_solve.py --capture DIR --frames 30  # record a default 512² run's inputs ...
    python bench/laplace_solver.py --inputs DIR             # ... and time those
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg

from text2room.method.depth import alignment

sys.path.insert(0, str(Path(__file__).parent))
from harmonic_solve import generated_inputs, saved_inputs  # noqa: E402  (the same inputs as its bench)

EPS = 1e-6
"""``harmonic_correction``'s default ``eps``."""


def assemble(residual, known, region, eps=EPS):
    """The system of :func:`text2room.method.depth.alignment.harmonic_correction` over the unknown pixels ``region &
    ~known``, in row-major order: (A (n, n) CSR, b (n,), unknown (H, W) bool, c (H, W) with the residual at the
    known pixels and 0 elsewhere)."""
    H, W = residual.shape
    c = np.zeros((H, W), np.float64)
    c[known] = residual[known]
    unknown = region & ~known
    n = int(unknown.sum())
    idx = np.full((H, W), -1, np.int64)
    idx[unknown] = np.arange(n)
    diag = np.full(n, eps)
    b = np.zeros(n)
    ui, uj = np.nonzero(unknown)
    rows, cols = [], []
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        ni, nj = ui + di, uj + dj
        inside = (ni >= 0) & (ni < H) & (nj >= 0) & (nj < W)
        p, qi, qj = idx[ui[inside], uj[inside]], ni[inside], nj[inside]
        q = idx[qi, qj]
        coupled = q >= 0  # an unknown neighbour: -1 off the diagonal
        rows.append(p[coupled])
        cols.append(q[coupled])
        kn = known[qi, qj]  # a known neighbour: its value on the right-hand side
        np.add.at(diag, p[coupled | kn], 1.0)
        np.add.at(b, p[kn], c[qi[kn], qj[kn]])
    r, q = np.concatenate(rows), np.concatenate(cols)
    A = sparse.csr_matrix((np.concatenate([-np.ones(len(r)), diag]),
                           (np.concatenate([r, np.arange(n)]), np.concatenate([q, np.arange(n)]))), shape=(n, n))
    return A, b, unknown, c


def _filled(c, unknown, x):
    out = c.copy()
    out[unknown] = x
    return out


def solve_pyamg(residual, known, region, method, tol, accel="cg"):
    import pyamg

    A, b, unknown, c = assemble(residual, known, region)
    if len(b) == 0:
        return c
    build = pyamg.smoothed_aggregation_solver if method == "sa" else pyamg.ruge_stuben_solver
    ml = build(A)
    return _filled(c, unknown, ml.solve(b, tol=tol, accel=accel, maxiter=200))


def solve_scipy_cg(residual, known, region, tol):
    import pyamg

    A, b, unknown, c = assemble(residual, known, region)
    if len(b) == 0:
        return c
    M = pyamg.smoothed_aggregation_solver(A).aspreconditioner(cycle="V")
    x, info = splinalg.cg(A, b, rtol=tol, atol=0.0, maxiter=200, M=M)
    return _filled(c, unknown, x)


def solve_spsolve(residual, known, region):
    A, b, unknown, c = assemble(residual, known, region)
    return c if len(b) == 0 else _filled(c, unknown, splinalg.spsolve(A.tocsc(), b))


def residual_ratio(sol, residual, known, region):
    """max|b - A x| / max|b| of a solution (the hand-written solver's stopping measure)."""
    A, b, unknown, _ = assemble(residual, known, region)
    return float(np.abs(b - A @ sol[unknown]).max() / max(np.abs(b).max(), 1e-300)) if len(b) else 0.0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--inputs", help="a folder of .npz files with residual, known, region "
                                     "(bench/harmonic_solve.py --capture)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--tol", type=float, default=1e-12, help="pyamg's and scipy's relative 2-norm tolerance")
    args = ap.parse_args()
    try:
        import pyamg  # noqa: F401
    except ImportError:
        sys.exit("bench/laplace_solver.py: needs pyamg: pip install pyamg")
    inputs = list(saved_inputs(args.inputs)) if args.inputs else generated_inputs()
    solvers = {
        "hand-written": lambda r, k, g: alignment.harmonic_correction(r, k, g),
        "pyamg SA+CG": lambda r, k, g: solve_pyamg(r, k, g, "sa", args.tol),
        "pyamg RS+CG": lambda r, k, g: solve_pyamg(r, k, g, "rs", args.tol),
        "scipy CG+SA": lambda r, k, g: solve_scipy_cg(r, k, g, args.tol),
        "spsolve": solve_spsolve,
        "assembly only": lambda r, k, g: assemble(r, k, g)[3],  # what any library solver pays before it starts
    }
    for solve in solvers.values():  # compile the kernels (or load numba's cache), import pyamg
        solve(*inputs[0][1:])
    times = {name: [] for name in solvers}
    diffs = {name: [] for name in solvers}
    ratios = {name: [] for name in solvers}
    print(f"{len(inputs)} inputs, median of {args.repeats} repeats; tol {args.tol:g} for pyamg and scipy")
    for name, residual, known, region in inputs:
        t = {s: [] for s in solvers}
        out = {}
        for _ in range(args.repeats):
            for s, solve in solvers.items():
                t0 = time.perf_counter()
                out[s] = solve(residual, known, region)
                t[s].append(time.perf_counter() - t0)
        n = int((region & ~known).sum())
        cells = []
        for s in solvers:
            times[s].append(float(np.median(t[s])))
            solution = s != "assembly only"
            diffs[s].append(float(np.abs(out[s] - out["spsolve"]).max()) if solution else np.nan)
            ratios[s].append(residual_ratio(out[s], residual, known, region) if solution else np.nan)
            cells.append(f"{s} {times[s][-1] * 1e3:.1f} ms" + (f" ({diffs[s][-1]:.0e})" if s != "spsolve" and solution
                                                                 else ""))
        print(f"{name:>28} {n:7d} unknowns: " + ", ".join(cells))
    print("over the inputs: median and total time, largest |difference| from spsolve, largest residual "
          "max|b - Ax| / max|b|")
    for s in solvers:
        a = np.array(times[s])
        print(f"  {s:>13}: median {np.median(a) * 1e3:8.1f} ms, total {a.sum() * 1e3:8.0f} ms "
              f"({a.sum() / np.sum(times['hand-written']):5.2f}x the hand-written), max |diff| {np.max(diffs[s]):.1e}, "
              f"residual {np.max(ratios[s]):.1e}")


if __name__ == "__main__":
    main()
