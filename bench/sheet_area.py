"""Why the fused surface at 512² is several times the true area: one synthetic frame's predicted depth,
triangulated at pixel resolution, against the true depth of the same view (``structure.denoise``,
:func:`text2room.method.structure.denoise_depth`).

For the default bedroom's world (seed 0, realistic profile, and the same with its per-pixel noise off), one view
(yaw 30°, pitch -10°, 55° field of view) at 128² and at 512²: the area of the prediction's surface over that of
the true depth's (both triangulated per pixel quad, depth edges of more than 10 % dropped on either), raw and
through the filter at a few kernels, and the median |log(z / z_true)|. Asserts nothing.

    python bench/sheet_area.py
"""

from __future__ import annotations

import numpy as np


def surface_area(depth: np.ndarray, view) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel quad: the area (m²) of its upper-left triangle times two, and whether its depth edges are under
    10 %."""
    from text2room.camera import unproject

    P = unproject(depth, view).reshape(depth.shape + (3,))
    a, b = P[1:, :-1] - P[:-1, :-1], P[:-1, 1:] - P[:-1, :-1]
    z = depth[:-1, :-1]
    ok = (np.abs(depth[1:, :-1] - z) < 0.1 * z) & (np.abs(depth[:-1, 1:] - z) < 0.1 * z)
    return np.linalg.norm(np.cross(a, b), axis=-1), ok


def main():
    from text2room.camera import Intrinsics, View, pose_from_yaw_pitch
    from text2room.config import SyntheticConfig
    from text2room.method.structure import denoise_depth
    from text2room.synthetic.backend import synthetic_world

    settings = [(1, 0.0), (3, 0.03), (5, 0.03), (7, 0.03), (9, 0.03)]
    print(f"{'size':>5} {'noise':>8} " + "".join(f"{f'k={k}':>16}" for k, _ in settings))
    for size in (128, 512):
        for noise in (None, 0.0):
            cfg = SyntheticConfig() if noise is None else SyntheticConfig(noise=noise)
            _, _, model = synthetic_world("a bedroom with a bed and a wardrobe", cfg, 0)
            view = View(Intrinsics.from_fov(55, size, size), pose_from_yaw_pitch([0, 0, 0], 30.0, -10.0))
            pred = model.predict(np.zeros((size, size, 3), np.uint8), view, None)
            true = (model.gt.render(model.frame.gt_view(view), size, size).depth * model.frame.scale).astype(float)
            A_true, ok_true = surface_area(true, view)
            cells = []
            for k, r in settings:
                d = denoise_depth(pred, k, r).astype(np.float64)
                A, ok = surface_area(d, view)
                m = ok & ok_true
                err = np.median(np.abs(np.log(d[true > 0] / true[true > 0])))
                cells.append(f"{A[m].sum() / A_true[m].sum():>8.2f} ({100 * err:.1f}%)")
            print(f"{size:>5} {'profile' if noise is None else 'none':>8} " + "".join(f"{c:>16}" for c in cells))
    print("area of the predicted surface / the true one (median |log z/z_true|); k=1: no filter; noise 'profile': "
          "the realistic profile's per-pixel noise, 'none': switched off")


if __name__ == "__main__":
    main()
