"""Does each gravity pin (``structure.gravity``) move its frame towards the truth? Per pinned frame, the median
|log(z / z_true)| of its new pixels before and after the pin, on the bench rooms.

On the ``--fast`` settings, the five bench rooms (bench/robustness.py's ROOMS) x the seeds, one synthetic run each
with the gravity pinning alone (``structure.enabled``, ``correct_mesh`` off; ``--set`` adds settings), at the
given depth profile. A wrapper around ``StructureStage.pin_frame`` compares the frame's depth as aligned and as
pinned with the synthetic room's true depth at that view, in the pipeline's world (the GT room scaled by the
first frame's scale about the first camera), over the frame's new pixels. Prints per scene the pinned frames,
how many the pin brought closer to the truth, and the pixel-weighted mean of the frames' median errors before
and after. A direct measure of each pin decision, without the chaos of a whole run's F-score (a small change in
one frame changes the completion stage's poses); it charges a pin that rescales the whole scene consistently,
which the F-score's best scale would forgive. Asserts nothing.

    nice -n 5 python bench/pin_quality.py --seeds 0 1 --jobs 2
    nice -n 5 python bench/pin_quality.py --seeds 0 1 --profile mild --jobs 2
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from frame_bias import synthetic_truth  # noqa: E402
from robustness import ROOMS  # noqa: E402


def one_scene(job: tuple) -> dict:
    """(prompt, seed, profile, --set overrides, tmp folder) -> the pins' figures."""
    prompt, seed, profile, overrides, tmp = job
    import text2room
    from text2room.config import apply_overrides, default_config, update
    from text2room.method.structure import StructureStage

    pins = []
    true_depth = synthetic_truth("synthetic_pin_quality")
    pin_frame = StructureStage.pin_frame

    def measured(self, state, depth, new_region, view, fitted):
        out, fig = pin_frame(self, state, depth, new_region, view, fitted)
        if fig["pixels"] > 0:
            true = true_depth(view, depth.shape)
            ok = np.asarray(new_region, bool) & (true > 0) & (depth > 0)
            if ok.any():
                pins.append((int(ok.sum()), float(np.median(np.abs(np.log(depth[ok] / true[ok])))),
                             float(np.median(np.abs(np.log(out[ok] / true[ok]))))))
        return out, fig

    StructureStage.pin_frame = measured
    settings = {"output": {"save_frames": False, "transforms_views": 1}, "backend": "synthetic_pin_quality",
                "synthetic": {"profile": profile}, "structure": {"enabled": True, "correct_mesh": False}}
    cfg = apply_overrides(update(default_config(), settings), overrides)
    out = Path(tmp) / f"{abs(hash((prompt, seed, profile)))}"
    text2room.generate(prompt, out, config=cfg, seed=seed, fast=True, progress=False)
    StructureStage.pin_frame = pin_frame
    p = np.array(pins).reshape(-1, 3)
    w = p[:, 0] if len(p) else None
    return {"prompt": prompt, "seed": seed, "pinned": len(p), "better": int((p[:, 2] < p[:, 1]).sum()),
            "before": float(np.average(p[:, 1], weights=w)) if len(p) else float("nan"),
            "after": float(np.average(p[:, 2], weights=w)) if len(p) else float("nan")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--rooms", type=int, default=len(ROOMS), help="the first N bench rooms (default all)")
    ap.add_argument("--profile", default="realistic", choices=["realistic", "completion", "mild"])
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a config setting, as text2room generate's --set")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (one run each at a time)")
    args = ap.parse_args()
    from text2room.config import apply_overrides, default_config
    from text2room.errors import ConfigError

    try:
        apply_overrides(default_config(), args.set)
    except ConfigError as err:
        raise SystemExit(f"pin_quality: {err}") from None
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(prompt, seed, args.profile, args.set, tmp) for seed in args.seeds for prompt in ROOMS[: args.rooms]]
        with ProcessPoolExecutor(args.jobs) as pool:
            rows = list(pool.map(one_scene, jobs))
    print(f"Gravity pins, --fast, {args.profile} profile: median |log(z / z_true)| of each pinned frame's new "
          f"pixels, pixel-weighted mean over the frames ({time.perf_counter() - t0:.0f} s)")
    for r in rows:
        print(f"  {r['prompt'][:34]:<34} seed {r['seed']}  pinned {r['pinned']:3d}  closer {r['better']:3d}  "
              f"before {100 * r['before']:5.2f} %  after {100 * r['after']:5.2f} %")
    ok = [r for r in rows if r["pinned"]]
    print(f"sum over the scenes: before {100 * sum(r['before'] for r in ok):.1f} %, after "
          f"{100 * sum(r['after'] for r in ok):.1f} %; pins that moved their frame closer to the truth: "
          f"{sum(r['better'] for r in ok)} of {sum(r['pinned'] for r in ok)}")


if __name__ == "__main__":
    main()
