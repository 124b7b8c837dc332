"""One sheet per surface (``structure.denoise``): a frame's predicted depth filtered, edge-preserving, before it
is aligned and fused.

A depth map is triangulated at pixel resolution, so per-pixel noise becomes a surface crumpled at the scale of a
pixel: at 512² a relative noise of 0.74 % (a 2 cm jitter at 3 m between pixels 6 mm apart) makes a wall's surface
about 4.7 times its area, and its vertex normals point anywhere, which is what the plane detection and the
pinning read. A bilateral filter in log-depth (its range is relative, like the noise and like the edges it must
keep) flattens the jitter and leaves the depth edges between furniture and wall (10 % and more) where they are.
A model whose output is already smooth is barely changed: with ``sigmas`` the range is set from the frame's own
noise (:func:`noise_level`), so that a noiseless prediction is not filtered at all and a less noisy one less.

Units: z-depth in metres; ``range_`` in log-depth (0.03: 3 %).
"""

from __future__ import annotations

import numpy as np

LAPLACIAN = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
"""Immerkær's noise mask: the difference of two Laplacians, blind to a linear ramp; its L2 norm is 6."""


MIN_REGION = 0.01
"""A region given to :func:`noise_level` counts only if it holds this fraction of the map's pixels; else the whole
map does."""


def noise_level(depth: np.ndarray, region: np.ndarray | None = None) -> float:
    """The per-pixel noise of ``depth`` ((H, W) z-depth, > 0 where valid) as a standard deviation of its log (0.0074:
    0.74 %): the median absolute response to :data:`LAPLACIAN` over the valid pixels whose 3x3 neighbourhood is
    valid, times 1.4826 (a Gaussian's MAD) / 6 (Immerkær 1996, made robust: depth edges and the curvature of a
    plane's log-depth are a minority of pixels). 0 for a smooth map. With ``region`` ((H, W) bool, e.g. the pixels a
    frame adds) over its pixels only, if they are :data:`MIN_REGION` of the map or more: a depth-completion model
    reproduces the known depth smoothly and is noisy only where it is new, and a median over the whole frame would
    then say that it has no noise."""
    import cv2

    depth = np.asarray(depth)
    valid = depth > 0
    inner = cv2.erode(valid.astype(np.uint8), np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                      borderValue=0).astype(bool)
    if region is not None:
        own = inner & np.asarray(region, bool)
        if own.sum() >= MIN_REGION * depth.size:
            inner = own
    if not inner.any():
        return 0.0
    log = np.log(np.where(valid, depth, 1.0)).astype(np.float32)
    response = cv2.filter2D(log, -1, LAPLACIAN, borderType=cv2.BORDER_REFLECT)
    return float(1.4826 * np.median(np.abs(response[inner])) / 6.0)


def denoise_depth(depth: np.ndarray, kernel: int, range_: float, sigmas: float = 0.0,
                  region: np.ndarray | None = None) -> np.ndarray:
    """``depth`` ((H, W) z-depth in metres, > 0 where valid) through a ``kernel`` x ``kernel`` bilateral filter of
    its log (range sigma ``range_``, or with ``sigmas`` > 0 the smaller of ``range_`` and ``sigmas`` times the
    map's :func:`noise_level`, over ``region`` where given; space sigma ``kernel / 4`` pixels), in the input's
    dtype; pixels <= 0 stay as they
    are (and do not take part: they are filled from their valid neighbours first). ``kernel`` < 3 or a range <= 0
    (a noiseless map with ``sigmas``): ``depth`` unchanged."""
    depth = np.asarray(depth)
    if kernel < 3 or range_ <= 0:
        return depth
    import cv2

    valid = depth > 0
    if not valid.any():
        return depth
    if sigmas > 0:
        range_ = min(range_, sigmas * noise_level(depth, region))
        if range_ <= 0:
            return depth
    log = np.log(np.where(valid, depth, 1.0)).astype(np.float32)
    if not valid.all():  # invalid pixels take their nearest valid neighbour's value, so they pull nothing
        idx = np.asarray(cv2.distanceTransformWithLabels((~valid).astype(np.uint8), cv2.DIST_L2, 5,
                                                         labelType=cv2.DIST_LABEL_PIXEL)[1], np.int64)
        src = np.zeros(int(idx.max()) + 1, np.float32)
        src[idx[valid]] = log[valid]
        log = src[idx]
    out = np.exp(cv2.bilateralFilter(log, int(kernel), float(range_), kernel / 4.0).astype(np.float64))
    return np.where(valid, out, depth).astype(depth.dtype)
