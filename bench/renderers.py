"""The pipeline's two frame renderers side by side: quality must not depend on which one renders the frames.

``render.frame_renderer`` = 'raycast' (an Embree BVH of the faces in view, built per frame; byte-identical to
the versions before the rasteriser) against 'raster' (the default: z-buffer rasterisation with exact
ray-triangle tests, ``text2room.method.render.RasterRenderer``). The two agree up to float rounding and ties, so
their runs diverge slowly; this bench shows the divergence does not move quality. Same scenes as
``bench/robustness.py`` (3 bench rooms x 2 seeds), package defaults otherwise (realistic depth error,
consensus fusion). Prints per scene and the mean: F@5cm, F@10cm, Chamfer-L1, holes of the fused surface from
60 in-room views, scale error, fused faces, wall time. Prints figures; asserts nothing.

    python bench/renderers.py            # --fast settings, 2 worker processes
    python bench/renderers.py --full --jobs 1
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from robustness import REALISTIC_ABSREL, ROOMS, run_one  # noqa: E402

RENDERERS = ["raycast", "raster"]
COLS = ["F@5cm", "F@10cm", "chamfer", "holes", "scale_error", "faces", "wall_s"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="default settings instead of --fast (slow)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--views", type=int, default=60)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    args = ap.parse_args()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp, ProcessPoolExecutor(args.jobs) as pool:
        jobs = [(p, s, REALISTIC_ABSREL, "consensus", args.full, args.views, tmp, {"render": {"frame_renderer": r}})
                for p in ROOMS for s in args.seeds for r in RENDERERS]
        rows = list(pool.map(run_one, jobs))
    for job, r in zip(jobs, rows, strict=True):
        r["renderer"] = job[-1]["render"]["frame_renderer"]
    print(f"frame renderers, {len(ROOMS)} rooms x {len(args.seeds)} seeds, {'default' if args.full else '--fast'} "
          f"settings; fused surface, geometry after the best scale; {time.perf_counter() - t0:.0f} s")
    print(f"{'scene':<34}{'renderer':<9}" + "".join(f"{c:>12}" for c in COLS))
    for r in rows:
        print(f"{r['prompt'][:26] + ' s' + str(r['seed']):<34}{r['renderer']:<9}" + "".join(
            f"{r[c]:>12.0f}" if c == "faces" else f"{r[c]:>12.4f}" for c in COLS))
    means = {}
    for name in RENDERERS:
        means[name] = {c: float(np.mean([r[c] for r in rows if r["renderer"] == name])) for c in COLS}
        print(f"{'mean':<34}{name:<9}" + "".join(
            f"{means[name][c]:>12.0f}" if c == "faces" else f"{means[name][c]:>12.4f}" for c in COLS))
    diffs = [a["F@5cm"] - b["F@5cm"] for a, b in zip(rows[1::2], rows[0::2], strict=True)]
    print(f"raster - raycast, F@5cm per scene: {' '.join(f'{d:+.4f}' for d in diffs)}; mean {np.mean(diffs):+.4f}")


if __name__ == "__main__":
    main()
