"""Calibrate the realistic synthetic depth profile to the published monocular depth error, once.

The target is the AbsRel after the best per-frame affine fit in disparity that published models reach on
real indoor images: Depth Anything 4.3 % (relative) and 5.6 % (metric indoor) on NYUv2, Marigold about
5.5 %; we take 4.5 %. The *kinds* of error and their relative sizes were fixed before this calibration (see
``SYNTHETIC_PROFILES`` and docs/synthetic-world.md): a multi-scale smooth distortion and per-object relative offsets of
objects 1.5 times the distortion's size, per-pixel noise a tenth, bleeding across depth edges over 1.5 % of
the image width.
This script measures each component alone, then finds the one multiplier of the first three that gives
4.5 % over random views of every room type, and prints the resulting profile. It never runs the pipeline.

    python bench/calibrate_depth.py                  # 8 room types x 2 seeds x 8 views, 128 px
    python bench/calibrate_depth.py --resolution 256 # the same at 256 px (checks resolution independence)
"""

from __future__ import annotations

import argparse

from text2room.config import SYNTHETIC_PROFILES, SyntheticConfig
from text2room.synthetic.calibration import measure_absrel

TARGET = 0.045
#: the realistic profile's components at multiplier 1, fixed before calibrating: a real model's error is
#: mostly smooth distortion and objects misplaced against the room, little per-pixel noise (outputs are
#: smooth); objects get 1.5x the distortion's size (they cover a fraction of the pixels), noise a tenth.
#: Bleeding is not scaled: about half a ViT patch (14 px at 518 px input) of blur across depth edges.
SHAPE = {"warp_multiscale": 0.05, "object_offset": 0.075, "noise": 0.005}
SMEAR_FRACTION = 0.015
ZERO = dict(first_frame_scale_error=0.1, scale_range=0.5, shift_range=0.05, warp_amplitude=0.0,
            warp_multiscale=0.0, object_offset=0.0, smear_pixels=0.0, smear_fraction=0.0, noise=0.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--views", type=int, default=8)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = ap.parse_args()

    def absrel(**values):
        cfg = SyntheticConfig(profile="realistic", **{**ZERO, **values})
        return measure_absrel(cfg, views_per_room=args.views, resolution=args.resolution, seeds=tuple(args.seeds))

    print(f"AbsRel after the per-frame affine fit, {args.views} views x {len(args.seeds)} seeds x 8 room types, "
          f"{args.resolution} px")
    for name, value in [*SHAPE.items(), ("smear_fraction", SMEAR_FRACTION)]:
        print(f"  {name} = {value:<8g} alone: {absrel(**{name: value})['mean']:.4f}")
    lo, hi = 0.5, 4.0
    for _ in range(11):  # bisection on the multiplier (AbsRel grows monotonically with it)
        k = 0.5 * (lo + hi)
        if absrel(smear_fraction=SMEAR_FRACTION, **{n: k * v for n, v in SHAPE.items()})["mean"] < TARGET:
            lo = k
        else:
            hi = k
    k = round(0.5 * (lo + hi), 3)
    profile = {n: round(k * v, 4) for n, v in SHAPE.items()}
    res = absrel(smear_fraction=SMEAR_FRACTION, **profile)
    print(f"multiplier {k}: {profile}, smear_fraction {SMEAR_FRACTION}")
    for prompt, v in res.items():
        print(f"  {prompt:<16} {v:.4f}")
    current = SyntheticConfig().resolved()
    frozen = measure_absrel(current, views_per_room=args.views, resolution=args.resolution, seeds=tuple(args.seeds))
    print("the frozen realistic profile:", {n: getattr(current, n) for n in SYNTHETIC_PROFILES["realistic"]},
          f"-> AbsRel {frozen['mean']:.4f}")


if __name__ == "__main__":
    main()
