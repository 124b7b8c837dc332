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


def reprojection_mask(depth_b: np.ndarray, view_b, depth_a: np.ndarray, view_a, tolerance: float = 0.03) -> np.ndarray:
    """(H, W) bool, True where view ``b`` sees what view ``a`` did not: the pixels of ``b`` whose surface point
    (from ``b``'s z-depth) falls outside ``a``'s image, behind it, or is hidden in ``a`` (its z-depth there more
    than ``tolerance`` · z + 1 cm beyond ``a``'s depth). The mask a mesh made from ``a`` leaves in ``b``: a
    reveal at the side a rotation turns to, the border a step back opens, the disocclusions behind objects."""
    from ..camera import project, unproject

    H, W = depth_b.shape
    points = unproject(np.asarray(depth_b, np.float64), view_b).reshape(-1, 3).astype(np.float64)
    uv, z = project(points, view_a)
    j, i = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
    inside = (z > 1e-3) & (i >= 0) & (i < depth_a.shape[0]) & (j >= 0) & (j < depth_a.shape[1])
    seen = np.zeros(len(z), bool)
    da = np.asarray(depth_a, np.float64)[np.clip(i, 0, depth_a.shape[0] - 1), np.clip(j, 0, depth_a.shape[1] - 1)]
    seen[inside] = np.abs(z[inside] - da[inside]) <= tolerance * z[inside] + 0.01
    return ~seen.reshape(H, W)


def _step_view(view, rng: np.random.Generator):
    """``view`` turned about the vertical by 10–35 degrees (either way) and moved up to 0.3 m sideways or back:
    one step of a trajectory."""
    from ..camera import View

    angle = np.deg2rad(rng.uniform(10.0, 35.0)) * rng.choice([-1.0, 1.0])
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # about the camera's own y axis
    E = np.array(view.world_to_camera, np.float64)
    center = view.center + rng.uniform(-0.3, 0.3) * E[0, :3] - rng.uniform(0.0, 0.3) * E[2, :3]
    E2 = np.eye(4)
    E2[:3, :3] = R @ E[:3, :3]
    E2[:3, 3] = -E2[:3, :3] @ center
    return View(view.intrinsics, E2)


def measure_completion(prompts=ROOM_TYPE_PROMPTS, views_per_room: int = 8, resolution: int = 128, seeds=(0, 1),
                       multiplier: float | None = None) -> dict:
    """The completion profile's calibration: masked-region MAE (metres) of its conditioned prediction against
    that of the realistic (monocular) profile after its least-squares scale and shift in disparity to the known
    region, over ``views_per_room`` random in-room views of every room in ``prompts`` x ``seeds``.

    Each view ``b`` is a step of a trajectory (:func:`_step_view`) from a random view ``a``; its mask is what
    ``a`` did not see (:func:`reprojection_mask`, 5–60 % of the image), its known depth the true depth
    elsewhere. ``multiplier``: the completion model's ``error_multiplier`` to measure (None: the frozen one).
    Returns ``{"completion_mae", "realistic_mae", "ratio", "views", "per_room": {prompt: ratio}}`` (MAEs: the
    mean over views of each view's masked-pixel MAE)."""
    from ..evaluate import random_views_inside, room_free_point_sampler
    from ..method.depth.alignment import fit_scale_shift
    from . import backend

    K = Intrinsics.from_fov(55.0, resolution, resolution)
    saved = backend.COMPLETION_MODEL["error_multiplier"]
    if multiplier is not None:
        backend.COMPLETION_MODEL["error_multiplier"] = float(multiplier)
    try:
        maes_c, maes_r, per_room = [], [], {}
        for prompt in prompts:
            room_c, room_r = [], []
            for seed in seeds:
                room, gt = _world(prompt, seed)
                sampler = room_free_point_sampler(room.floor_y, room.ceiling_y, room.footprint)
                views = random_views_inside(sampler, n=4 * views_per_room, intrinsics=K, seed=seed, avoid=room.mesh)
                rng = np.random.default_rng([seed, 31337])
                used = 0
                for k, view_a in enumerate(views):
                    if used == views_per_room:
                        break
                    view_b = _step_view(view_a, rng)
                    render_b, render_a = gt.render(view_b), gt.render(view_a)
                    if render_b.mask.any() or render_a.mask.any():  # the step left the room
                        continue
                    truth = render_b.depth.astype(np.float64)
                    mask = reprojection_mask(truth, view_b, render_a.depth, view_a)
                    if not 0.05 <= mask.mean() <= 0.6:
                        continue
                    used += 1
                    known = np.where(mask, 0.0, truth).astype(np.float32)
                    image = np.zeros((resolution, resolution, 3), np.float32)
                    s = 1000 * seed + k
                    config = SyntheticConfig(profile="completion")
                    completion = backend.SyntheticCompletionDepth(room, config, seed=s, renderer=gt,
                                                                  frame=backend.WorldFrame(1.0))
                    completion.reset(1)
                    pc = completion.predict(image, view_b, known).astype(np.float64)
                    realistic = SyntheticDepth(room, SyntheticConfig(profile="realistic"), seed=s, renderer=gt,
                                               frame=backend.WorldFrame(1.0))
                    realistic.reset(1)
                    pr = realistic.predict(image, view_b, known).astype(np.float64)
                    g, b = fit_scale_shift(pr, truth, ~mask, robust_iterations=0)
                    pr = 1.0 / np.maximum(g / pr + b, SYNTHETIC_MIN_DISPARITY)
                    room_c.append(float(np.mean(np.abs(pc[mask] - truth[mask]))))
                    room_r.append(float(np.mean(np.abs(pr[mask] - truth[mask]))))
            per_room[prompt] = float(np.mean(room_c) / np.mean(room_r))
            maes_c += room_c
            maes_r += room_r
    finally:
        backend.COMPLETION_MODEL["error_multiplier"] = saved
    c, r = float(np.mean(maes_c)), float(np.mean(maes_r))
    return {"completion_mae": c, "realistic_mae": r, "ratio": c / r, "views": len(maes_c), "per_room": per_room}
