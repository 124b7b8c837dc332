"""The paper's depth-inpainting stage (§3.2, d̂ = F_d(I, d)) against a plain monocular model, in one run.

On the robustness bench's scenes (its first three rooms x 2 seeds by default, the box rooms its earlier figures
used; ``--rooms 5`` adds the attic and the trapezoid room; ``--fast`` settings unless ``--full``), at the
realistic error level, each variant runs with:

* the ``realistic`` synthetic depth profile: a plain monocular model, aligned by the least-squares fit alone;
* the ``completion`` profile: a depth-completion model conditioned on the mesh's rendered depth (calibrated to
  0.63 times the monocular model's masked-region error, ``bench/calibrate_completion.py``), then the same fit.

Variants: the paper's method (least squares, no shift prior, first-come mesh fusion) with either model; the
package default (harmonic correction, shift prior, consensus fusion) with either model; and, with the
completion model, consensus's three sources of votes on observed pixels (``fusion.votes``: a second,
unconditioned pass; the conditioned prediction itself; none) and mesh fusion with the default alignment.
Prints per variant the mean over scenes of the fused surface's F@5cm / F@10cm (before Poisson) and holes, the
final mesh's F@5cm, all after the best scale about the first camera, and the median per-frame ms of the
depth model's two passes. Asserts nothing.

    python bench/depth_inpainting.py            # --fast, 2 worker processes
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from robustness import REALISTIC_ABSREL, ROOMS, run_one  # noqa: E402

PAPER = {"alignment": {"method": "least_squares", "shift_prior": 0.0}}
VARIANTS = {  # name -> (fusion method, extra config)
    "paper, monocular": ("mesh", {**PAPER, "synthetic": {"profile": "realistic"}}),
    "paper, depth inpainting + least squares": ("mesh", {**PAPER, "synthetic": {"profile": "completion"}}),
    "default, monocular": ("consensus", {"synthetic": {"profile": "realistic"}}),
    "default, depth inpainting (votes: unconditioned pass)": ("consensus", {"synthetic": {"profile": "completion"}}),
    "  votes: the conditioned prediction": ("consensus", {"synthetic": {"profile": "completion"},
                                                           "fusion": {"votes": "conditioned"}}),
    "  votes: none": ("consensus", {"synthetic": {"profile": "completion"}, "fusion": {"votes": "none"}}),
    "  mesh fusion, default alignment": ("mesh", {"synthetic": {"profile": "completion"}}),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="default settings instead of --fast (slow)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--rooms", type=int, default=3, help="the first N of the robustness bench's rooms (default 3)")
    ap.add_argument("--room-indices", type=int, nargs="+", default=None,
                    help="these of the robustness bench's rooms instead (e.g. 3 4: the attic and the trapezoid room)")
    ap.add_argument("--variants", nargs="+", default=None, help="only these variants (names as printed)")
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--json", default=None, help="also write the per-run figures here")
    args = ap.parse_args()
    t_start = time.perf_counter()
    rooms = [ROOMS[i] for i in args.room_indices] if args.room_indices else ROOMS[: args.rooms]
    variants = {k: v for k, v in VARIANTS.items() if args.variants is None or k.strip() in args.variants}
    rows: dict[str, list[dict]] = {k: [] for k in variants}
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.jobs) as pool:
        jobs = [(p, s, REALISTIC_ABSREL, method, args.full, args.views, tmp, extra) for name, (method, extra)
                in variants.items() for p in rooms for s in args.seeds]
        names = [name for name in variants for _ in rooms for _ in args.seeds]
        for name, r in zip(names, pool.map(run_one, jobs), strict=True):
            rows[name].append(r)
            print(f"  {name[:40]:<40} {r['prompt'][:24]:<24} seed {r['seed']} fused F@5cm {r['F@5cm']:.3f} "
                  f"final {r['final_F@5cm']:.3f}", flush=True)
    n = len(rooms) * len(args.seeds)
    print(f"\nDepth inpainting (the paper's stage 1) at the realistic error level — {len(rooms)} rooms x "
          f"{len(args.seeds)} seeds = {n} scenes, {'default' if args.full else '--fast'} settings, mean over "
          f"scenes; geometry after the best scale about the first camera; {time.perf_counter() - t_start:.0f} s")
    cols = ["F@5cm", "F@10cm", "holes", "final_F@5cm", "final_F@10cm"]
    print(f"{'variant':<56}" + "".join(f"{c:>13}" for c in cols) + f"{'depth ms':>10}{'votes ms':>10}")
    for name, rs in rows.items():
        vals = {c: float(np.mean([r[c] for r in rs])) for c in cols}
        ms = [float(np.median([r["per_frame_ms"].get(k, 0.0) for r in rs])) for k in ("depth", "depth_votes")]
        print(f"{name:<56}" + "".join(f"{vals[c]:>13.4f}" for c in cols) + f"{ms[0]:>10.1f}{ms[1]:>10.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
