"""The paper's ablations (Table 1) and our alignment against the paper's, on synthetic rooms with ground truth.

'Ours' is the paper's method (least-squares alignment, first-come mesh fusion); the ablations edit it;
'harmonic' adds our correction field, 'harmonic + shift prior' also the ridge prior on the disparity shift,
'consensus fusion' also our fusion (the package default). ``--profile mild|realistic`` picks the synthetic
depth error (default realistic).

For each room x seed it runs the full method, 'w/o alignment' (depth used as predicted), 'w/o stretch
removal' (no edge / grazing-angle filter) and the 'harmonic' alignment; 'w/o completion' is the full run's
stage-1 mesh through the same postprocess (stage 1 is identical, completion runs after it). Geometry is
measured against the ground truth after the best single scale about the first camera centre (the first
frame fixes the scale); holes are measured on the fused mesh before Poisson (Poisson closes everything).
Prints two tables; asserts nothing.

    python bench/ablation.py                 # --fast settings (128 px, 4 frames per trajectory)
    python bench/ablation.py --full          # the default settings (slow)
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import text2room
from text2room.config import default_config, fast_config, update
from text2room.evaluate import (
    geometry_metrics,
    hole_ratio,
    load_mesh,
    random_views_inside,
    room_sampler,
    scale_mesh_about,
    stretched_face_ratio,
)
from text2room.exports.formats import write_ply
from text2room.method.surface import finalize_mesh

sys.path.insert(0, str(Path(__file__).parent))
from robustness import ROOMS  # noqa: E402  (the bench rooms, one list)

# the paper's alignment and fusion; the ablations edit it
PAPER = {"alignment": {"method": "least_squares", "shift_prior": 0.0}, "fusion": {"method": "mesh"}}
VARIANTS = {
    "Ours w/o alignment": {"alignment": {"method": "none"}, "fusion": {"method": "mesh"}},
    "Ours w/o stretch removal": {**PAPER, "fusion": {"stretch_removal": False, "method": "mesh"}},
    "Ours (harmonic alignment)": {"alignment": {"method": "harmonic", "shift_prior": 0.0},
                                  "fusion": {"method": "mesh"}},
    "Ours (harmonic + shift prior)": {"alignment": {"method": "harmonic"}, "fusion": {"method": "mesh"}},
    "Ours (consensus fusion)": {},  # the package default: harmonic + shift prior, consensus fusion
    "Ours": PAPER,
}


def measure(mesh_path: Path, fused_path: Path, run: dict, gt, n_views: int, seed: int) -> dict:
    pred = load_mesh(mesh_path)
    fused = load_mesh(fused_path)
    g = geometry_metrics(pred, gt, n_points=60_000, center=run["first_camera_center"], seed=seed)
    room = run["room"]
    sampler = room_sampler(room)
    views = random_views_inside(sampler, n=n_views, intrinsics=text2room.Intrinsics.from_fov(55, 128, 128), seed=seed,
                                avoid=gt)
    return {
        "F@5cm": g["fscore@0.05_scaled"], "chamfer": g["chamfer_l1_scaled"], "acc": g["accuracy_scaled"],
        "comp": g["completeness_scaled"], "F@5cm_raw": g["fscore@0.05"],
        "holes_fused": hole_ratio(scale_mesh_about(fused, run["first_camera_center"], g["scale"]), views),
        "stretched": stretched_face_ratio(fused), "seam": run.get("seam_error_median") or float("nan"),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="default settings instead of --fast")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--json", default=None, help="also write the per-run figures here")
    ap.add_argument("--profile", default="realistic", choices=["realistic", "mild", "completion"],
                    help="synthetic depth profile (default realistic; completion: conditioned on the known depth)")
    args = ap.parse_args()
    base = update(default_config(), {"output": {"save_frames": False, "transforms_views": 1},
                                     "synthetic": {"profile": args.profile}})
    rows: dict[str, list[dict]] = {k: [] for k in ["Ours w/o alignment", "Ours w/o stretch removal",
                                                   "Ours w/o completion", *VARIANTS]}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for prompt in ROOMS:
            for seed in args.seeds:
                for name, ov in VARIANTS.items():
                    out = Path(tmp) / f"{abs(hash((prompt, seed, name)))}"
                    cfg = update(base, ov)
                    text2room.generate(prompt, out, config=cfg, seed=seed, fast=not args.full, progress=False)
                    run = json.loads((out / "run.json").read_text())
                    gt = load_mesh(out / "ground_truth.ply")
                    rows[name].append(measure(out / "mesh.ply", out / "mesh_stage2.ply", run, gt, args.views, seed))
                    if name == "Ours":  # w/o completion: the same stage 1 through the same postprocess
                        c = cfg if args.full else fast_config(cfg)
                        final = finalize_mesh(load_mesh(out / "mesh_stage1.ply"), c.postprocess, seed)
                        write_ply(final, out / "mesh_no_completion.ply")
                        rows["Ours w/o completion"].append(
                            measure(out / "mesh_no_completion.ply", out / "mesh_stage1.ply", run, gt, args.views, seed))
                    print(f"  {prompt[:28]:<28} seed {seed} {name:<26} F@5cm {rows[name][-1]['F@5cm']:.3f}", flush=True)
    n = len(ROOMS) * len(args.seeds)
    print(f"\nAblation (paper Table 1 layout), {args.profile} depth profile — {len(ROOMS)} synthetic rooms x "
          f"{len(args.seeds)} seeds = {n} scenes, "
          f"{'default' if args.full else '--fast'} settings, mean over scenes; geometry after the best scale about "
          f"the first camera; holes of the fused mesh before Poisson from {args.views} novel views; "
          f"{time.perf_counter() - t_start:.0f} s")
    cols = ["F@5cm", "chamfer", "acc", "comp", "holes_fused", "stretched", "F@5cm_raw"]
    print(f"{'Method':<28}" + "".join(f"{c:>13}" for c in cols))
    for name in ["Ours w/o alignment", "Ours w/o stretch removal", "Ours w/o completion", "Ours"]:
        vals = {c: np.mean([r[c] for r in rows[name]]) for c in cols}
        print(f"{name:<28}" + "".join(f"{vals[c]:>13.4f}" for c in cols))
    print("\nAlignment: the paper's least squares vs. ours, harmonic correction and shift prior "
          "(same scenes, same run)")
    print(f"{'alignment':<28}{'seam error':>13}{'F@5cm':>13}{'chamfer':>13}")
    for name, label in [("Ours", "least squares (paper)"), ("Ours (harmonic alignment)", "+ harmonic"),
                        ("Ours (harmonic + shift prior)", "+ harmonic + shift prior"),
                        ("Ours (consensus fusion)", "+ consensus fusion (default)")]:
        rs = rows[name]
        print(f"{label:<28}{np.nanmean([r['seam'] for r in rs]):>13.4f}{np.mean([r['F@5cm'] for r in rs]):>13.4f}"
              f"{np.mean([r['chamfer'] for r in rs]):>13.4f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
