"""The harmonic correction's solve (:func:`~text2room.method.depth.alignment.harmonic_correction`, :mod:`..._laplace`)
against the sparse direct solve it replaced (scipy's ``spsolve``, SuperLU with COLAMD, on the same system), on
the same inputs, alternating: per input its unknowns, both times (the median of ``--repeats``), and the
largest absolute difference; then the median and total over the inputs, and whether the new solve repeats
byte for byte. Prints figures; asserts nothing.

    python bench/harmonic_solve.py                      # generated masks at 512² (a few seconds)
    python bench/harmonic_solve.py --capture DIR        # record the inputs of a default 512² run's first
                                                        # --frames frames into DIR (about a minute) ...
    python bench/harmonic_solve.py --inputs DIR         # ... and time those
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np
from scipy import sparse
from scipy.sparse import linalg as splinalg

from text2room.method.depth import alignment


def spsolve_reference(residual, known, region, eps=1e-6):
    """The harmonic correction as it was solved before the multigrid solver: the system assembled with numpy
    and solved by ``spsolve``."""
    H, W = residual.shape
    c = np.zeros((H, W), np.float64)
    c[known] = residual[known]
    unknown = region & ~known
    n = int(unknown.sum())
    if n == 0:
        return c
    idx = -np.ones((H, W), np.int64)
    idx[unknown] = np.arange(n)
    rows, cols, vals = [], [], []
    diag = np.full(n, eps)
    rhs = np.zeros(n)
    ui, uj = np.nonzero(unknown)
    me = idx[ui, uj]
    for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        ni, nj = ui + di, uj + dj
        inside = (ni >= 0) & (ni < H) & (nj >= 0) & (nj < W)
        p, qi, qj = me[inside], ni[inside], nj[inside]
        diag[p] += 1.0
        q = idx[qi, qj]
        is_unknown = q >= 0
        rows.append(p[is_unknown])
        cols.append(q[is_unknown])
        vals.append(-np.ones(is_unknown.sum()))
        kn = known[qi, qj] & ~is_unknown
        np.add.at(rhs, p[kn], c[qi[kn], qj[kn]])
        other = ~is_unknown & ~kn
        np.subtract.at(diag, p[other], 1.0)
    A = sparse.csr_matrix(
        (np.concatenate(vals + [diag]), (np.concatenate(rows + [np.arange(n)]), np.concatenate(cols + [np.arange(n)]))),
        shape=(n, n),
    )
    c[unknown] = splinalg.spsolve(A.tocsc(), rhs)
    return c


def generated_inputs(size=512, seed=0):
    """(name, residual, known, region): masks shaped like a real run's new regions (one large region seen
    for the first time, a mid-size one, many small holes) with a known ring around each, smooth residuals."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:size, :size] / size
    smooth = 0.05 * np.sin(3 * xx + 1) * np.cos(2 * yy) + 0.02 * xx
    out = []

    def add(name, region):
        ring = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & ~region
        residual = smooth + 0.01 * rng.standard_normal((size, size))
        out.append((name, residual, ring, region))

    noise = cv2.GaussianBlur(rng.standard_normal((size, size)), (0, 0), size / 20)
    add("large region (about 75 %)", noise < np.quantile(noise, 0.75))
    disc = (yy - 0.5) ** 2 + (xx - 0.45) ** 2 < 0.2 ** 2
    add("mid-size disc at the border", disc | ((xx < 0.1) & (yy > 0.6)))
    fine = cv2.GaussianBlur(rng.standard_normal((size, size)), (0, 0), 1.5)
    add("many small holes", fine > np.quantile(fine, 0.9))
    add("holes and a large region", (fine > np.quantile(fine, 0.92)) | (noise < np.quantile(noise, 0.4)))
    return out


def saved_inputs(folder):
    for f in sorted(Path(folder).glob("*.npz")):
        d = np.load(f)
        yield f.name, d["residual"], d["known"], d["region"]


def capture(folder, frames):
    """Run the default 512² synthetic scene until ``frames`` harmonic corrections were made, saving each one's
    (residual, known, region) into ``folder``."""
    import text2room
    from text2room.config import default_config

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    original = alignment.harmonic_correction
    count = [0]

    class Enough(Exception):
        pass

    def recording(residual, known, region, eps=1e-6):
        np.savez_compressed(folder / f"frame{count[0]:03d}.npz", residual=residual, known=known, region=region)
        count[0] += 1
        if count[0] >= frames:
            raise Enough
        return original(residual, known, region, eps)

    alignment.harmonic_correction = recording
    try:
        text2room.generate("a cozy living room", None, config=default_config(), progress=False)
    except Enough:
        pass
    finally:
        alignment.harmonic_correction = original
    print(f"saved {count[0]} inputs into {folder}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--inputs", help="a folder of .npz files with residual, known, region")
    ap.add_argument("--capture", help="record a default run's inputs into this folder, then stop")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if args.capture:
        capture(args.capture, args.frames)
        return
    inputs = list(saved_inputs(args.inputs)) if args.inputs else generated_inputs()
    t = time.perf_counter()
    alignment.harmonic_correction(*inputs[0][1:])  # compile, or load from numba's cache
    print(f"first call (kernels compiled or loaded): {time.perf_counter() - t:.2f} s")
    rows = []
    repeatable = True
    for name, residual, known, region in inputs:
        old_t, new_t = [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            old = spsolve_reference(residual, known, region)
            old_t.append(time.perf_counter() - t)
            t = time.perf_counter()
            new = alignment.harmonic_correction(residual, known, region)
            new_t.append(time.perf_counter() - t)
        repeatable &= alignment.harmonic_correction(residual, known, region).tobytes() == new.tobytes()
        n = int((region & ~known).sum())
        rows.append((name, n, np.median(old_t), np.median(new_t), float(np.abs(new - old).max())))
        print(f"{name:>28}  {n:7d} unknowns  spsolve {rows[-1][2] * 1e3:8.1f} ms  new {rows[-1][3] * 1e3:7.1f} ms"
              f"  max |diff| {rows[-1][4]:.1e}")
    old_all = np.array([r[2] for r in rows])
    new_all = np.array([r[3] for r in rows])
    print(f"{len(rows)} inputs: median {np.median(old_all) * 1e3:.1f} ms -> {np.median(new_all) * 1e3:.1f} ms, "
          f"total {old_all.sum() * 1e3:.0f} ms -> {new_all.sum() * 1e3:.0f} ms "
          f"({old_all.sum() / new_all.sum():.1f}x); max |diff| {max(r[4] for r in rows):.1e} (1/m); "
          f"repeats byte for byte: {repeatable}")


if __name__ == "__main__":
    main()
