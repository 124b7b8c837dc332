"""The structure stage's per-frame correction (``structure.correct_frames``): a smooth log-depth field over the
image that holds a new frame's observed pixels on the mesh and moves its new pixels that see a known plane onto
it, before the frame is fused. Units: metres (z-depth, OpenCV camera)."""

from __future__ import annotations

import numpy as np

from ...geometry import camera_normals, jump_adjacent


def _interpolation_matrix(n_pixels: int, n_nodes: int) -> np.ndarray:
    """(n_pixels, n_nodes) linear interpolation weights of pixel centres between ``n_nodes`` nodes spread evenly
    from the first pixel's centre to the last's."""
    x = (np.arange(n_pixels) + 0.5) / n_pixels * (n_nodes - 1)
    i0 = np.clip(np.floor(x).astype(np.int64), 0, n_nodes - 2)
    f = x - i0
    M = np.zeros((n_pixels, n_nodes))
    M[np.arange(n_pixels), i0] = 1.0 - f
    M[np.arange(n_pixels), i0 + 1] = f
    return M


def _jump_free(dist: np.ndarray, max_jump: float) -> np.ndarray:
    """(H, W) bool: finite pixels none of whose finite 4-neighbours differs from it by more than ``max_jump`` in
    ``dist`` (a signed distance with NaN holes; :func:`~text2room.geometry.jump_adjacent`, as
    :func:`~text2room.method.fusion.consensus.depth_edges` marks jumps)."""
    return np.isfinite(dist) & ~jump_adjacent(dist, max_jump)


def plane_targets(depth: np.ndarray, rendered: np.ndarray, new_region: np.ndarray, view, planes: list,
                  cfg) -> tuple[np.ndarray, np.ndarray]:
    """Which new pixels see a known plane, and where on it: ``(owner (H, W) int, -1: none; z-depth (H, W) of
    the owner plane along the pixel's ray, metres)``.

    A new pixel (``new_region``) is a candidate of a plane if its point (``depth``, z-depth in metres, OpenCV
    camera of ``view``) lies within ``cfg.capture`` of the plane, and its depth within a factor
    exp(``cfg.frame_capture``) of where its ray meets the plane, with a normal (of the 5x5-blurred depth) within
    ``cfg.normal_deg`` of the plane's. The candidates of a plane are cut where two neighbours' distances to it
    differ by more than ``cfg.max_jump`` (a wardrobe in front of a wall is a jump, a bent wall is not), and a
    connected piece is kept only if it reaches observed pixels (``rendered`` > 0 outside ``new_region``) that
    lie on the plane within its ``seed_tolerance``: the new part of a surface the mesh already has on the plane.
    Each pixel goes to its nearest kept plane."""
    import cv2

    from ...camera import camera_rays

    H, W = depth.shape
    rays = camera_rays(view.intrinsics)
    c2w = view.camera_to_world
    R, C = c2w[:3, :3], c2w[:3, 3]
    observed = (rendered > 0) & ~new_region
    z = np.where(observed, rendered, depth).astype(np.float64)  # the frame as fused: the mesh where observed
    zb = cv2.blur(z, (5, 5))
    Pc = rays * zb[..., None]
    Nw = camera_normals(Pc) @ R.T
    Xw = (rays * z[..., None]) @ R.T + C
    Xb = Pc @ R.T + C
    cos_n = np.cos(np.radians(cfg.normal_deg))
    min_pixels = max(16, int(cfg.frame_min_fraction * H * W))
    owner = np.full((H, W), -1)
    best = np.full((H, W), np.inf)
    target = np.zeros((H, W))
    valid = z > 0
    for j, p in enumerate(planes):
        n = np.asarray(p.normal, np.float64)
        if cfg.frame_planes == "horizontal" and abs(n[1]) < np.cos(np.radians(cfg.gravity_snap_deg)):
            continue
        dist = Xw @ n - p.offset
        facing = (Nw @ n >= cos_n) & valid
        cand = facing & (np.abs(dist) <= cfg.capture)
        if not (cand & new_region).any():
            continue
        db = np.where(cand, Xb @ n - p.offset, np.nan)
        grow = cand & _jump_free(db, cfg.max_jump)
        n_lab, labels = cv2.connectedComponents(grow.astype(np.uint8), connectivity=4)
        seeds = grow & observed & (np.abs(dist) <= p.seed_tolerance)
        counts_new = np.bincount(labels[grow & new_region], minlength=n_lab)
        counts_seed = np.bincount(labels[seeds], minlength=n_lab)
        keep = (counts_new >= min_pixels) & (counts_seed >= min_pixels)
        keep[0] = False
        mine = keep[labels] & new_region & grow & (np.abs(dist) < best)
        if not mine.any():
            continue
        denom = rays @ (R.T @ n)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (p.offset - n @ C) / np.where(np.abs(denom) > 1e-9, denom, np.nan)
            # near the plane, and along the ray too (a ray that grazes the plane meets it far away)
            mine &= np.isfinite(t) & (t > 0) & (np.abs(np.log(t / np.maximum(z, 1e-9))) <= cfg.frame_capture)
        owner[mine], best[mine], target[mine] = j, np.abs(dist[mine]), t[mine]
    return owner, target


def correct_frame(aligned: np.ndarray, rendered: np.ndarray, new_region: np.ndarray, view, planes: list,
                  cfg) -> tuple[np.ndarray, dict]:
    """A frame's depth corrected to the known structure before it is fused (the per-frame half of the stage).

    ``aligned``: (H, W) the frame's prediction after its least-squares fit (z-depth, metres, > 0 where valid);
    ``rendered``: (H, W) the mesh's depth, 0 = unknown; ``new_region``: (H, W) bool. A smooth correction c of
    log-depth on a ``cfg.frame_grid`` x ``cfg.frame_grid`` grid of nodes over the image (bilinear), fitted by
    least squares with a membrane term (``cfg.frame_smoothness``), holds the observed pixels on the mesh
    (c = log rendered - log aligned) and moves the new pixels that see a known plane (:func:`plane_targets`) onto
    it; one refit drops the constraints whose residual exceeds three median absolute residuals. The returned depth
    is ``aligned · exp(c)`` everywhere: the furniture of the frame moves with its walls. Unchanged when no new
    pixel sees a plane. Returns the depth and figures (captured pixels, median |c| over the new pixels)."""
    H, W = aligned.shape
    observed = (rendered > 0) & ~new_region & (aligned > 0)
    owner, target = plane_targets(aligned, rendered, new_region, view, planes, cfg)
    on_plane = owner >= 0
    figures = {"pixels": int(on_plane.sum()), "median_log_correction": 0.0}
    if not on_plane.any():
        return aligned, figures
    la = np.log(np.maximum(aligned, 1e-6))
    b_full = np.zeros((H, W))
    b_full[observed] = np.log(rendered[observed]) - la[observed]
    b_full[on_plane] = np.log(target[on_plane]) - la[on_plane]
    s = max(1, min(H, W) // 128)  # constraints on a grid of every s-th pixel: at most about 128 x 128
    sub = np.zeros((H, W), bool)
    sub[::s, ::s] = True
    observed, on_plane = observed & sub, on_plane & sub
    if not on_plane.any():
        return aligned, figures
    use = observed | on_plane
    # each constraint type weighs about as much as the other in every node: w = 1 / (its count in the node)
    g = cfg.frame_grid
    cell = (np.minimum((np.arange(H) * g) // H, g - 1)[:, None] * g + np.minimum((np.arange(W) * g) // W, g - 1))
    w_full = np.zeros((H, W))
    for kind in (observed, on_plane):
        cnt = np.bincount(cell[kind], minlength=g * g).astype(np.float64)
        w_full[kind] = 1.0 / cnt[cell[kind]]
    My, Mx = _interpolation_matrix(H, g), _interpolation_matrix(W, g)
    ii, jj = np.nonzero(use)
    A = (My[ii][:, :, None] * Mx[jj][:, None, :]).reshape(len(ii), g * g)
    b, w = b_full[ii, jj], w_full[ii, jj]
    grid = np.arange(g * g).reshape(g, g)
    e = np.concatenate([np.c_[grid[:, :-1].ravel(), grid[:, 1:].ravel()], np.c_[grid[:-1].ravel(), grid[1:].ravel()]])
    L = np.zeros((len(e), g * g))
    L[np.arange(len(e)), e[:, 0]], L[np.arange(len(e)), e[:, 1]] = 1.0, -1.0
    reg = cfg.frame_smoothness * (L.T @ L) + 1e-4 * np.eye(g * g)
    keep = np.ones(len(b), bool)
    for _ in range(2):
        Aw = A[keep] * w[keep, None]
        c = np.linalg.solve(A[keep].T @ Aw + reg, Aw.T @ b[keep])
        r = np.abs(A @ c - b)
        keep = r <= max(3.0 * float(np.median(r[keep])), 0.01)
    field = My @ c.reshape(g, g) @ Mx.T
    out = np.where(aligned > 0, aligned * np.exp(field), aligned)
    figures["median_log_correction"] = float(np.median(np.abs(field[new_region]))) if new_region.any() else 0.0
    return out.astype(aligned.dtype), figures
