"""Calibrate the ``completion`` synthetic depth profile (a depth-completion model) once, then freeze it.

The target is the published gain of depth completion over a monocular model aligned by scale and shift:
Invisible Stitch (depth completion trained for scene generation) reports on ScanNet a masked-region MAE of
0.0816 m against 0.1293 m for a monocular model with least-squares scale and shift, a ratio of 0.63. The
completion model's form, its ``reach`` and ``known_error`` were fixed before calibrating
(:class:`text2room.synthetic.backend.SyntheticCompletionDepth`); this script finds its one number,
``error_multiplier``, so that over random trajectory steps in every room type (masks: what the previous view
did not see) its masked-region MAE is 0.63 times the realistic profile's after the least-squares fit to the
known region. It never runs the pipeline, and is never re-run to suit geometry results.

    python bench/calibrate_completion.py            # 8 room types x 2 seeds x 8 views, 128 px: search, then check
    python bench/calibrate_completion.py --check    # only measure the frozen multiplier
"""

from __future__ import annotations

import argparse

from text2room.synthetic.backend import COMPLETION_MODEL
from text2room.synthetic.calibration import measure_completion

TARGET = 0.63


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--check", action="store_true", help="only measure the frozen multiplier")
    args = ap.parse_args()

    def measure(multiplier=None):
        return measure_completion(views_per_room=args.views, resolution=args.resolution, seeds=tuple(args.seeds),
                                  multiplier=multiplier)

    print(f"masked-region MAE, {args.views} views x {len(args.seeds)} seeds x 8 room types, {args.resolution} px; "
          f"completion model: reach {COMPLETION_MODEL['reach']}, known_error {COMPLETION_MODEL['known_error']}")
    if not args.check:
        lo, hi = 0.25, 2.0
        for _ in range(10):  # bisection: the ratio grows monotonically with the multiplier
            k = 0.5 * (lo + hi)
            if measure(k)["ratio"] < TARGET:
                lo = k
            else:
                hi = k
        k = round(0.5 * (lo + hi), 3)
        print(f"multiplier for a ratio of {TARGET}: {k}")
        res = measure(k)
    else:
        k = COMPLETION_MODEL["error_multiplier"]
        res = measure()
    print(f"error_multiplier {k}: completion MAE {res['completion_mae']:.4f} m, realistic (least-squares scale and "
          f"shift) {res['realistic_mae']:.4f} m, ratio {res['ratio']:.3f} over {res['views']} views")
    for prompt, ratio in res["per_room"].items():
        print(f"  {prompt:16s} ratio {ratio:.3f}")


if __name__ == "__main__":
    main()
