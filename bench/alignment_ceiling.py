"""How much of the geometry error is the alignment's: our run against one whose scale/shift fit is replaced
by the synthetic depth model's true per-frame scale and shift — an oracle no real method has (it also knows
the first frame's scale). Both run stage 1 only (no completion, no Poisson) on the same scene; geometry is
measured on the fused mesh after the best scale about the first camera. What the oracle still misses is
the depth model's warp, smearing and noise where a surface is first seen, and the surfaces no camera sees.
Prints figures; asserts nothing.

    python bench/alignment_ceiling.py            # default settings (slow: three stage-1 runs, ~18 min)
    python bench/alignment_ceiling.py --fast     # 128 px, 4 frames per trajectory
"""

from __future__ import annotations

import argparse
import time

from text2room.config import default_config, fast_config, update
from text2room.evaluate import geometry_metrics
from text2room.method.depth.alignment import ALIGNMENT_METHODS, register_alignment_method
from text2room.synthetic import synthetic_world


class OracleFit:
    """An alignment fit (registered as the method 'oracle', with the default method's harmonic correction):
    returns the (γ, β) that map this frame's prediction exactly onto the pipeline's world (disparity' = s/d + t
    of the model, scene scale ``S``)."""

    def __init__(self, depth):
        self.depth = depth

    def __call__(self, predicted, rendered, observed, robust_iterations=2, shift_prior=0.0):
        p = self.depth.last_params
        gamma = 1.0 / (self.depth.frame.scale * p.get("disparity_scale", 1.0))
        return gamma, -p.get("disparity_shift", 0.0) * gamma


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fast", action="store_true")
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = update(default_config(), {"seed": args.seed, "completion": {"enabled": False},
                                    "postprocess": {"poisson": False}, "output": {"save_frames": False}})
    if args.fast:
        cfg = fast_config(cfg)
    print(f"alignment ceiling — {args.prompt!r}, bedroom preset, seed {args.seed}, "
          f"{cfg.camera.width}x{cfg.camera.height} px, stage 1 only")
    print(f"{'alignment':<34}{'within 5 cm':>12}{'F@5cm':>8}{'chamfer':>9}{'scale':>7}{'time s':>8}")
    plain = update(cfg, {"alignment": {"shift_prior": 0.0}})
    for name, c, oracle in (("ours without the shift prior", plain, False), ("ours (default)", cfg, False),
                            ("oracle scale and shift", cfg, True)):
        mesh, room, center, seconds = stage1(args.prompt, c, oracle)
        g = geometry_metrics(mesh, room.mesh, n_points=200_000, center=center)
        print(f"{name:<34}{g['recall@0.05_scaled']:>12.4f}{g['fscore@0.05_scaled']:>8.4f}"
              f"{g['chamfer_l1_scaled']:>9.4f}{g['scale']:>7.3f}{seconds:>8.0f}")


def stage1(prompt: str, cfg, oracle: bool):
    """(fused stage-1 mesh, room, first camera centre, seconds) of one run."""
    from text2room import trajectories as traj
    from text2room.run.pipeline import Text2RoomPipeline

    room, inpainter, depth = synthetic_world(prompt, cfg.synthetic, seed=cfg.seed)
    frames = traj.frames_for(traj.resolve_trajectory("bedroom", prompt), prompt, cfg.negative_prompt,
                             cfg.trajectory.n_images, cfg.trajectory.max_trajectories)
    if oracle:  # the oracle's fit where the default method has its own
        register_alignment_method("oracle", OracleFit(depth), harmonic=ALIGNMENT_METHODS[cfg.alignment.method].harmonic)
        cfg = update(cfg, {"alignment": {"method": "oracle"}})
    pipe = Text2RoomPipeline(cfg, inpainter, depth, progress=False)
    t0 = time.perf_counter()
    pipe.run_generation(frames)
    return pipe.state.mesh.compact(), room, pipe.state.records[0].view.center, time.perf_counter() - t0


if __name__ == "__main__":
    main()
