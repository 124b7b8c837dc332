"""Why a crumpled surface can score a higher F-score than a smooth one: a wall fused a few centimetres off its true
plane, once smooth and once with the per-pixel jitter of the realistic profile's noise, against the true plane.

A 2 m x 2 m wall at 3 m, triangulated at a 512² frame's pixel spacing there (6 mm), offset by ``d`` along its
normal, smooth or jittered by 0.74 % of the depth (2.2 cm) per vertex; ``text2room.evaluate.geometry_metrics``
(exact point-to-triangle distances, area samples) against the true wall. The jittered sheet's area is several
times the wall's; its nearest triangle to a true point is one of many that dip towards it, so completeness (and
precision, when ``d`` is near the threshold) rises with the jitter although the sheet's mean is as far off.
Prints precision, recall and F at 5 and 10 cm, and the RMS distance of each sheet to the true plane. Asserts
nothing.

    python bench/fuzz_fscore.py
"""

from __future__ import annotations

import numpy as np


def sheet(offset: float, jitter: float, seed: int = 0, side: float = 2.0, step: float = 0.006):
    """The wall z = 3 + offset over [-side/2, side/2]², vertices ``step`` apart, each moved along z by a Gaussian of
    ``jitter`` m; and the same grid's faces."""
    n = int(round(side / step)) + 1
    x, y = np.meshgrid(np.linspace(-side / 2, side / 2, n), np.linspace(-side / 2, side / 2, n), indexing="ij")
    z = 3.0 + offset + jitter * np.random.default_rng(seed).standard_normal(x.shape)
    V = np.stack([x, y, z], -1).reshape(-1, 3).astype(np.float32)
    idx = np.arange(n * n).reshape(n, n)
    q = np.c_[idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()]
    return V, np.concatenate([q[:, [0, 1, 2]], q[:, [1, 3, 2]]]).astype(np.int32)


def main():
    from text2room.evaluate import geometry_metrics
    from text2room.mesh import Mesh

    def mesh(V, F):
        return Mesh(V, np.full((len(V), 3), 0.5, np.float32), F)

    truth = mesh(*sheet(0.0, 0.0, step=0.02))
    print(f"{'offset':>7} {'sheet':>9} {'area':>6} {'RMS cm':>7} {'P@5':>6} {'R@5':>6} {'F@5':>6} "
          f"{'P@10':>6} {'R@10':>6} {'F@10':>6}")
    for d in (0.0, 0.03, 0.05, 0.08, 0.11):
        for name, jitter in (("smooth", 0.0), ("jittered", 0.0074 * 3.0)):
            V, F = sheet(d, jitter)
            m = mesh(V, F)
            g = geometry_metrics(m, truth, n_points=100_000, thresholds=(0.05, 0.10), seed=1)
            area = float(np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()) / 2
            rms = float(np.sqrt(np.mean((V[:, 2] - 3.0) ** 2)))
            print(f"{100 * d:>5.0f}cm {name:>9} {area / 4.0:>5.2f}x {100 * rms:>7.1f} "
                  + " ".join(f"{g[k]:>6.3f}" for k in ("precision@0.05", "recall@0.05", "fscore@0.05",
                                                       "precision@0.1", "recall@0.1", "fscore@0.1")))
    print("area: the sheet's over the wall's; RMS: of the sheet's vertices to the true plane")


if __name__ == "__main__":
    main()
