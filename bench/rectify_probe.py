"""Probe for #9: can one frame's prediction be rectified by asking its planar pieces to be planar?

A monocular model's smooth distortion bends walls. If the pieces of a prediction that are planar in the room
(walls, floor, ceiling, the faces of box furniture) were flattened, a smooth log-depth correction field
fitted for that, extended over the whole frame, would remove most of the distortion before alignment — a
per-frame constraint that the bending which defeats the joint re-alignment (docs/results.md, #9) cannot satisfy.

For every frame: segment the prediction into smooth pieces (cut at depth edges and normal creases), then fit a
correction field ``c`` (tensor Legendre polynomials of degree 4 in log-depth, ridge prior) and one plane per
piece so that ``exp(-c) / depth`` is affine in the normalised image coordinates on each piece (a plane's
disparity is). Optionally (``gravity``) the camera pose's up direction pins the planes' orientation: a piece
whose normal is within 20 degrees of up must be horizontal, one beyond 70 degrees vertical. ``oracle`` takes
the pieces from the ground truth's depth instead of the prediction's (the best segmentation possible).

Prints the AbsRel after the best per-frame affine fit (the calibration's protocol) before and after, over
random views of every room type, for each variant. Asserts nothing; not part of the pipeline.

    python bench/rectify_probe.py            # 8 room types x 2 seeds x 6 views, 128 px
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from numpy.polynomial import legendre

from text2room.camera import Intrinsics
from text2room.config import SyntheticConfig
from text2room.evaluate import random_views_inside, room_sampler
from text2room.synthetic.backend import SyntheticDepth
from text2room.synthetic.calibration import ROOM_TYPE_PROMPTS, _world, affine_absrel


def legendre_basis(n: int, degree: int) -> np.ndarray:
    """(n, degree + 1) Legendre polynomials at n pixel centres mapped to [-1, 1]."""
    t = (np.arange(n) + 0.5) / n * 2 - 1
    return np.stack([legendre.legval(t, np.eye(degree + 1)[k]) for k in range(degree + 1)], 1)


def smooth_pieces(depth: np.ndarray, K: tuple, crease_deg: float = 10.0, min_fraction: float = 0.02) -> np.ndarray:
    """(h, w) int labels (0: none) of the connected pieces of ``depth`` without a normal crease over
    ``crease_deg`` or a log-depth jump over 0.03 between neighbours, each at least ``min_fraction`` of the image."""
    h, w = depth.shape
    fx, fy, cx, cy = K
    d = cv2.GaussianBlur(depth.astype(np.float64), (0, 0), 1.0)
    v, u = np.mgrid[0:h, 0:w]
    X = np.stack([(u + 0.5 - cx) / fx * d, (v + 0.5 - cy) / fy * d, d], -1)
    n = np.cross(np.gradient(X, axis=1), np.gradient(X, axis=0))
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    logd = np.log(np.maximum(depth, 1e-6))
    cut = np.zeros((h, w), bool)
    for ax in (0, 1):
        bad = ((n * np.roll(n, -1, axis=ax)).sum(-1) < np.cos(np.deg2rad(crease_deg))) | (
            np.abs(logd - np.roll(logd, -1, axis=ax)) > 0.03)
        (bad.__setitem__(-1, False) if ax == 0 else bad.__setitem__((slice(None), -1), False))
        cut |= bad | np.roll(bad, 1, axis=ax)
    cut[[0, -1]] = cut[:, [0, -1]] = True
    k, labels = cv2.connectedComponents((~cut).astype(np.uint8), connectivity=4)
    keep = np.bincount(labels.ravel(), minlength=k) >= min_fraction * h * w
    keep[0] = False
    return (np.cumsum(keep) * keep)[labels]


def rectify(depth: np.ndarray, K: tuple, up: np.ndarray | None = None, pieces_from: np.ndarray | None = None,
            size: int = 64, degree: int = 4, sigma_r: float = 0.01, sigma_c: float = 0.1) -> np.ndarray:
    """``depth`` (H, W) times ``exp(c)``, the fitted correction (module docstring); ``K``: (fx, fy, cx, cy)
    pixels; ``up``: the world's up in the camera frame (OpenCV) or None; ``pieces_from``: segment this depth."""
    H, W = depth.shape
    h, w = max(8, round(H * size / max(H, W))), max(8, round(W * size / max(H, W)))
    Ks = (K[0] * w / W, K[1] * h / H, K[2] * w / W, K[3] * h / H)
    small = cv2.resize(depth.astype(np.float64), (w, h), interpolation=cv2.INTER_AREA)
    seg = small
    if pieces_from is not None:
        seg = cv2.resize(pieces_from.astype(np.float64), (w, h), interpolation=cv2.INTER_AREA)
    labels = smooth_pieces(seg, Ks)
    if labels.max() == 0:
        return depth
    v, u = np.nonzero(labels)
    Bu, Bv = legendre_basis(w, degree), legendre_basis(h, degree)
    B = (Bv[v][:, :, None] * Bu[u][:, None, :]).reshape(len(u), -1)
    rays = np.stack([(u + 0.5 - Ks[2]) / Ks[0], (v + 0.5 - Ks[3]) / Ks[1], np.ones(len(u))], 1)
    q = 1.0 / small[v, u]
    piece = labels[v, u] - 1
    if up is not None:
        up = np.asarray(up, np.float64) / np.linalg.norm(up)
        e1 = np.cross(up, [0.0, 0.0, 1.0] if abs(up[2]) < 0.9 else [1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(up, e1)
    columns = []
    for k in range(int(labels.max())):  # a plane's disparity: (n . ray) / distance, linear in its parameters
        sel = piece == k
        directions = np.eye(3)
        if up is not None:
            points = rays[sel] / q[sel, None]
            normal = np.linalg.svd(points - points.mean(0), full_matrices=False)[2][-1]
            angle = np.degrees(np.arccos(min(1.0, abs(float(normal @ up)))))
            directions = [up] if angle <= 20 else [e1, e2] if angle >= 70 else np.eye(3)
        for dvec in directions:
            col = np.zeros(len(u))
            col[sel] = (rays[sel] @ dvec) / q[sel]
            columns.append(col)
    P = np.stack(columns, 1)
    nb = B.shape[1]
    theta, keep = np.zeros(nb), np.ones(len(u))
    prior = np.r_[np.full(nb, 1.0 / sigma_c**2), np.zeros(P.shape[1])]
    prior[0] = 1e6  # the constant term (the scale) is the alignment's job
    for _ in range(4):  # Gauss-Newton on exp(-B theta) - P p / q = 0, trimming residuals over 3 robust sigma
        c0 = B @ theta
        e0 = np.exp(-c0)
        A = np.hstack([-(e0[:, None] * B), -P])
        rhs = -e0 * (1 + c0)
        Aw = A * (keep / sigma_r)[:, None]
        sol = np.linalg.solve(Aw.T @ Aw + np.diag(prior) + 1e-9 * np.eye(len(prior)), Aw.T @ (rhs * keep / sigma_r))
        theta = sol[:nb]
        r = A @ sol - rhs
        keep = (np.abs(r) <= 3 * max(1.4826 * np.median(np.abs(r)), 1e-6)).astype(float)
    field = legendre_basis(H, degree) @ theta.reshape(degree + 1, degree + 1) @ legendre_basis(W, degree).T
    return depth * np.exp(field)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=128)
    ap.add_argument("--views", type=int, default=6)
    args = ap.parse_args()
    res = args.resolution
    K = Intrinsics.from_fov(55.0, res, res)
    variants = {"predicted pieces": {}, "predicted pieces + gravity": {"gravity": True},
                "oracle pieces": {"oracle": True}, "oracle pieces + gravity": {"oracle": True, "gravity": True}}
    before, after = [], {name: [] for name in variants}
    t0 = time.perf_counter()
    for prompt in ROOM_TYPE_PROMPTS:
        for seed in (0, 1):
            room, gt = _world(prompt, seed)
            sampler = room_sampler(room)
            views = random_views_inside(sampler, n=args.views, intrinsics=K, seed=seed, avoid=room.mesh)
            for k, view in enumerate(views):
                liar = SyntheticDepth(room, SyntheticConfig(), seed=1000 * seed + k, renderer=gt)
                pred = liar.predict(np.zeros((res, res, 3), np.float32), view, np.zeros((res, res), np.float32))
                ref = gt.render(liar.frame.gt_view(view))
                truth = np.where(ref.mask, 10.0, ref.depth)
                before.append(affine_absrel(pred, ref.depth, ~ref.mask))
                up = view.world_to_camera[:3, :3] @ np.array([0.0, 1.0, 0.0])
                for name, v in variants.items():
                    rect = rectify(pred, (K.fx, K.fy, K.cx, K.cy), up if v.get("gravity") else None,
                                   truth if v.get("oracle") else None)
                    after[name].append(affine_absrel(rect, ref.depth, ~ref.mask))
    b = np.array(before)
    print(f"AbsRel after the best per-frame affine fit, realistic profile, {len(b)} views "
          f"({len(ROOM_TYPE_PROMPTS)} room types x 2 seeds x {args.views}), {res} px, {time.perf_counter() - t0:.0f} s")
    print("| variant | mean | median | frames made worse |\n|---|---|---|---|")
    print(f"| prediction as is | {b.mean():.2%} | {np.median(b):.2%} | |")
    for name, a in after.items():
        a = np.array(a)
        print(f"| rectified, {name} | {a.mean():.2%} | {np.median(a):.2%} | {np.mean(a > b):.0%} |")


if __name__ == "__main__":
    main()
