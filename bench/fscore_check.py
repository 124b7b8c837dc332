"""An independent F-score check of a run folder against `text2room eval`'s geometry metrics (issue 25: two measures
of one thing disagreed). The independent side uses only trimesh and scipy: area-uniform samples on each mesh
(trimesh.sample.sample_surface, ``--points`` each), nearest-sample distances (scipy cKDTree, point to point), the
scale about the first camera chosen on a grid of 0.80-1.25 by the best F@5cm; ours is
``text2room.evaluate.geometry_metrics`` (exact point-to-triangle distances, the scale that minimises Chamfer-L1).
Prints both for the fused surface (mesh_stage2.ply) and the final mesh, with the area ratio; ``--pred-points``
also prints the independent F at our scale with more samples on the result: nearest-sample distances grow with
the samples' spacing, which a crumpled result of several times the true area widens. Asserts nothing.

    python bench/fscore_check.py outputs/room [--points 200000] [--pred-points 200000 1000000 3000000]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree


def independent(pred: trimesh.Trimesh, gt: trimesh.Trimesh, center, n: int, seed: int = 0,
                scales=None, n_pred: int | None = None) -> dict:
    p, _ = trimesh.sample.sample_surface(pred, n if n_pred is None else n_pred, seed=seed)
    g, _ = trimesh.sample.sample_surface(gt, n, seed=seed + 1)
    tree_g = cKDTree(g)
    best = None
    for s in np.linspace(0.80, 1.25, 46) if scales is None else scales:
        ps = center + s * (p - center)
        acc, _ = tree_g.query(ps, workers=2)
        comp, _ = cKDTree(ps).query(g, workers=2)
        out = {"scale": float(s)}
        for t in (0.05, 0.10):
            prec, rec = float((acc < t).mean()), float((comp < t).mean())
            out[f"F@{int(t * 100)}cm"] = 2 * prec * rec / max(prec + rec, 1e-12)
        if best is None or out["F@5cm"] > best["F@5cm"]:
            best = out
    return best


def main():
    from text2room.evaluate import geometry_metrics, load_mesh

    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("--points", type=int, default=200_000)
    ap.add_argument("--pred-points", type=int, nargs="+", default=[],
                    help="also the independent F at our scale with this many samples on the result")
    args = ap.parse_args()
    run_dir = Path(args.run)
    run = json.loads((run_dir / "run.json").read_text())
    center = np.asarray(run["first_camera_center"], np.float64)
    gt_t = trimesh.load(run_dir / "ground_truth.ply", process=False)
    for name in ("mesh_stage2.ply", "mesh.ply"):
        pred_t = trimesh.load(run_dir / name, process=False)
        ind = independent(pred_t, gt_t, center, args.points)
        ours = geometry_metrics(load_mesh(run_dir / name), load_mesh(run_dir / "ground_truth.ply"),
                                n_points=args.points, thresholds=(0.05, 0.1), center=center)
        print(f"{name:<16} area ratio {pred_t.area / gt_t.area:.2f}  independent: F@5cm {ind['F@5cm']:.3f} "
              f"F@10cm {ind['F@10cm']:.3f} (scale {ind['scale']:.3f})  ours: F@5cm {ours['fscore@0.05_scaled']:.3f} "
              f"F@10cm {ours['fscore@0.1_scaled']:.3f} (scale {ours['scale']:.3f})", flush=True)
        for n_pred in args.pred_points:
            at = independent(pred_t, gt_t, center, args.points, scales=[ours["scale"]], n_pred=n_pred)
            print(f"{'':<16} independent at our scale, {n_pred} result samples: F@5cm {at['F@5cm']:.3f} "
                  f"F@10cm {at['F@10cm']:.3f}", flush=True)


if __name__ == "__main__":
    main()
