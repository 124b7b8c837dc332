"""Speed of our own code (the synthetic backend, whose models cost little: a render of the GT room each): a
baseline checkout and this one, side by side in one run, on the same scene; then the cost per frame as the run
grows.

1. ``--baseline DIR``: a git worktree of an earlier commit, installed in its own venv (``DIR/.venv``), e.g.

       git worktree add /tmp/t2r-base a6c61d3 && python3 -m venv /tmp/t2r-base/.venv \\
           && /tmp/t2r-base/.venv/bin/pip install -e /tmp/t2r-base

   Both run the same prompt, preset and seed (default: the default bedroom run, 512², completion on, all
   outputs), one after the other, each in its own process; each prints its stage times, the medians per frame
   and its peak RSS. The table shows both and their ratio (new / baseline).
2. ``--frames 100 200 400``: this checkout only, stage 1 alone (no completion, no final surface) with the
   preset's trajectories at as many frames per trajectory as give about that many frames; prints the median
   non-model time per frame and the peak RSS for each, and the growth from the first to the last.

Prints figures; asserts nothing.

    python bench/speed.py --baseline /tmp/t2r-base              # the default run, old vs new (~10 min here)
    python bench/speed.py --baseline /tmp/t2r-base --fast
    python bench/speed.py --frames 100 200 400 --resolution 512  # linearity (this checkout)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

RUNNER = r"""
import json, resource, sys, time
import text2room
from text2room.config import default_config, update
args = json.loads(sys.argv[1])
cfg = update(default_config(), args["config"])
t0 = time.perf_counter()
text2room.generate(args["prompt"], args["out"], config=cfg, trajectory=args["trajectory"], seed=args["seed"],
                   fast=args["fast"], progress=False)
wall = time.perf_counter() - t0
run = json.load(open(args["out"] + "/run.json"))
steps = {f"{stage}.{k}": v for stage, d in run.get("steps_s", {}).items() for k, v in d.items()}
print("RESULT " + json.dumps({"wall": wall, "timings_s": run["timings_s"], "per_frame_ms": run["per_frame_ms"],
                             "steps_s": steps,
                             "frames": run["frames"], "faces": run["faces"],
                             "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))
"""

ROWS = [  # (label, where, key)
    ("stage 1 (trajectories)", "timings_s", "stage1_generation"),
    ("  per frame: scene upkeep", "per_frame_ms", "scene_build"),
    ("  per frame: adaptive step-back", "per_frame_ms", "adapt"),
    ("  per frame: render", "per_frame_ms", "render"),
    ("  per frame: masks", "per_frame_ms", "masks"),
    ("  per frame: align", "per_frame_ms", "align"),
    ("  per frame: fuse", "per_frame_ms", "fuse"),
    ("  per frame: all non-model", "per_frame_ms", "non_model"),
    ("  per frame: inpainting model", "per_frame_ms", "inpaint"),
    ("  per frame: depth model", "per_frame_ms", "depth"),
    ("stage 2: candidate selection", "per_frame_ms", "completion_select"),
    ("stage 2 (completion, all)", "timings_s", "stage2_completion"),
    ("final surface (Poisson + repair)", "timings_s", "postprocess"),
    ("  clean", "steps_s", "postprocess.clean"),
    ("  Poisson", "steps_s", "postprocess.poisson"),
    ("  repair (watertight parts)", "steps_s", "postprocess.repair"),
    ("mesh.glb", "timings_s", "glb"),
    ("  decimate", "steps_s", "glb.simplify"),
    ("  UV unwrap (xatlas)", "steps_s", "glb.unwrap"),
    ("  bake texture", "steps_s", "glb.bake"),
    ("other outputs (PLY, poses, plot, renders)", "timings_s", "outputs"),
    ("total", "timings_s", "total"),
]


def run(python: str, cwd: str | None, prompt: str, trajectory: str, seed: int, fast: bool, config: dict,
        keep: str | None = None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        args = {"prompt": prompt, "trajectory": trajectory, "seed": seed, "fast": fast, "config": config,
                "out": keep or str(Path(tmp) / "room")}
        proc = subprocess.run([python, "-c", RUNNER, json.dumps(args)], cwd=cwd, capture_output=True, text=True)
        if proc.returncode:
            sys.exit(f"bench/speed.py: the run with {python} failed:\n{proc.stderr[-3000:]}")
        line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
        return json.loads(line[len("RESULT "):])


def figure(result: dict, where: str, key: str) -> tuple[float | None, str]:
    v = result.get(where, {}).get(key)  # (a baseline may not time every step)
    if v is None:
        return None, "-"
    if where == "per_frame_ms" and key == "completion_select":
        return v / 1000, f"{v / 1000:.1f} s"
    return v, (f"{v:.0f} ms" if where == "per_frame_ms" else f"{v:.1f} s")


def side_by_side(args) -> None:
    python = str(Path(args.baseline) / ".venv" / "bin" / "python")
    common = dict(prompt=args.prompt, trajectory=args.trajectory, seed=args.seed, fast=args.fast)
    print(f"scene: {args.prompt!r}, preset {args.trajectory}, seed {args.seed}, "
          f"{'--fast' if args.fast else 'default settings'}")
    print(f"running the baseline ({args.baseline}) ...", flush=True)
    keep = (lambda name: str(Path(args.keep) / name)) if args.keep else (lambda name: None)
    old = run(python, args.baseline, config={}, keep=keep("baseline"), **common)
    print("running this checkout ...", flush=True)
    new = run(sys.executable, None, config={}, keep=keep("new"), **common)
    print("\n| stage | baseline | this checkout | ratio |\n|---|---|---|---|")
    for label, where, key in ROWS:
        a, sa = figure(old, where, key)
        b, sb = figure(new, where, key)
        ratio = f"{b / a:.2f}" if a and b is not None else "-"
        print(f"| {label} | {sa} | {sb} | {ratio} |")
    print(f"| peak RSS | {old['peak_rss_gb']:.2f} GB | {new['peak_rss_gb']:.2f} GB | "
          f"{new['peak_rss_gb'] / old['peak_rss_gb']:.2f} |")
    for name, r in (("baseline", old), ("this checkout", new)):
        print(f"{name}: {r['frames']} frames, fused {r['faces']['stage2']:,} faces, final {r['faces']['final']:,}")


def scaling(args) -> None:
    from text2room import trajectories as traj

    n_traj = len(traj.load_preset(args.trajectory))
    rows = []
    for target in args.frames:
        per = max(1, round(target / n_traj))
        config = {"camera": {"width": args.resolution, "height": args.resolution},
                  "trajectory": {"n_images": per}, "completion": {"enabled": False},
                  "postprocess": {"poisson": False},
                  "output": {"save_frames": False, "transforms_views": 0, "glb": False}}
        print(f"stage 1 with {per} frames per trajectory at {args.resolution}² ...", flush=True)
        r = run(sys.executable, None, args.prompt, args.trajectory, args.seed, False, config)
        rows.append((r["frames"], r["per_frame_ms"]["non_model"], r["timings_s"]["stage1_generation"] / r["frames"],
                     r["peak_rss_gb"], r["faces"]["stage1"]))
    print("\n| frames | non-model per frame (median) | stage 1 per frame (mean, all) | fused faces | peak RSS |"
          "\n|---|---|---|---|---|")
    for frames, med, mean, rss, faces in rows:
        print(f"| {frames} | {med:.0f} ms | {1000 * mean:.0f} ms | {faces:,} | {rss:.2f} GB |")
    print(f"growth of the median non-model time per frame, {rows[0][0]} -> {rows[-1][0]} frames: "
          f"{rows[-1][1] / rows[0][1]:.2f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--baseline", default=None, help="worktree of the baseline commit, with its venv in .venv")
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--trajectory", default="bedroom")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--frames", type=int, nargs="*", default=[], help="frame counts for the linearity bench")
    ap.add_argument("--resolution", type=int, default=512, help="frame size of the linearity bench")
    ap.add_argument("--keep", default=None, help="keep the two side-by-side runs in DIR/baseline and DIR/new "
                    "(for bench/quality.py --run); DIR must not hold them yet")
    args = ap.parse_args()
    if not args.baseline and not args.frames:
        ap.error("give --baseline DIR, --frames N ..., or both")
    if args.baseline:
        side_by_side(args)
    if args.frames:
        scaling(args)


if __name__ == "__main__":
    main()
