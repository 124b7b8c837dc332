"""Quality of one synthetic run against its ground truth, with and without the completion stage.

Runs the default (not --fast) bedroom preset, or measures an existing run folder, and prints for the final
mesh, the fused mesh before Poisson, and the same pipeline without completion (its stage-1 mesh through the
same postprocess): the hole ratio from 60 random poses inside the ground-truth room (the mesh brought to the
ground truth's scale about the first camera centre first), and the fraction of the
ground-truth surface within 5 cm of the mesh (recall@5cm), raw and after the best single scale about the
first camera centre, with F-score at 5 and 10 cm and Chamfer. Prints figures; asserts nothing.

    python bench/quality.py                      # runs the default bedroom preset (slow: ~15-25 min on 2 cores)
    python bench/quality.py --run outputs/room   # measures a run folder written by `text2room generate`
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import text2room
from text2room.config import load_config
from text2room.evaluate import (
    geometry_metrics,
    hole_ratio,
    load_mesh,
    random_views_inside,
    room_sampler,
    scale_mesh_about,
)
from text2room.exports.formats import write_ply
from text2room.method.surface import finalize_mesh


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", default=None, help="an existing run folder (default: run the bedroom preset now)")
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--resolution", type=int, default=256, help="novel-view render size for the hole ratio")
    args = ap.parse_args()
    tmp = None
    if args.run is None:
        tmp = tempfile.TemporaryDirectory()
        out = Path(tmp.name)
        t0 = time.perf_counter()
        cfg = text2room.default_config()
        text2room.generate(args.prompt, out, config=cfg, trajectory="bedroom", progress=True)
        print(f"generated in {time.perf_counter() - t0:.0f} s")
    else:
        out = Path(args.run)
    run = json.loads((out / "run.json").read_text())
    cfg = load_config(out / "config.json")
    gt = load_mesh(out / "ground_truth.ply")
    room = run["room"]
    views = random_views_inside(room_sampler(room),
                                n=args.views,
                                intrinsics=text2room.Intrinsics.from_fov(55, args.resolution, args.resolution),
                                seed=0, avoid=gt)
    no_completion = finalize_mesh(load_mesh(out / "mesh_stage1.ply"), cfg.postprocess, cfg.seed)
    write_ply(no_completion, out / "mesh_no_completion.ply")
    rows = [("final mesh (Poisson)", out / "mesh.ply"), ("fused, before Poisson", out / "mesh_stage2.ply"),
            ("w/o completion: final", out / "mesh_no_completion.ply"),
            ("w/o completion: fused", out / "mesh_stage1.ply")]
    print(f"run: {out}  frames {run['frames']} (completion {run['completion_frames']}), faces {run['faces']}, "
          f"resolution {run.get('resolution')}, time {run['timings_s']['total']:.0f} s")
    print(f"{'mesh':<24}{'holes':>8}{'recall@5cm':>12}{'raw':>8}{'F@5cm':>8}{'F@10cm':>8}{'chamfer':>9}{'scale':>7}")
    for name, path in rows:
        m = load_mesh(path)
        g = geometry_metrics(m, gt, n_points=200_000, thresholds=(0.05, 0.1), center=run["first_camera_center"])
        # the views live in the ground truth's frame: bring the mesh there (the first frame fixed its scale)
        holes = hole_ratio(scale_mesh_about(m, run["first_camera_center"], g["scale"]), views)
        print(f"{name:<24}{holes:>8.4f}{g['recall@0.05_scaled']:>12.4f}{g['recall@0.05']:>8.4f}"
              f"{g['fscore@0.05_scaled']:>8.4f}{g['fscore@0.1_scaled']:>8.4f}{g['chamfer_l1_scaled']:>9.4f}{g['scale']:>7.3f}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
