"""Per-stage timings of a synthetic run: median ms per frame of render, alignment, fusion (and the rest),
plus the completion-stage time; then, on the run's fused mesh and for its own poses, the ray-casting scene
build + render of the whole mesh against the frustum-culled one the pipeline uses (medians and ratio, same
run). Prints figures; asserts nothing.

    python bench/bench_pipeline.py                      # default run (512x512, bedroom preset)
    python bench/bench_pipeline.py --fast               # quick look
    python bench/bench_pipeline.py --max-trajectories 6 # a shorter default-resolution run
    python bench/bench_pipeline.py --structure          # with the structure stage: its cost on its own line
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time

import numpy as np

import text2room
from text2room.camera import Intrinsics, View
from text2room.config import default_config
from text2room.evaluate import load_mesh
from text2room.method.render import MeshRenderer, frustum_faces
from text2room.run.pipeline import frustum_margin


def scene_build_comparison(mesh, views, margin: float) -> tuple[list, list, float]:
    """(full ms, culled ms, mean kept fraction): scene build + one render per view, whole mesh vs culled."""
    full, culled, kept = [], [], []
    for view in views:
        t0 = time.perf_counter()
        MeshRenderer(mesh).render(view)
        full.append(1000 * (time.perf_counter() - t0))
        t0 = time.perf_counter()
        keep = frustum_faces(mesh, view, margin)
        MeshRenderer(mesh, keep).render(view)
        culled.append(1000 * (time.perf_counter() - t0))
        kept.append(keep.mean())
    return full, culled, float(np.mean(kept))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--trajectory", default="bedroom")
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--max-trajectories", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--structure", action="store_true", help="with the structure stage (structure.enabled)")
    args = ap.parse_args()
    cfg = default_config()
    if args.structure:
        cfg = dataclasses.replace(cfg, structure=dataclasses.replace(cfg.structure, enabled=True))
    cfg = dataclasses.replace(cfg, output=dataclasses.replace(cfg.output, save_frames=False, transforms_views=4),
                              trajectory=dataclasses.replace(cfg.trajectory, max_trajectories=args.max_trajectories))
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        res = text2room.generate(args.prompt, out, config=cfg, trajectory=args.trajectory, seed=args.seed,
                                 fast=args.fast, progress=False)
        wall = time.perf_counter() - t0
        import json

        run = json.load(open(f"{out}/run.json"))
        mesh = load_mesh(f"{out}/mesh_stage2.ply")
        poses = json.load(open(f"{out}/poses.json"))
        views = [View(Intrinsics(**p["intrinsics"]), np.array(p["world_to_camera"])) for p in poses]
        views = views[:: max(1, len(views) // 20)][:20]
        full, culled, kept = scene_build_comparison(mesh, views, frustum_margin(cfg.fusion))
    print(f"text2room pipeline benchmark — prompt {args.prompt!r}, trajectory {args.trajectory}, "
          f"{'fast' if args.fast else 'default'} settings, {run['resolution'][0]}x{run['resolution'][1]} px, "
          f"{res.n_frames} frames")
    print(f"{'stage':<22}{'median ms/frame':>16}")
    for k, v in run["per_frame_ms"].items():
        print(f"{k:<22}{v:>16.1f}")
    if "structure" in run:  # the stage's cost: its work on each frame, and the mesh correction spread over them
        pf = run["per_frame_ms"]
        each, spread = pf.get("structure_per_frame", 0.0), run["structure"]["mesh_correction_ms_per_frame"]
        base = pf["non_model"] - each  # (the median frame's non-model time without the stage's own work)
        print(f"structure stage       {each:.1f} ms per frame (median; filter, pinning) + mesh correction "
              f"{sum(run['structure']['seconds']):.1f} s in {len(run['structure']['seconds'])} calls = "
              f"{spread:.1f} ms per frame: {100 * (each + spread) / base:+.0f} % of the rest of the non-model "
              f"time ({base:.0f} ms)")
    t = run["timings_s"]
    print(f"completion stage      {t['stage2_completion']:.1f} s ({run['completion_frames']} poses)")
    print(f"stage 1 (trajectories) {t['stage1_generation']:.1f} s, postprocess {t['postprocess']:.1f} s, "
          f"wall {wall:.1f} s")
    faces = run["faces"]
    print(f"faces: stage1 {faces['stage1']:,}, stage2 {faces['stage2']:,}, final {faces['final']:,}")
    f, c = float(np.median(full)), float(np.median(culled))
    print(f"scene build + render on the fused mesh ({mesh.n_faces:,} faces, {len(views)} of the run's poses): "
          f"whole mesh {f:.0f} ms, frustum-culled {c:.0f} ms (median; {f / c:.1f}x; {100 * kept:.0f} % of faces kept)")


if __name__ == "__main__":
    main()
