"""Where the scene's bending comes from: each frame's aligned depth against the truth, split into the frame's error
of scale and shift (its bias) and its error of shape.

One synthetic run (``--fast`` unless ``--full``) with a callback on every fused frame: the frame's aligned depth
on its new pixels (the first frame: all its pixels) against the true depth of the synthetic room at that view, in
the pipeline's world (the GT room scaled by the first frame's scale about the first camera). Per frame it prints
the median log-ratio (the bias) and the median |log-ratio| after the best affine fit in disparity (the error of
shape, which no per-frame scale and shift can undo), then the medians over the frames. Asserts nothing.

    python bench/frame_bias.py                                   # the bedroom, seed 0, realistic profile
    python bench/frame_bias.py --seed 1 --set structure.enabled=true
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np


def synthetic_truth(name: str):
    """Register the synthetic backend as ``name``, keeping hold of its depth estimator, and return
    ``true_depth(view, shape) -> (H, W)``: the synthetic room's true z-depth at ``view`` in the pipeline's world
    (the GT room scaled by the first frame's scale about the first camera; 0 where the room shows nothing), for the
    run that backend serves."""
    from text2room.run.backends import register_backend, synthetic_backend

    ports = {}

    def backend(prompt, config, first_camera_center=None):
        be = synthetic_backend(prompt, config, first_camera_center)
        ports["depth"] = be.depth_estimator
        return be

    def true_depth(view, shape) -> np.ndarray:
        de = ports["depth"]
        return de.gt.render(de.frame.gt_view(view), *shape[:2]).depth.astype(np.float64) * de.frame.scale

    register_backend(name, backend)
    return true_depth


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--full", action="store_true", help="default settings instead of --fast")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a config setting, as text2room generate's --set")
    args = ap.parse_args()

    import text2room
    from text2room.config import apply_overrides, default_config, update
    from text2room.errors import ConfigError
    from text2room.run import run as run_module

    true_depth = synthetic_truth("synthetic_frame_bias")
    rows = []
    make_pipeline = run_module.Run.pipeline

    def pipeline(self, be):
        pipe = make_pipeline(self, be)

        def measure(record, image, mask, depth):
            true = true_depth(record.view, depth.shape)
            ok = (true > 0) & (depth > 0) & (mask if record.index > 0 else True)
            if ok.sum() < 50:
                return
            d, t = depth[ok].astype(np.float64), true[ok]
            A = np.stack([1 / d, np.ones_like(d)], 1)
            (a, b), *_ = np.linalg.lstsq(A, 1 / t, rcond=None)
            fit = 1 / np.maximum(a / d + b, 1e-3)
            rows.append({"frame": record.index, "pixels": int(ok.sum()), "bias": float(np.median(np.log(d / t))),
                         "shape": float(np.median(np.abs(np.log(fit / t))))})

        pipe.on_frame.append(measure)
        return pipe

    run_module.Run.pipeline = pipeline
    settings = {"output": {"save_frames": False, "transforms_views": 1}, "backend": "synthetic_frame_bias"}
    try:
        cfg = apply_overrides(update(default_config(), settings), args.set)
    except ConfigError as err:
        raise SystemExit(f"frame_bias: {err}") from None
    with tempfile.TemporaryDirectory() as tmp:
        text2room.generate(args.prompt, f"{tmp}/run", config=cfg, seed=args.seed, fast=not args.full, progress=False)
    for r in rows[:: max(1, len(rows) // 20)]:
        print(f"  frame {r['frame']:4d}  new pixels {r['pixels']:7d}  bias {100 * r['bias']:+6.1f} %  "
              f"shape {100 * r['shape']:5.1f} %")
    bias = np.array([r["bias"] for r in rows])
    shape = np.array([r["shape"] for r in rows])
    print(f"{len(rows)} frames of '{args.prompt}', seed {args.seed}: "
          f"median |bias| {100 * np.median(np.abs(bias)):.1f} %, median error of shape "
          f"{100 * np.median(shape):.1f} % (after the best affine fit in disparity)")


if __name__ == "__main__":
    main()
