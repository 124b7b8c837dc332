"""The depth filter's noise estimate (:func:`text2room.method.structure.noise_level`, ``structure.denoise_sigmas``)
against the synthetic profiles' per-pixel noise: one prediction of the default bedroom's world per profile, with
its noise as set and switched off, at 128² and 512², two views (yaw 30° and 120°, pitch -10°, 55° field of view).
Prints the estimate beside the profile's setting. Asserts nothing.

    python bench/noise_level.py
"""

from __future__ import annotations

import numpy as np


def main():
    from text2room.camera import Intrinsics, View, pose_from_yaw_pitch
    from text2room.config import SyntheticConfig
    from text2room.method.structure import noise_level
    from text2room.synthetic.backend import synthetic_world

    print(f"{'profile':>10} {'noise':>8} {'size':>5} {'yaw 30':>8} {'yaw 120':>8}")
    for profile in ("realistic", "mild", "completion"):
        for off in (False, True):
            cfg = SyntheticConfig(profile=profile, noise=0.0) if off else SyntheticConfig(profile=profile)
            _, _, model = synthetic_world("a bedroom with a bed and a wardrobe", cfg, 0)
            for size in (128, 512):
                est = []
                for yaw in (30.0, 120.0):
                    view = View(Intrinsics.from_fov(55, size, size), pose_from_yaw_pitch([0, 0, 0], yaw, -10.0))
                    est.append(noise_level(model.predict(np.zeros((size, size, 3), np.uint8), view, None)))
                setting = "off" if off else f"{model.config.noise:.4f}" if hasattr(model, "config") else "as set"
                print(f"{profile:>10} {setting:>8} {size:>5} " + " ".join(f"{e:>8.4f}" for e in est))
    print("noise: the profile's relative per-pixel noise (its standard deviation); the columns: noise_level of one "
          "prediction per view")


if __name__ == "__main__":
    main()
