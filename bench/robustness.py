"""Robustness to monocular depth error: the paper's mesh fusion against consensus fusion, side by side.

Both fusion methods (``fusion.method`` = 'mesh', the paper's first-come fusion, and 'consensus', ours) run
on the same scenes in one run: the five bench rooms (:data:`ROOMS`) x 2 seeds, at the depth-error levels
AbsRel 0, 1.1, 2.4, 3.6 and 4.5 % (the realistic synthetic depth profile at severity level / 4.5; its AbsRel
after the best per-frame affine fit is measured here too and printed beside the nominal level). Every other
setting is the package default (alignment included), so only the fusion differs. For each level and method it prints the
mean over scenes of F@5cm and F@10cm and Chamfer-L1 after the best scale about the first camera, the holes
of the fused surface (before Poisson) from 60 in-room views, the best scale's relative distance from the one
that undoes the first frame's scale error, and the fused face count; and writes a PNG plot of F@5cm against
AbsRel for both methods. Prints figures; asserts nothing.

    pip install -e ".[bench]"                 # matplotlib, for the plot
    python bench/robustness.py                # --fast settings, 2 worker processes
    python bench/robustness.py --full --jobs 1
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

#: the bench rooms (bench/ablation.py and the other benches share them): three box / L rooms and two that are
#: not boxes (a sloped attic ceiling; an angled wall and a round column)
ROOMS = ["a bedroom with a bed and a wardrobe", "a living room with a sofa, a table and a lamp",
         "an office with a desk, a chair and a bookshelf", "an attic bedroom with a bed and a wardrobe",
         "a trapezoid living room with a sofa, a table and a round column"]
LEVELS = [0.0, 0.011, 0.024, 0.036, 0.045]
METHODS = ["mesh", "consensus"]
REALISTIC_ABSREL = 0.045
PROFILE = "realistic"  # the synthetic depth model scaled to each level; an extra config may replace it


def run_one(job: tuple) -> dict:
    """One scene: (prompt, seed, AbsRel level, fusion method, full?, views, tmp folder[, extra config])."""
    prompt, seed, level, method, full, views, tmp, *rest = job
    extra = rest[0] if rest else {}
    import text2room
    from text2room.config import default_config, update
    from text2room.evaluate import (
        geometry_metrics,
        hole_ratio,
        load_mesh,
        random_views_inside,
        room_sampler,
        scale_mesh_about,
    )

    cfg = update(default_config(), {"output": {"save_frames": False, "transforms_views": 1},
                                    "fusion": {"method": method},
                                    "synthetic": {"profile": PROFILE, "severity": level / REALISTIC_ABSREL}})
    cfg = update(cfg, extra)
    out = Path(tmp) / f"{abs(hash((prompt, seed, level, method, json.dumps(extra, sort_keys=True))))}"
    t0 = time.perf_counter()
    text2room.generate(prompt, out, config=cfg, seed=seed, fast=not full, progress=False)
    wall = time.perf_counter() - t0
    run = json.loads((out / "run.json").read_text())
    gt = load_mesh(out / "ground_truth.ply")
    fused = load_mesh(out / "mesh_stage2.ply")
    g = geometry_metrics(fused, gt, n_points=60_000, thresholds=(0.05, 0.1), center=run["first_camera_center"],
                         seed=seed)
    room = run["room"]
    cams = random_views_inside(room_sampler(room),
                               n=views, intrinsics=text2room.Intrinsics.from_fov(55, 128, 128), seed=seed, avoid=gt)
    true_scale = 1.0 / run["first_frame_scale"]
    final = geometry_metrics(load_mesh(out / "mesh.ply"), gt, n_points=60_000, thresholds=(0.05, 0.1),
                             center=run["first_camera_center"], seed=seed)
    return {
        "final_F@5cm": final["fscore@0.05_scaled"], "final_F@10cm": final["fscore@0.1_scaled"],
        "per_frame_ms": run["per_frame_ms"], "depth_model": run["depth_model"],
        "prompt": prompt, "seed": seed, "level": level, "method": method, "wall_s": wall,
        "F@5cm": g["fscore@0.05_scaled"], "F@10cm": g["fscore@0.1_scaled"], "chamfer": g["chamfer_l1_scaled"],
        "holes": hole_ratio(scale_mesh_about(fused, run["first_camera_center"], g["scale"]), cams),
        "scale_error": abs(g["scale"] - true_scale) / true_scale, "faces": run["faces"]["stage2"],
    }


def measured_absrel(level: float) -> float:
    from text2room.config import SyntheticConfig
    from text2room.synthetic.calibration import measure_absrel

    cfg = SyntheticConfig(profile="realistic", severity=level / REALISTIC_ABSREL)
    return measure_absrel(cfg, views_per_room=4)["mean"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="default settings instead of --fast (slow)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--levels", type=float, nargs="+", default=LEVELS, help="AbsRel levels (fractions)")
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--plot", default="bench/robustness.png", help="PNG of F@5cm against AbsRel")
    ap.add_argument("--json", default=None, help="also write the per-run figures here")
    ap.add_argument("--profile", default="realistic", choices=["realistic", "completion"],
                    help="the synthetic depth model scaled to each level: 'completion' conditions on the known depth")
    ap.add_argument("--rooms", type=int, default=len(ROOMS), help="the first N bench rooms (default all)")
    args = ap.parse_args()
    t_start = time.perf_counter()
    rows = []
    rooms, extra = ROOMS[: args.rooms], {"synthetic": {"profile": args.profile}}
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.jobs) as pool:
        jobs = [(p, s, lv, m, args.full, args.views, tmp, extra) for lv in args.levels for p in rooms
                for s in args.seeds for m in METHODS]
        absrel = dict(zip(args.levels, pool.map(measured_absrel, args.levels), strict=True))
        for r in pool.map(run_one, jobs):
            rows.append(r)
            print(f"  AbsRel {r['level']:.3f} {r['prompt'][:26]:<26} seed {r['seed']} {r['method']:<9} "
                  f"F@5cm {r['F@5cm']:.3f} F@10cm {r['F@10cm']:.3f} holes {r['holes']:.4f}", flush=True)
    n = len(rooms) * len(args.seeds)
    print(f"\nRobustness to depth error, {args.profile} profile — {len(rooms)} rooms x {len(args.seeds)} seeds = "
          f"{n} scenes per cell, "
          f"{'default' if args.full else '--fast'} settings, mean over scenes; fused surface before Poisson; "
          f"geometry after the best scale about the first camera; {time.perf_counter() - t_start:.0f} s")
    cols = ["F@5cm", "F@10cm", "chamfer", "holes", "scale_error", "faces", "wall_s"]
    print(f"{'AbsRel':>7}{'measured':>9} {'fusion':<10}" + "".join(f"{c:>12}" for c in cols))
    table = {}
    for lv in args.levels:
        for m in METHODS:
            rs = [r for r in rows if r["level"] == lv and r["method"] == m]
            vals = {c: float(np.mean([r[c] for r in rs])) for c in cols}
            table[(lv, m)] = vals
            print(f"{100 * lv:>6.1f}%{100 * absrel[lv]:>8.2f}% {m:<10}" + "".join(
                f"{vals[c]:>12.0f}" if c == "faces" else f"{vals[c]:>12.4f}" for c in cols))
        d = table[(lv, "consensus")]["F@5cm"] - table[(lv, "mesh")]["F@5cm"]
        print(f"{'':>17}consensus - mesh: F@5cm {d:+.4f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "absrel": {str(k): v for k, v in absrel.items()}},
                                              indent=2))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot skipped: matplotlib is not installed (pip install -e '.[bench]')")
        return
    fig, ax = plt.subplots(figsize=(5.5, 3.8), dpi=120)
    for m, label in [("mesh", "paper: first-come mesh fusion"), ("consensus", "ours: consensus fusion")]:
        xs = [100 * absrel[lv] for lv in args.levels]
        ax.plot(xs, [table[(lv, m)]["F@5cm"] for lv in args.levels], "o-", label=label)
    ax.set_xlabel("depth AbsRel after the best per-frame affine fit (%)")
    ax.set_ylabel("F@5cm (fused, best scale)")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"{n} synthetic scenes, {'default' if args.full else '--fast'} settings")
    fig.tight_layout()
    Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.plot)
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
