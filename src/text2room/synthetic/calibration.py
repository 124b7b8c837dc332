"""How wrong the synthetic depth model is: AbsRel after the best per-frame affine fit in disparity.

This is the protocol under which monocular depth models publish their relative-depth error (MiDaS, Depth
Anything, Marigold: least-squares scale and shift in disparity per image, then the mean relative error of
depth, ``mean |d_fit - d_gt| / d_gt``). The realistic profile of :class:`~text2room.config.SyntheticConfig`
was calibrated with :func:`measure_absrel` to the published 4.5 % (``bench/calibrate_depth.py``); a test keeps
it there.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..camera import Intrinsics
from ..config import SyntheticConfig
from .backend import SYNTHETIC_MIN_DISPARITY, GroundTruthRenderer, SyntheticDepth
from .room import ROOM_TYPES, build_room

#: one prompt per room type
ROOM_TYPE_PROMPTS = tuple(f"a {kind}" for kind in ROOM_TYPES)


@lru_cache(maxsize=32)
def _world(prompt: str, seed: int):
    room = build_room(prompt, seed)
    return room, GroundTruthRenderer(room)


def affine_absrel(predicted: np.ndarray, reference: np.ndarray, valid: np.ndarray | None = None) -> float:
    """Mean relative error of ``predicted`` depth after the least-squares scale and shift in disparity that
    best fits ``reference`` (both (H, W) z-depth > 0; ``valid``: (H, W) bool pixels to use)."""
    p = np.asarray(predicted, np.float64)
    r = np.asarray(reference, np.float64)
    valid = (r > 0) & (p > 0) if valid is None else np.asarray(valid, bool) & (r > 0) & (p > 0)
    x, y = 1.0 / p[valid], 1.0 / r[valid]
    A = np.stack([x, np.ones_like(x)], 1)
    (a, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    fitted = 1.0 / np.maximum(a * x + b, SYNTHETIC_MIN_DISPARITY)
    return float(np.mean(np.abs(fitted - r[valid]) / r[valid]))


def measure_absrel(config: SyntheticConfig | None = None, prompts=ROOM_TYPE_PROMPTS, views_per_room: int = 8,
                   resolution: int = 128, seeds=(0,)) -> dict[str, float]:
    """AbsRel after the per-frame affine fit, averaged over ``views_per_room`` random in-room views of every
    room in ``prompts`` x ``seeds``: ``{prompt: mean, ..., "mean": mean over all views}``. Each view is a
    fresh prediction (the whole image generated, no known depth) at ``resolution`` pixels square."""
    from ..evaluate import random_views_inside, room_free_point_sampler

    config = config or SyntheticConfig()
    K = Intrinsics.from_fov(55.0, resolution, resolution)
    out, every = {}, []
    for prompt in prompts:
        errs = []
        for seed in seeds:
            room, gt = _world(prompt, seed)
            sampler = room_free_point_sampler(room.floor_y, room.ceiling_y, room.footprint)
            views = random_views_inside(sampler, n=views_per_room, intrinsics=K, seed=seed, avoid=room.mesh)
            for k, view in enumerate(views):
                liar = SyntheticDepth(room, config, seed=1000 * seed + k, renderer=gt)
                image = np.zeros((resolution, resolution, 3), np.float32)
                pred = liar.predict(image, view, np.zeros((resolution, resolution), np.float32))
                ref = gt.render(liar.frame.gt_view(view))
                errs.append(affine_absrel(pred, ref.depth, ~ref.mask))
        out[prompt] = float(np.mean(errs))
        every += errs
    out["mean"] = float(np.mean(every))
    return out
