"""Depth alignment (§3.2 and supplement 'Effect of Depth Smoothing in Alignment').

All depths are (H, W) float z-depth in metres; masks (H, W) bool.

* ``least_squares`` (the paper): fit scale γ and shift β in disparity over the observed pixels,
  ``min ||m ⊙ (γ / d̂ + β − 1 / d)||²``, aligned depth ``(γ / d̂ + β)^-1``.
* ``harmonic`` (ours, selectable): the same global fit, then a smooth correction field ``c`` in disparity
  whose values at the observed pixels are the residual ``1/d − (γ/d̂ + β)`` and that is harmonic (Δc = 0)
  inside the new region — so the prediction meets the existing geometry at the mask border without a
  seam, and the correction fades smoothly into the region.

Both then blur the result with a 5x5 Gaussian in a band around the mask edge, and keep the rendered depth
where it was observed. Either fit can carry a ridge prior on the shift (``shift_prior``, see
:func:`fit_scale_shift`; the package default), which keeps a frame that sees only one distance from
turning the prediction's warp into a wrong scale.

``alignment.method`` names an entry of :data:`ALIGNMENT_METHODS` (``none``: the ablation without alignment);
:func:`register_alignment_method` adds one, e.g. an oracle fit (``bench/alignment_ceiling.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from ...config import AlignmentConfig
from ...registry import lookup, register
from . import _laplace

MIN_DISPARITY = 1e-3  # 1 / (1 km): keeps aligned depth finite and positive


@dataclass
class Alignment:
    depth: np.ndarray
    """(H, W) float32 aligned depth in metres, > 0 everywhere."""
    scale: float
    """γ."""
    shift: float
    """β in 1/m."""
    fitted: bool
    """False when too few pixels were observed to fit (the prediction was used as is)."""


def _inliers(residuals: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Residuals within 3 robust standard deviations (1.4826 · MAD of ``reference``) of zero."""
    mad = 1.4826 * np.median(np.abs(reference - np.median(reference)))
    return np.abs(residuals) <= max(3.0 * mad, 1e-9)


def _line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares ``(γ, β)`` of ``γ x + β ≈ y`` (1-D float64 arrays), in closed form about the means (as
    accurate as an SVD solve for two unknowns, at a fraction of its cost); the minimum-norm solution, as
    ``np.linalg.lstsq`` gives it, when every ``x`` is the same."""
    xm, ym = x.mean(), y.mean()
    dx = x - xm
    sxx = float(dx @ dx)
    if not sxx > 1e-12 * max(float(x @ x), 1e-300):  # (nearly) rank 1: lstsq's minimum-norm answer
        A = np.stack([x, np.ones(len(x))], 1)
        (gamma, beta), *_ = np.linalg.lstsq(A, y, rcond=None)
        return float(gamma), float(beta)
    gamma = float(dx @ (y - ym)) / sxx
    return gamma, float(ym - gamma * xm)


def fit_scale_shift(
    predicted: np.ndarray, rendered: np.ndarray, observed: np.ndarray, robust_iterations: int = 2,
    shift_prior: float = 0.0,
) -> tuple[float, float]:
    """Least-squares γ, β with ``γ / predicted + β ≈ 1 / rendered`` over ``observed`` pixels (Eq. 4).

    With ``robust_iterations > 0`` the fit is repeated that many times without the pixels whose residual
    exceeds 3 robust standard deviations (1.4826 · MAD) — rendered depth that belongs to another surface
    (a stretched face at an occlusion edge, a pinhole) then does not bend the fit.

    ``shift_prior`` κ > 0 then refines the fit with a ridge prior on the shift, in units of the mean: it
    minimises ``Σ (γ' x' + β' − y')² + N κ β'²`` with ``x' = x / mean(x)``, ``y' = y / mean(y)``. When
    the observed disparities span less than about ``sqrt(κ)`` of their mean (one wall at one distance),
    scale and shift are not separable and a plain fit extrapolates any warp of the prediction into a
    wrong scale; the prior then prefers a scale-only fit. With a wide span it barely changes the fit.
    """
    x = 1.0 / predicted[observed].astype(np.float64)
    y = 1.0 / rendered[observed].astype(np.float64)
    keep = np.ones(len(x), bool)
    for it in range(robust_iterations + 1):
        gamma, beta = _line_fit(x if it == 0 else x[keep], y if it == 0 else y[keep])
        if it == robust_iterations:
            break
        r = y - (gamma * x + beta)
        new_keep = _inliers(r, r[keep])
        if new_keep.sum() < max(10, 0.5 * len(x)) or (new_keep == keep).all():
            break
        keep = new_keep
    if shift_prior > 0:
        for _ in range(2):
            r = y - (gamma * x + beta)
            k = _inliers(r, r)
            if k.sum() < 10:
                break
            xm, ym = x[k].mean(), y[k].mean()
            xs, ys = x[k] / xm, y[k] / ym
            M = np.array([[xs @ xs, xs.sum()], [xs.sum(), k.sum() * (1.0 + shift_prior)]])
            g, b = np.linalg.solve(M, [xs @ ys, ys.sum()])
            gamma, beta = g * ym / xm, b * ym
    return float(gamma), float(beta)


def harmonic_correction(residual: np.ndarray, known: np.ndarray, region: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """Harmonic interpolation of ``residual`` from the ``known`` pixels into ``region`` (both (H, W) bool).

    Returns (H, W) float64 ``c`` with ``c = residual`` on ``known`` pixels, Δc = 0 (4-neighbour Laplacian,
    Neumann at the image border and at region pixels' other neighbours) on ``region`` pixels, 0 elsewhere:
    the solution of ``(L + eps I) c = b`` over the region's unknown pixels, ``b`` the sum of each pixel's known
    neighbours' residuals. ``eps`` pulls region components that touch no known pixel to 0 so the system is
    never singular (such a component is exactly 0, whatever ``eps``).

    Solved per 4-connected component (:mod:`text2room.method.depth._laplace`): small ones directly, large ones by
    multigrid-preconditioned conjugate gradients to ``max|b − A c| <= 1e-13 max|b|``. The result therefore
    differs from an exact solve by at most ``1e-13 max|b| / eps`` (``||A⁻¹||∞ <= 1 / eps``), i.e. 1e-7 ·
    max|b| at the default ``eps`` (about 4e-8 1/m for disparity residuals up to 0.1 1/m); on real frames the
    difference from scipy's ``spsolve`` is below 1e-12. Deterministic: serial kernels, the same bytes for the
    same input whatever the number of threads.
    """
    H, W = residual.shape
    c = np.zeros((H, W), np.float64)
    c[known] = residual[known]
    unknown = region & ~known
    if not unknown.any():
        return c
    _laplace.solve(c, known, unknown, eps)
    return c


def smooth_mask_edges(depth: np.ndarray, mask: np.ndarray, kernel: int = 5, band: int = 2) -> np.ndarray:
    """Blur ``depth`` with a ``kernel`` Gaussian at pixels of ``mask`` within ``band`` pixels of its edge."""
    if kernel <= 1 or band <= 0:
        return depth
    m8 = mask.astype(np.uint8)
    k = np.ones((2 * band + 1, 2 * band + 1), np.uint8)
    edge = (cv2.dilate(m8, k) > 0) & (cv2.erode(m8, k) == 0) & mask
    blurred = cv2.GaussianBlur(depth.astype(np.float32), (kernel, kernel), 0)
    return np.where(edge, blurred, depth)


@dataclass(frozen=True)
class AlignmentMethod:
    """An entry of :data:`ALIGNMENT_METHODS`."""

    fit: Callable | None
    """``fit(predicted, rendered, observed, shift_prior=κ) -> (γ, β)``: the disparity scale and shift that map
    the prediction onto the rendered depth at the ``observed`` pixels (as :func:`fit_scale_shift`). None: no
    alignment at all (the prediction is used as is and not smoothed)."""
    harmonic: bool = False
    """Then carry the fit's residual at the observed pixels into the new region (:func:`harmonic_correction`)."""


ALIGNMENT_METHODS: dict[str, AlignmentMethod] = {
    "harmonic": AlignmentMethod(fit_scale_shift, harmonic=True),
    "least_squares": AlignmentMethod(fit_scale_shift),
    "none": AlignmentMethod(None),
}
"""``alignment.method`` -> how the depth is aligned (see the module docstring)."""


def register_alignment_method(name: str, fit: Callable | None, *, harmonic: bool = False) -> None:
    """Make ``alignment.method = name`` align with ``fit`` (see :class:`AlignmentMethod`; ``harmonic``: with the
    harmonic correction after it). A name registered again replaces the earlier method."""
    register(ALIGNMENT_METHODS, name, AlignmentMethod(fit, harmonic), "alignment method")


PAPER_ALIGNMENT = AlignmentConfig(method="least_squares", shift_prior=0.0)
"""The settings :func:`align_depth` uses when given none: the paper's plain least-squares fit."""


def fit_observed(predicted: np.ndarray, rendered: np.ndarray, new_region: np.ndarray,
                 config: AlignmentConfig | None = None) -> tuple[float, float, bool]:
    """``(γ, β, fitted)``: the disparity scale and shift of ``config``'s alignment method (None:
    :data:`PAPER_ALIGNMENT`) that map ``predicted`` onto ``rendered`` at the observed pixels (``rendered > 0``
    outside ``new_region``; all (H, W), depths in metres). ``(1, 0, False)`` when the method fits nothing or
    fewer than ``min_observed_pixels`` are observed; a fit with γ <= 0 falls back to the median scale."""
    c = config if config is not None else PAPER_ALIGNMENT
    predicted = np.asarray(predicted, np.float64)
    rendered = np.asarray(rendered, np.float64)
    how = lookup(ALIGNMENT_METHODS, c.method, "alignment method")
    observed = (rendered > 0) & ~np.asarray(new_region, bool)
    fitted = how.fit is not None and int(observed.sum()) >= c.min_observed_pixels
    gamma, beta = (how.fit(predicted, rendered, observed, shift_prior=c.shift_prior)
                   if fitted and how.fit is not None else (1.0, 0.0))  # (fitted implies a fit)
    if fitted and gamma <= 0:  # a degenerate fit: fall back to scale only
        gamma, beta = float(np.median(predicted[observed] / rendered[observed])), 0.0
    return gamma, beta, fitted


def align_depth(
    predicted: np.ndarray,
    rendered: np.ndarray,
    new_region: np.ndarray,
    config: AlignmentConfig | None = None,
    **settings,
) -> Alignment:
    """Align a predicted depth map to the rendered one (the paper's predict-and-align, Eq. 3-4).

    ``predicted``: (H, W) > 0; ``rendered``: (H, W), 0 = unknown; ``new_region``: (H, W) bool, pixels whose
    depth comes from the prediction. Elsewhere, where ``rendered > 0``, the rendered depth is kept.
    ``config``: the ``alignment`` settings (None: :data:`PAPER_ALIGNMENT`); ``settings``: fields of it to
    replace, e.g. ``method="harmonic"`` (``shift_prior``: see :func:`fit_scale_shift`).
    """
    c = config if config is not None else PAPER_ALIGNMENT
    if settings:
        c = dataclasses.replace(c, **settings)
    predicted = np.asarray(predicted, np.float64)
    rendered = np.asarray(rendered, np.float64)
    new_region = np.asarray(new_region, bool)
    how = lookup(ALIGNMENT_METHODS, c.method, "alignment method")
    observed = (rendered > 0) & ~new_region
    gamma, beta, fitted = fit_observed(predicted, rendered, new_region, c)
    disparity = gamma / predicted + beta
    if fitted and how.harmonic:
        residual = np.zeros_like(disparity)
        residual[observed] = 1.0 / rendered[observed] - disparity[observed]
        # boundary: observed pixels next to the new region carry the residual inward
        ring = cv2.dilate(new_region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool) & observed
        disparity = disparity + harmonic_correction(residual, ring, new_region)
    aligned = 1.0 / np.maximum(disparity, MIN_DISPARITY)
    out = np.where(observed, rendered, aligned)
    if how.fit is not None:
        out = smooth_mask_edges(out, new_region, c.smooth_kernel, c.smooth_band)
    out = np.where(observed, rendered, out)
    return Alignment(out.astype(np.float32), gamma, beta, fitted)


def seam_error(depth: np.ndarray, rendered: np.ndarray, new_region: np.ndarray) -> float:
    """Median relative depth jump across the border of ``new_region``: over 4-neighbour pixel pairs with one
    pixel new and one observed (``rendered > 0``), ``|depth_new − rendered_observed| / rendered_observed``.
    NaN when the region has no observed neighbour."""
    jumps = []
    obs = (rendered > 0) & ~new_region
    for a, b in ((np.s_[:, 1:], np.s_[:, :-1]), (np.s_[:, :-1], np.s_[:, 1:]),
                 (np.s_[1:], np.s_[:-1]), (np.s_[:-1], np.s_[1:])):
        pair = new_region[a] & obs[b]
        if pair.any():
            r = rendered[b][pair]
            jumps.append(np.abs(depth[a][pair] - r) / r)
    return float(np.median(np.concatenate(jumps))) if jumps else float("nan")
