"""Image metrics: PSNR, SSIM and the novel-view comparison of a result's renders with a reference's.

Images are (H, W[, C]) arrays, float in [0, ``data_range``] (renders: (H, W, 3) float32 RGB in [0, 1]).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..camera import View
from ..method.render import Render
from .views import render_views

PSNR_CAP_DB = 100.0
"""Per-view PSNR is capped at this many dB before averaging (identical views would give inf)."""


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None, data_range: float = 1.0) -> float:
    """Peak signal-to-noise ratio 10·log10(range² / MSE) in dB of two images (H, W[, C]).

    ``mask`` (H, W) bool selects the pixels **compared** (True = compared). Identical images give inf.
    """
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"psnr: shapes differ, {a.shape} vs {b.shape}")
    diff2 = (a - b) ** 2
    if mask is not None:
        mask = np.asarray(mask, bool)
        if mask.shape != a.shape[:2]:
            raise ValueError(f"psnr: mask shape {mask.shape} does not match the image {a.shape[:2]}")
        if not mask.any():
            raise ValueError("psnr: the mask selects no pixel")
        diff2 = diff2[mask]
    mse = float(diff2.mean())
    return math.inf if mse == 0 else 10.0 * math.log10(data_range**2 / mse)


def ssim(a: np.ndarray, b: np.ndarray, data_range: float = 1.0, sigma: float = 1.5) -> float:
    """Structural similarity (Wang et al. 2004) with an 11 x 11 Gaussian window (σ = 1.5), K1 = 0.01,
    K2 = 0.03, averaged over the channels and over the pixels at least 5 pixels from the border (the
    convention of skimage's ``gaussian_weights=True``)."""
    import cv2

    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"ssim: shapes differ, {a.shape} vs {b.shape}")
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    radius = int(3.5 * sigma + 0.5)
    k = 2 * radius + 1
    if min(a.shape[:2]) < k:
        raise ValueError(f"ssim: images must be at least {k}x{k} pixels")

    def blur(x):
        out = cv2.GaussianBlur(x, (k, k), sigma, borderType=cv2.BORDER_REFLECT)
        return out.reshape(x.shape)

    C1, C2 = (0.01 * data_range) ** 2, (0.03 * data_range) ** 2
    mu_a, mu_b = blur(a), blur(b)
    saa = blur(a * a) - mu_a**2
    sbb = blur(b * b) - mu_b**2
    sab = blur(a * b) - mu_a * mu_b
    s = ((2 * mu_a * mu_b + C1) * (2 * sab + C2)) / ((mu_a**2 + mu_b**2 + C1) * (saa + sbb + C2))
    return float(s[radius:-radius, radius:-radius].mean())


def _novel_view_from_renders(pred: Sequence[Render], ref: Sequence[Render]) -> dict:
    ps, ss, dl = [], [], []
    for p, r in zip(pred, ref, strict=True):
        ps.append(min(psnr(p.rgb, r.rgb), PSNR_CAP_DB))
        ss.append(ssim(p.rgb, r.rgb))
        both = ~p.mask & ~r.mask
        if both.any():
            dl.append(float(np.abs(p.depth[both] - r.depth[both]).mean()))
    return {"psnr": float(np.mean(ps)), "ssim": float(np.mean(ss)),
            "depth_l1": float(np.mean(dl)) if dl else None, "n_views": len(ps)}


def novel_view_metrics(pred, ref, views: Sequence[View]) -> dict:
    """Mean PSNR (capped at 100 dB per view) and SSIM of renders of ``pred`` against renders of ``ref``
    (Mesh or MeshRenderer each) from ``views``, over whole images (holes render black), and the mean
    absolute depth difference ``depth_l1`` (metres) where both see a surface."""
    if not len(views):
        raise ValueError("novel_view_metrics needs at least one view")
    return _novel_view_from_renders(render_views(pred, views), render_views(ref, views))
