"""numba kernel of :func:`text2room.camera.unproject_parts`: the camera-frame point of every pixel. Shared
machinery in :mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ._numba import compile_once


def _compile(numba) -> SimpleNamespace:
    @numba.njit(cache=True)
    def camera_grid(depth, fx, fy, cx, cy, out):
        # camera_rays(K) * depth[..., None] of text2room.camera, bit for bit: the camera-frame point of
        # every pixel, (H, W, 3) float64
        H, W = depth.shape
        for i in range(H):
            y = (np.float64(i) + 0.5 - cy) / fy
            for j in range(W):
                d = depth[i, j]
                out[i, j, 0] = ((np.float64(j) + 0.5 - cx) / fx) * d
                out[i, j, 1] = y * d
                out[i, j, 2] = 1.0 * d

    return SimpleNamespace(camera_grid=camera_grid)


kernels = compile_once(_compile)
