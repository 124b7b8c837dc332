"""The final surface's Poisson settings, side by side on several rooms and seeds: octree depth and the input
points (every fused vertex, as the paper's pipeline hands them over, or averaged per voxel of a few octree
cells and per normal orientation: ``postprocess.poisson_voxel_cells``), with the time of the whole
final-surface step and the quality of its result.

Generates each scene once (the 3 bench rooms of ``bench/robustness.py`` x seeds, package defaults: realistic
depth error, consensus fusion, completion; Poisson off, so only the fused mesh is kept) into ``--runs`` (kept
there, and reused by later calls), then runs :func:`text2room.method.surface.finalize_mesh` on every scene's
``mesh_stage2.ply`` with each variant and scores the result against the ground truth after the best scale
about the first camera centre: F@5cm, F@10cm, Chamfer-L1, and from 60 random in-room views (128²) the holes
and the colour's PSNR against the ground truth's render where both see a surface (what a coarser octree
costs in colour detail: the final mesh's colours are Poisson's, per vertex). Prints per
scene, and per variant the means, the median seconds and faces; the first variant is the reference for the
per-scene differences. Prints figures; asserts nothing.

    python bench/poisson_input.py --runs /tmp/t2r-scenes                     # default variants
    python bench/poisson_input.py --runs /tmp/t2r-scenes --variants 9:0 8:1.5 --resolution 256
    python bench/poisson_input.py --runs /tmp/t2r-scenes --fast --variants 8:0 7:0   # the --fast settings

A variant is ``DEPTH:VOXEL_CELLS`` (``postprocess.poisson_depth`` and ``postprocess.poisson_voxel_cells``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from robustness import ROOMS  # noqa: E402

RUNNER = r"""
import json, sys
import text2room
from text2room.config import default_config, update
a = json.loads(sys.argv[1])
cfg = update(default_config(), {"output": {"save_frames": False, "transforms_views": 1, "glb": False},
                                "postprocess": {"poisson": False}})
if a["resolution"]:
    cfg = update(cfg, {"camera": {"width": a["resolution"], "height": a["resolution"]}})
text2room.generate(a["prompt"], a["out"], config=cfg, seed=a["seed"], fast=a["fast"], progress=False)
"""
COLS = ["F@5", "F@10", "CD", "holes", "PSNR", "faces", "seconds"]


def generate(job: tuple) -> None:
    prompt, seed, resolution, fast, out = job
    if (Path(out) / "mesh_stage2.ply").exists() and (Path(out) / "run.json").exists():
        return
    args = json.dumps({"prompt": prompt, "seed": seed, "resolution": resolution, "fast": fast, "out": out})
    proc = subprocess.run([sys.executable, "-c", RUNNER, args], capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"bench/poisson_input.py: generating {out} failed:\n{proc.stderr[-3000:]}")


def finalize_and_score(job: tuple) -> dict:
    out, depth, voxel_cells, views = job
    import text2room
    from text2room.config import load_config
    from text2room.evaluate import (
        geometry_metrics,
        hole_ratio,
        load_mesh,
        psnr,
        random_views_inside,
        render_views,
        room_sampler,
        scale_mesh_about,
    )
    from text2room.method.surface import finalize_mesh

    out = Path(out)
    run = json.loads((out / "run.json").read_text())
    cfg = load_config(out / "config.json")
    post = dataclasses.replace(cfg.postprocess, poisson=True, poisson_depth=depth, poisson_voxel_cells=voxel_cells)
    fused = load_mesh(out / "mesh_stage2.ply")
    t0 = time.perf_counter()
    final = finalize_mesh(fused, post, cfg.seed)
    seconds = time.perf_counter() - t0
    gt = load_mesh(out / "ground_truth.ply")
    room, center, seed = run["room"], run["first_camera_center"], run["seed"]
    cams = random_views_inside(room_sampler(room),
                               n=views, intrinsics=text2room.Intrinsics.from_fov(55, 128, 128), seed=seed, avoid=gt)
    g = geometry_metrics(final, gt, n_points=100_000, thresholds=(0.05, 0.1), center=center, seed=seed)
    seen = render_views(scale_mesh_about(final, center, g["scale"]), cams)
    truth = render_views(gt, cams)
    both = np.concatenate([~a.mask & ~b.mask for a, b in zip(seen, truth, strict=True)])  # views stacked as rows
    colour = psnr(np.concatenate([a.rgb for a in seen]), np.concatenate([b.rgb for b in truth]), mask=both)
    return {"F@5": g["fscore@0.05_scaled"], "F@10": g["fscore@0.1_scaled"], "CD": g["chamfer_l1_scaled"],
            "holes": hole_ratio(None, cams, renders=seen), "PSNR": colour, "faces": final.n_faces,
            "seconds": seconds}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", required=True, help="folder for the generated scenes (reused when already there)")
    ap.add_argument("--variants", nargs="+", default=["9:0", "8:0", "8:1", "8:2", "9:2"],
                    help="DEPTH:VOXEL_CELLS; the first is the reference")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--resolution", type=int, default=None, help="frame size instead of the default 512")
    ap.add_argument("--fast", action="store_true", help="scenes made with --fast (128², 4 frames per trajectory)")
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--jobs", type=int, default=2, help="processes at once")
    args = ap.parse_args()
    variants = []
    for v in args.variants:
        try:
            d, c = v.split(":")
            variants.append((int(d), float(c)))
        except ValueError:
            sys.exit(f"bench/poisson_input.py: variant {v!r} is not DEPTH:VOXEL_CELLS, e.g. 8:1.5")
    scenes = [(p, s) for p in ROOMS for s in args.seeds]
    tag = ("-r" + str(args.resolution) if args.resolution else "") + ("-fast" if args.fast else "")
    folders = [str(Path(args.runs) / f"{ROOMS.index(p)}-s{s}{tag}") for p, s in scenes]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        list(pool.map(generate, [(p, s, args.resolution, args.fast, f)
                                 for (p, s), f in zip(scenes, folders, strict=True)]))
        print(f"{len(scenes)} scenes ready in {time.perf_counter() - t0:.0f} s ({args.runs})", flush=True)
        jobs = [(f, d, c, args.views) for d, c in variants for f in folders]
        results = list(pool.map(finalize_and_score, jobs))
    rows = {v: results[k * len(folders):(k + 1) * len(folders)] for k, v in enumerate(variants)}
    name = {v: f"depth {v[0]}, voxel {v[1]:g}" for v in variants}
    print(f"final surface (clean + Poisson + repair) per variant; {args.jobs} at once, so times are comparable "
          "within this run only; geometry after the best scale")
    print(f"{'scene':<30}{'variant':<20}" + "".join(f"{c:>10}" for c in COLS))
    for i, (p, s) in enumerate(scenes):
        for v in variants:
            r = rows[v][i]
            print(f"{p[:24] + ' s' + str(s):<30}{name[v]:<20}" + "".join(
                f"{r[c]:>10.0f}" if c == "faces" else f"{r[c]:>10.1f}" if c == "seconds" else f"{r[c]:>10.4f}"
                for c in COLS))
    print(f"{'variant':<20}{'F@5':>10}{'F@10':>10}{'CD':>10}{'holes':>10}{'PSNR':>10}{'faces':>12}{'median s':>10}")
    for v in variants:
        r = rows[v]
        print(f"{name[v]:<20}" + "".join(f"{np.mean([x[c] for x in r]):>10.4f}"
                                         for c in ("F@5", "F@10", "CD", "holes", "PSNR"))
              + f"{np.median([x['faces'] for x in r]):>12.0f}{np.median([x['seconds'] for x in r]):>10.1f}")
    ref = variants[0]
    for v in variants[1:]:
        for c in ("F@5", "F@10"):
            d = [b[c] - a[c] for a, b in zip(rows[ref], rows[v], strict=True)]
            print(f"{name[v]} - {name[ref]}, {c} per scene: {' '.join(f'{x:+.4f}' for x in d)}; mean {np.mean(d):+.4f}")
        ratio = [b["seconds"] / a["seconds"] for a, b in zip(rows[ref], rows[v], strict=True)]
        print(f"{name[v]} / {name[ref]}, seconds: median ratio {np.median(ratio):.2f}")


if __name__ == "__main__":
    main()
