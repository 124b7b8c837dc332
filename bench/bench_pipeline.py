"""Per-stage timings of a synthetic run: median ms per frame of render, alignment, fusion (and the rest),
plus the completion-stage time. Prints figures; asserts nothing.

    python bench/bench_pipeline.py                      # default run (512x512, bedroom preset)
    python bench/bench_pipeline.py --fast               # quick look
    python bench/bench_pipeline.py --max-trajectories 6 # a shorter default-resolution run
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time

import text2room
from text2room.config import default_config


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--trajectory", default="bedroom")
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--max-trajectories", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = default_config()
    cfg = dataclasses.replace(cfg, output=dataclasses.replace(cfg.output, save_frames=False, transforms_views=4),
                              trajectory=dataclasses.replace(cfg.trajectory, max_trajectories=args.max_trajectories))
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        res = text2room.generate(args.prompt, out, config=cfg, trajectory=args.trajectory, seed=args.seed,
                                 fast=args.fast, progress=False)
        wall = time.perf_counter() - t0
        import json

        run = json.load(open(f"{out}/run.json"))
    print(f"text2room pipeline benchmark — prompt {args.prompt!r}, trajectory {args.trajectory}, "
          f"{'fast' if args.fast else 'default'} settings, {run['resolution'][0]}x{run['resolution'][1]} px, "
          f"{res.n_frames} frames")
    print(f"{'stage':<22}{'median ms/frame':>16}")
    for k, v in run["per_frame_ms"].items():
        print(f"{k:<22}{v:>16.1f}")
    t = run["timings_s"]
    print(f"completion stage      {t['stage2_completion']:.1f} s ({run['completion_frames']} poses)")
    print(f"stage 1 (trajectories) {t['stage1_generation']:.1f} s, postprocess {t['postprocess']:.1f} s, wall {wall:.1f} s")
    print(f"faces: stage1 {run['faces']['stage1']:,}, stage2 {run['faces']['stage2']:,}, final {run['faces']['final']:,}")


if __name__ == "__main__":
    main()
