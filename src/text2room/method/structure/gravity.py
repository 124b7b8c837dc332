"""Gravity planes (``structure.gravity``): each new frame's depth scale and shift pinned to the floor and the flat
ceiling, one horizontal plane each for the whole scene.

Per-frame alignment fits a frame's disparity scale and shift to the mesh where the frame overlaps it; the new part
of the frame then extrapolates with that fit, and the fits of a trajectory chain: a frame's error of scale
becomes the mesh the next frame is fitted to. The floor is one horizontal plane (world +y is up and the
trajectories are level), seen by almost every frame near its own camera: its height, fixed once, pins every
frame's scale and shift independently of the chain. Likewise a flat ceiling. Nothing assumes walls, right angles
or a box: a sloped or gabled ceiling is not horizontal and is not used (only the floor then), and a frame that
sees neither keeps its fit.

* :func:`gravity_heights`: the floor and the ceiling heights (world y, metres) seen by a frame: the lowest
  up-facing and the highest down-facing horizontal surface with enough support (a bed or a table top is a higher
  up-facing surface than the floor, so the lowest one is the floor; a small one with something seen below it is
  furniture, not the floor).
* :func:`gravity_fit`: the disparity scale and shift that move a frame's new pixels on the floor and the ceiling
  onto those heights (robust least squares), applied to its whole new region: its walls and furniture move with
  its floor.

Units: metres; z-depth along the OpenCV camera's +z; world +y up.
"""

from __future__ import annotations

import numpy as np

from ...camera import camera_rays, pixel_grid
from ...geometry import camera_normals

FLOOR, CEILING = "floor", "ceiling"
SKIRTING = 0.15
"""m: :func:`contact_views` fits a wall's plane above this height over the floor (below it under a ceiling):
skirting boards and crown mouldings are 7-15 cm high (the synthetic rooms' boards: 8 cm high, 1.5 cm deep)."""


def oriented_points(depth: np.ndarray, view, stride: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of a z-depth map ((H, W), metres, OpenCV camera of ``view``) at every ``stride``-th pixel of each row and
    column (from ``stride // 2``: the pixels ``depth[stride // 2::stride, stride // 2::stride]``): their world
    points (h, w, 3), unit world normals towards the camera (of the 5x5-blurred depth; (h, w, 3)) and each
    pixel's ray's world y per unit of z-depth (h, w)."""
    import cv2

    k = int(stride)
    z = np.asarray(depth, np.float64)[k // 2::k, k // 2::k]
    rays = camera_rays(view.intrinsics, k)
    c2w = view.camera_to_world
    R, C = c2w[:3, :3], c2w[:3, 3]
    nc = camera_normals(rays * cv2.blur(z, (5, 5))[..., None])
    rays_w = rays @ R.T
    return rays_w * z[..., None] + C, nc @ R.T, rays_w[..., 1]


def gravity_stride(shape: tuple, pixels: int) -> int:
    """The stride of :func:`oriented_points` that keeps at least ``pixels`` pixels along the shorter side of an
    image of ``shape`` (1 up to twice that)."""
    return max(1, min(shape[:2]) // max(1, int(pixels)))


def level_areas(points: tuple, view, stride: int = 1) -> np.ndarray:
    """(h, w) world area (m²) that each pixel of :func:`oriented_points` (at ``stride``) covers on a level surface
    through its point: its footprint ``k² z² cos(a) / (fx fy cos(t))``, ``a`` the ray's angle to the optical axis,
    ``t`` its angle to the vertical (grazing rays capped at 87 degrees). The vertical, not the pixel's normal: at
    an edge the normals of the blurred depth tilt, and a tilted normal would count a sliver as a large area."""
    P = points[0]
    K, c2w = view.intrinsics, view.camera_to_world
    d = P - c2w[:3, 3]
    r = np.maximum(np.linalg.norm(d, axis=-1), 1e-12)
    z = d @ c2w[:3, 2]
    cos_t = np.maximum(np.abs(d[..., 1]) / r, 0.05)
    return stride ** 2 * z ** 2 * (z / r) / (K.fx * K.fy * cos_t)


def gravity_heights(points: tuple, region: np.ndarray, view, cfg, *, stride: int = 1) -> dict[str, float]:
    """The heights (world y, metres) of the floor and of a flat ceiling that a frame shows within ``region``
    ((h, w) bool over the same pixels as ``points``, the frame's :func:`oriented_points`), as
    ``{"floor": y, "ceiling": y}`` with the ones it shows.

    Pixels whose normal lies within ``cfg.gravity_normal_deg`` of up (below the camera) or down (above it) vote for
    their height in bins of ``cfg.gravity_bin`` m; a surface is a peak of the votes of at least
    ``cfg.gravity_min_fraction`` of the frame's pixels. The floor is the lowest such peak, the ceiling the highest;
    its height is the median of the votes within one bin of the peak. Nothing is seen below a floor: if half that
    many of the frame's pixels (any normal) lie more than ``cfg.gravity_window / 2`` below the lowest peak and its
    pixels cover less than ``cfg.min_area`` m² (:func:`level_areas`, its mask eroded by two pixels), it is
    furniture and the frame shows no floor (a frame that sees a sofa and no floor: the seat is its lowest level
    surface, and the seat's front goes on down). A large one, a bed's top, is kept: until enough frames have seen
    the floor, frames pin to it, a level plane as well (:func:`estimate_heights`). The ceiling has no such test.
    Either surface must be level: the least-squares plane through its pixels within ``cfg.gravity_window`` of its
    height lies within ``cfg.gravity_snap_deg`` of horizontal (a sloped ceiling that the normals' tolerance lets
    in is not). ``stride``: that of ``points``."""
    import cv2

    P, N, _ = points
    cy = float(view.center[1])
    c = np.cos(np.radians(cfg.gravity_normal_deg))
    need = max(cfg.gravity_min_fraction * region.size, 3)
    out: dict[str, float] = {}
    for key, sign in ((FLOOR, 1.0), (CEILING, -1.0)):
        sel = region & (sign * N[..., 1] > c) & (sign * (cy - P[..., 1]) > 0)
        y = P[..., 1][sel]
        if len(y) < need:
            continue
        b = cfg.gravity_bin
        idx = np.floor(y / b).astype(np.int64)
        lo = idx.min()
        counts = np.bincount(idx - lo)
        support = counts + np.concatenate([[0], counts[:-1]]) + np.concatenate([counts[1:], [0]])  # 3 bins
        peaks = np.flatnonzero((support >= need) & (support >= np.maximum(
            np.concatenate([[0], support[:-1]]), np.concatenate([support[1:], [0]]))))
        if len(peaks) == 0:
            continue
        k = peaks[0] if sign > 0 else peaks[-1]  # the floor: the lowest; the ceiling: the highest
        near = np.abs(idx - lo - k) <= 1  # the surface's votes (of the pixels ``sel``)
        h = float(np.median(y[near]))
        # nothing is seen below the floor: a sofa's seat in a frame that sees no floor is the lowest level surface,
        # but its front goes on down below it
        if sign > 0 and np.count_nonzero(P[..., 1][region] < h - cfg.gravity_window / 2) > need / 2:
            surface = sel.copy()
            surface[sel] = near
            # eroded by the normals' 5x5 blur: the slivers at depth edges, whose blurred normals tilt, are no area
            surface = cv2.erode(surface.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
            if level_areas(points, view, stride)[surface].sum() < cfg.min_area:
                continue
        # level, not a slope that the normals' tolerance let in (a 16-degree attic ceiling spans 0.6 m of height
        # over 2 m of the window)
        band = np.abs(y - h) < cfg.gravity_window
        Pb = P[sel][band]
        if len(Pb) < 3:
            continue
        A = np.stack([Pb[:, 0], Pb[:, 2], np.ones(len(Pb))], 1)
        (a, b, _), *_ = np.linalg.lstsq(A, Pb[:, 1], rcond=None)
        if np.degrees(np.arctan(np.hypot(a, b))) <= cfg.gravity_snap_deg:
            out[key] = h
    return out


def estimate_heights(observations: dict, window: float, min_frames: int) -> dict[str, float]:
    """The scene's floor and ceiling heights from every frame's :func:`gravity_heights` so far
    (``observations``: ``{"floor": [y, ...], "ceiling": [...]}``, world y in metres, one per frame that saw it).

    Each frame's depth errs smoothly and on its own, so a frame's view of the floor is off by its own error; the
    median of many frames' views is not. The views are split into clusters where two sorted neighbours lie more
    than ``window / 2`` apart; the floor is the median of the lowest cluster of at least ``min_frames`` views
    (a bed's or a table's top, seen by a frame that saw no floor, is a higher cluster), the ceiling of the
    highest. Surfaces with no such cluster are left out."""
    out: dict[str, float] = {}
    for key, sign in ((FLOOR, 1.0), (CEILING, -1.0)):
        ys = np.sort(np.asarray(observations.get(key, ()), np.float64))
        if len(ys) < min_frames:
            continue
        cuts = np.flatnonzero(np.diff(ys) > window / 2) + 1
        clusters = [c for c in np.split(ys, cuts) if len(c) >= min_frames]
        if clusters:
            out[key] = float(np.median(clusters[0] if sign > 0 else clusters[-1]))
    return out


def gravity_fit(depth: np.ndarray, points: tuple, new_region: np.ndarray, view, heights: dict, cfg, *,
                stride: int = 1) -> tuple[np.ndarray, dict]:
    """``(depth', figures)``: ``depth`` ((H, W) z-depth in metres, the frame as aligned) with its ``new_region``
    moved by the disparity scale and shift ``1/z' = s/z + t`` that puts its new floor and ceiling pixels onto
    ``heights`` (:func:`estimate_heights`, world y); outside the new region it is unchanged. ``points``:
    ``depth``'s :func:`oriented_points` at ``stride``, the pixels the fit looks at.

    A new pixel is on the floor (ceiling) if its normal lies within ``cfg.gravity_normal_deg`` of up (down), its ray
    goes down (up) and its point lies within ``cfg.gravity_window`` m of the height; its target is where its ray
    meets that height. ``(s, t)`` is the least-squares fit in disparity over them, refitted once without the
    pixels whose residual is over three median absolute residuals (a rug, a bed's top caught in the window); with
    ``cfg.gravity_ramp`` it is blended in from the seam with the observed pixels (:attr:`~text2room.config.
    StructureConfig.gravity_ramp`). Too
    few pixels (``cfg.gravity_fit_fraction`` of those looked at) or a fit with ``s`` outside [0.5, 2]: the depth
    is returned unchanged. ``figures``: ``{"pixels": used, "scale": s, "shift": t}``."""
    P, N, ry = points
    k, s0 = int(stride), int(stride) // 2
    new_seen = np.asarray(new_region, bool)[s0::k, s0::k]
    cy = float(view.center[1])
    c = np.cos(np.radians(cfg.gravity_normal_deg))
    target = np.zeros(ry.shape)
    for key, sign in ((FLOOR, 1.0), (CEILING, -1.0)):
        if key not in heights:
            continue
        h = heights[key]
        sel = new_seen & (sign * N[..., 1] > c) & (sign * ry < -1e-6) & (np.abs(P[..., 1] - h) < cfg.gravity_window)
        target[sel] = (h - cy) / ry[sel]
    use = target > 0
    none = {"pixels": 0, "scale": 1.0, "shift": 0.0}
    need = max(cfg.gravity_fit_fraction * ry.size, 3)
    if use.sum() < need:
        return depth, none
    z_seen = np.asarray(depth, np.float64)[s0::k, s0::k]
    x, y = 1.0 / z_seen[use], 1.0 / target[use]
    keep = np.ones(len(x), bool)
    s = t = 0.0
    for _ in range(2):
        if keep.sum() < need:
            break
        A = np.stack([x[keep], np.ones(int(keep.sum()))], 1)
        (s, t), *_ = np.linalg.lstsq(A, y[keep], rcond=None)
        r = np.abs(s * x + t - y)
        keep = r <= 3.0 * max(float(np.median(r[keep])), 1e-9)
    if not (0.5 <= s <= 2.0) or keep.sum() < need:
        return depth, none
    z = np.asarray(depth, np.float64)
    disparity = s / z + t
    ramp = cfg.gravity_ramp * z.shape[1]
    if ramp > 0:  # from the seam (weight 0) to the full pin ``ramp`` pixels into the new region
        import cv2

        away = cv2.distanceTransform(np.asarray(new_region, np.uint8), cv2.DIST_L2, 5)
        w = np.minimum(away.astype(np.float64) / ramp, 1.0)
        disparity = (1.0 - w) / z + w * disparity
    moved = 1.0 / np.maximum(disparity, 1e-3)
    out = np.where(new_region, moved, z).astype(np.asarray(depth).dtype)
    return out, {"pixels": int(keep.sum()), "scale": float(s), "shift": float(t)}


def wall_views(raw: np.ndarray, points: tuple, observed: np.ndarray, view, planes: list, cfg, *,
               floor_y: float | None = None, ceiling_y: float | None = None, stride: int = 1) -> list[list[float]]:
    """A frame's own views of the known planes that are not level (walls at any angle, sloped ceilings), each as
    :data:`ROW` numbers ``[nx, ny, nz, d_mesh, d_frame, level_y, slope, level, Cx, Cy, Cz, ax, az, bx, bz]``: the
    plane (unit normal n into the room, its offset ``d_mesh`` as the mesh has it now), the offset n · x that the
    frame's own prediction gives it (metres) and, for a view from a wall's foot, the height of the level it was
    taken with (world y), how ``d_frame`` moves per metre of that height, which level (+1 the floor, -1 a flat
    ceiling), the camera's centre and the (x, z) of the two outermost feet; zeros after ``d_frame`` for the other
    gauges.

    With ``cfg.wall_gauge`` 'contact' (the default) they are the views from the walls' feet,
    :func:`contact_views`'s (``observed`` is not used; ``ceiling_y``: a flat ceiling's height). Otherwise: the
    frame's aligned depth is fitted to the mesh with a scale and a shift in disparity, and the shift bends its
    walls towards the mesh's. Its raw prediction (``raw``, (H, W) z-depth before its alignment) is scaled about the
    camera by one number only, so its proportions stay its own: ``cfg.wall_gauge`` 'observed', the
    median ratio of the mesh's depth to the raw one at the frame's observed pixels; 'floor', the ratio that puts its
    floor pixels at ``floor_y`` (the camera's height above the floor: pixels of the aligned depth within
    ``cfg.gravity_window`` of it, normal within ``cfg.gravity_normal_deg`` of up, at least
    ``cfg.gravity_fit_fraction`` of them). A plane is seen at the ``observed`` pixels ((h, w) bool over ``points``,
    the aligned depth's :func:`oriented_points` at ``stride``: there, the mesh) within ``cfg.inlier_distance`` of it
    with a normal within ``cfg.normal_deg`` of its own, at least ``cfg.wall_min_fraction`` of the pixels looked at.
    A scale outside [0.5, 2] gives no views."""
    if cfg.wall_gauge == "contact":
        return contact_views(raw, points, view, planes, cfg, floor_y=floor_y, ceiling_y=ceiling_y, stride=stride)
    P, N, _ = points
    k, s0 = int(stride), int(stride) // 2
    c2w = np.asarray(view.camera_to_world, np.float64)
    R, C = c2w[:3, :3], c2w[:3, 3]
    z_raw = np.asarray(raw, np.float64)[s0::k, s0::k]
    rays_w = camera_rays(view.intrinsics, k) @ R.T  # world ray per unit of z-depth
    if cfg.wall_gauge == "floor":
        if floor_y is None:
            return []
        on_floor = (N[..., 1] > np.cos(np.radians(cfg.gravity_normal_deg))) & (P[..., 1] < C[1]) & \
            (np.abs(P[..., 1] - floor_y) < cfg.gravity_window)
        y_raw = rays_w[..., 1] * z_raw  # the raw point's height over the camera
        ok = on_floor & (y_raw < -1e-6)
        if ok.sum() < max(cfg.gravity_fit_fraction * ok.size, 3):
            return []
        s = float(np.median((floor_y - C[1]) / y_raw[ok]))
    else:
        z_mesh = (P - C) @ R[:, 2]
        ok = observed & (z_raw > 0) & (z_mesh > 0)
        if ok.sum() < 3:
            return []
        s = float(np.median(z_mesh[ok] / z_raw[ok]))
    if not 0.5 <= s <= 2.0:
        return []
    X = C + rays_w * (s * z_raw)[..., None]
    need = max(cfg.wall_min_fraction * observed.size, 3)
    c_normal = np.cos(np.radians(cfg.normal_deg))
    c_level = np.cos(np.radians(cfg.gravity_snap_deg))
    out = []
    for pl in planes:
        n = np.asarray(pl.normal, np.float64)
        if abs(n[1]) >= c_level:  # the floor and flat ceilings: gravity's
            continue
        on = observed & (np.abs(P @ n - pl.offset) < cfg.inlier_distance) & (N @ n > c_normal)
        if on.sum() >= need:
            out.append([float(n[0]), float(n[1]), float(n[2]), float(pl.offset), float(np.median(X[on] @ n)),
                        *[0.0] * (ROW - 5)])
    return out


def contact_views(raw: np.ndarray, points: tuple, view, planes: list, cfg, *, floor_y: float | None,
                  ceiling_y: float | None = None, stride: int = 1) -> list[list[float]]:
    """A frame's views of the known walls (planes that are not level) from where they meet the floor and a flat
    ceiling, as :func:`wall_views` gives them (:data:`ROW` numbers each, metres), one per plane and level.

    Where a wall meets the floor, the crease is a line in the image, and an error of the prediction's scale and
    shift in disparity moves the depths but not where in the image the crease lies (a smooth bend moves it
    little). The ray through the crease meets the floor's plane (world y = ``floor_y``; the pose is known) at the
    wall's foot: that point is on the wall whatever the prediction's scale, so the wall's offset n · x is measured
    without the frame's scale, as a room's layout is read from its floor-wall boundary and the camera's height.
    Likewise under a flat ceiling at ``ceiling_y``.

    A pixel shows the wall if the *raw* prediction's normal there (``raw``: (H, W) z-depth before the alignment; at
    observed pixels the aligned depth is the mesh, whose crease is where the mesh has the wall) lies within
    ``cfg.normal_deg`` of the plane's and the aligned point (``points``: :func:`oriented_points` of the aligned
    depth at ``stride``) within ``cfg.max_jump`` of the plane (the plane is fitted to the mesh; a door set back in
    its frame, a wardrobe's front are a jump from it, as :func:`capture_sheet` has it); the floor, if the raw normal
    lies within ``cfg.gravity_normal_deg`` of up and the aligned point within ``cfg.gravity_window`` of ``floor_y``.
    A crease is a wall pixel with a floor pixel below it in its column (a ceiling pixel above it) within 5 of the
    pixels looked at (the normals' 5x5 blur) and nothing of either in between. The crease's image line is where the
    two planes' raw disparities meet: a plane's disparity is affine in the pixel coordinates, so one affine fit to
    the wall's pixels (more than :data:`SKIRTING` over the floor) and one to the floor's within 16 rows of the
    creases, each refitted once without the residuals over three medians, give the line, free of the prediction's
    scale and shift, of the normals' blur and of a skirting board's front. The wall's pixels count down to
    ``cfg.gravity_window`` below the floor's height (above a ceiling's), so that a height taken too high does not
    hide the crease. A plane is viewed from a level at 5 % of the image's columns or more; that view is the median
    offset of the line's feet at those columns, with the median of their slopes (n · r) / r_y, the ray's run along
    n per metre of drop: the foot moves along the ray with the level's height (:func:`crease_heights`)."""
    if floor_y is None and ceiling_y is None:
        return []
    import cv2

    P = points[0]
    k, s0 = int(stride), int(stride) // 2
    c2w = np.asarray(view.camera_to_world, np.float64)
    C = c2w[:3, 3]
    z_raw = np.asarray(raw, np.float64)[s0::k, s0::k]
    disparity = 1.0 / np.maximum(z_raw, 1e-6)
    Nr = oriented_points(raw, view, k)[1]
    rays_w = camera_rays(view.intrinsics, k) @ c2w[:3, :3].T
    u, v = pixel_grid(view.intrinsics, k)
    K = view.intrinsics
    gap, band = 5, 16  # in the pixels looked at: the normals are of the depth blurred 5x5 at ``stride``
    need = max(3, int(np.ceil(0.05 * P.shape[1])))
    c_normal = np.cos(np.radians(cfg.normal_deg))
    c_level = np.cos(np.radians(cfg.gravity_snap_deg))
    c_up = np.cos(np.radians(cfg.gravity_normal_deg))
    ok = z_raw > 0
    levels = []  # (height, its pixels, +1: below the wall in the image / -1: above)
    if floor_y is not None:
        levels.append((floor_y, ok & (Nr[..., 1] > c_up) & (np.abs(P[..., 1] - floor_y) < cfg.gravity_window)
                       & (rays_w[..., 1] < -1e-6), 1))
    if ceiling_y is not None:
        levels.append((ceiling_y, ok & (-Nr[..., 1] > c_up) & (np.abs(P[..., 1] - ceiling_y) < cfg.gravity_window)
                       & (rays_w[..., 1] > 1e-6), -1))
    kernel = np.ones((2 * band + 1, 1), np.uint8)  # rows within ``band`` of a crease, in its column

    def affine(sel):  # one refit without residuals over three medians: a board, a rug, a piece before the wall
        A = np.stack([np.ones(int(sel.sum())), u[sel], v[sel]], 1)
        y = disparity[sel]
        coef = np.linalg.lstsq(A, y, rcond=None)[0]
        r = np.abs(A @ coef - y)
        keep = r <= 3.0 * max(float(np.median(r)), 1e-12)
        return np.linalg.lstsq(A[keep], y[keep], rcond=None)[0] if keep.sum() >= 3 else coef

    out = []
    for pl in planes:
        n = np.asarray(pl.normal, np.float64)
        if abs(n[1]) >= c_level:
            continue
        wall = ok & (Nr @ n > c_normal) & (np.abs(P @ n - pl.offset) < cfg.max_jump)
        for y, level, below in levels:
            # (the wall's pixels down to the level's window: a level taken too high must not hide the crease)
            window = y - below * cfg.gravity_window
            wall_l = wall & ((P[..., 1] > window) if below > 0 else (P[..., 1] < window))
            either = wall | level
            free = np.ones_like(wall)  # nothing of either between the wall pixel and the one g rows on
            crease = np.zeros_like(wall)
            for g in range(1, gap + 1):
                if below > 0:  # the level pixel g rows below the wall pixel
                    crease[:-g] |= wall_l[:-g] & level[g:] & free[:-g]
                    free[:-g] &= ~either[g:]
                else:  # g rows above
                    crease[g:] |= wall_l[g:] & level[:-g] & free[g:]
                    free[g:] &= ~either[:-g]
            cols = np.flatnonzero(crease.any(axis=0))
            if len(cols) < need:
                continue
            near = cv2.dilate(crease.astype(np.uint8), kernel) > 0
            # the wall's own plane, above a skirting board (a board's front is the crease, not the wall)
            w_sel = wall_l & near & (below * (P[..., 1] - y) > SKIRTING)
            l_sel = level & near
            if w_sel.sum() < 3 or l_sel.sum() < 3:
                continue
            a, b = affine(w_sel), affine(l_sel)
            dv = a[2] - b[2]
            if abs(dv) < 1e-12:
                continue
            uc = u[0, cols]
            vc = -((a[0] - b[0]) + (a[1] - b[1]) * uc) / dv  # the crease's image row at each column
            vr = (crease * v).sum(0)[cols] / crease.sum(0)[cols]  # the creases found, per column (mean)
            keep = np.abs(vc - vr) <= (gap + 1) * k  # where the creases were found
            ray = np.stack([(uc - K.cx) / K.fx, (vc - K.cy) / K.fy, np.ones_like(uc)], 1)[keep] @ c2w[:3, :3].T
            down = ray[:, 1] * below < -1e-6
            if down.sum() < need:
                continue
            slope = (ray[down] @ n) / ray[down, 1]  # d(n . foot) / d(the level's height), per column
            feet = n @ C + (y - C[1]) * slope
            ends = C + ((y - C[1]) / ray[down][[0, -1], 1])[:, None] * ray[down][[0, -1]]  # the outermost feet
            out.append([float(n[0]), float(n[1]), float(n[2]), float(pl.offset), float(np.median(feet)), float(y),
                        float(np.median(slope)), float(below), *map(float, C), float(ends[0, 0]), float(ends[0, 2]),
                        float(ends[1, 0]), float(ends[1, 2])])
    return out


ROW = 15
"""Numbers per view of a wall (:func:`wall_views`): ``[nx, ny, nz, d_mesh, d_frame, level_y, slope, level, Cx, Cy,
Cz, ax, az, bx, bz]``."""


def _view_rows(views: list) -> np.ndarray:
    """(V, :data:`ROW`) float64 of :func:`wall_views`' rows (an older run's 5- or 8-number rows: no level, slope 0,
    no feet)."""
    rows = [list(v) + [0.0] * (ROW - len(v)) for v in views]
    return np.asarray(rows, np.float64).reshape(-1, ROW)


def _line_fit(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unit normal (2,), centroid (2,)) of the total-least-squares line through ``pts`` (k, 2), refitted once
    without the points over three median residuals (a view of a wardrobe's foot)."""
    keep = np.ones(len(pts), bool)
    for _ in range(2):
        c = pts[keep].mean(0)
        m = np.linalg.eigh(np.cov((pts[keep] - c).T))[1][:, 0]
        r = (pts - c) @ m
        new = np.abs(r) <= 3.0 * max(float(np.median(np.abs(r))), 1e-6)
        if new.sum() < 4:
            break
        keep = new
    c = pts[keep].mean(0)
    return np.linalg.eigh(np.cov((pts[keep] - c).T))[1][:, 0], c


def wall_traces(planes: list, views: list, cfg, heights: dict, *,
                solve_floor: bool = True) -> tuple[list, float | None]:
    """For each of ``planes``, the vertical wall's trace on the floor that the frames' views of its foot give,
    ``(unit normal (3,), offset)``, or None; and the floor's height (world y) at which those traces are straightest,
    or None where it is not well determined.

    A view from a wall's foot (:func:`contact_views`) holds its outermost feet: the crease's image line met with the
    level's plane. They lie on the wall's trace whatever the prediction's scale, and move with the level's height
    along their rays, about the camera: at height h a foot e is C + (h - C_y) / (e_y - C_y) (e - C). The views of
    one wall from other places and heights are collinear only at the floor's true height: each wall's own height
    where they are most nearly so (:func:`wall_floors`), and the floor from them where they agree and differ from
    ``heights['floor']`` by more than their error (:func:`_straightest_floor`).
    Each wall's trace is then taken at that height (else at ``heights``'): its direction from the feet, not from the
    mesh's plane (a detected normal can be 10 degrees off), if within ``cfg.merge_deg`` of the plane's, and at least
    ``cfg.wall_min_frames`` views with feet. A flat ceiling's feet, at ``heights['ceiling']``, count too. Without
    ``solve_floor`` the traces are taken at ``heights``' floor and the floor returned is None."""
    V = _view_rows(views)
    groups = _matching(planes, V, cfg)
    sin_level = np.sin(np.radians(cfg.gravity_snap_deg))
    walls = []
    for pl, rows in zip(planes, groups, strict=True):
        rows = rows[(V[rows, 7] != 0) & ((V[rows, 11] != V[rows, 13]) | (V[rows, 12] != V[rows, 14]))]
        if abs(pl.normal[1]) < sin_level and len(rows) >= cfg.wall_min_frames:
            walls.append(rows)
        else:
            walls.append(None)
    if FLOOR not in heights or not any(w is not None for w in walls):
        return [None] * len(planes), None

    def feet(rows, h):  # (2k, 2) the rows' outermost feet (x, z) with the floor at h
        C = V[rows, 8:11]
        level_h = np.where(V[rows, 7] > 0, h, heights.get(CEILING, V[rows, 5]))  # (no ceiling's: its own)
        f = ((level_h - C[:, 1]) / (V[rows, 5] - C[:, 1]))[:, None]
        a = C[:, [0, 2]] + f * (V[rows, 11:13] - C[:, [0, 2]])
        b = C[:, [0, 2]] + f * (V[rows, 13:15] - C[:, [0, 2]])
        return np.concatenate([a, b])

    used = [w for w in walls if w is not None]
    floor = _straightest_floor(used, feet, V[:, [8, 10]], heights[FLOOR], cfg) if solve_floor else None
    h = heights[FLOOR] if floor is None else floor
    out: list = []
    for pl, rows in zip(planes, walls, strict=True):
        if rows is None:
            out.append(None)
            continue
        m, c = _line_fit(feet(rows, h))
        n = np.array([m[0], 0.0, m[1]])
        n = n if n @ pl.normal >= 0 else -n
        if n @ pl.normal < np.cos(np.radians(cfg.merge_deg)):
            out.append(None)
            continue
        out.append((n, float(n[0] * c[0] + n[2] * c[1])))
    return out, floor


def _straightest_floor(used: list, feet, centres: np.ndarray, estimate: float, cfg) -> float | None:
    """:func:`wall_traces`' floor height from the heights that :func:`wall_floors` finds for the walls (``used``: each
    wall's rows; ``feet(rows, h)`` their feet (2k, 2) with the floor at h; ``centres``: every row's camera (x, z)):
    their mean weighted by their inverse variances, if at least :data:`TRACE_WALLS` walls give one and it lies
    more than two standard errors from ``estimate`` (the gravity views'); else None, and the floor stays. The
    standard error is the weighted mean's, times the walls' disagreement where it exceeds their own errors (the
    square root of their chi-square per degree of freedom, when over 1): two walls that disagree move no floor."""
    found = np.array([f for f in wall_floors(used, feet, centres, estimate, cfg) if f is not None]).reshape(-1, 2)
    if len(found) < TRACE_WALLS:
        return None
    w = 1.0 / np.maximum(found[:, 1], 1e-4) ** 2
    mean = float(w @ found[:, 0] / w.sum())
    chi2 = float(w @ (found[:, 0] - mean) ** 2) / (len(found) - 1)
    se = np.sqrt(max(chi2, 1.0) / w.sum())
    return mean if abs(mean - estimate) > 2.0 * se else None


def wall_floors(used: list, feet, centres: np.ndarray, estimate: float, cfg) -> list:
    """For each wall of :func:`_straightest_floor`, ``(height, standard error)`` of the floor at which its views'
    feet are most nearly collinear, or None where that is not well determined.

    A wall's group can hold a wardrobe's or a bed's feet, which trace lines of their own: its views are first
    reduced to those on the line that most of them trace with the floor at ``estimate`` (each view's two feet are
    a candidate line; its views with both feet within ``cfg.max_jump`` + ``cfg.inlier_distance`` of it), then the
    height is searched within ``cfg.gravity_window`` of ``estimate`` by 5 mm. A foot's residual from the line is
    taken as an angle, over its distance from its camera: a foot's error grows with that distance, and the feet
    move towards their cameras as the floor rises (a residual in metres would favour a high floor, one over the
    feet's spread a low one). The line is each height's weighted total-least-squares fit, the cost its weighted
    squared residuals (radians²). A height is given where the minimum lies inside the window, the cost changes over
    the window by more than 1e-8 per degree of freedom (views from one place move alike: their feet stay collinear)
    and its standard error (from the residuals and the cost's curvature) is at most :data:`CREASE_SE`."""
    grid = estimate + np.arange(-cfg.gravity_window, cfg.gravity_window + 1e-9, 0.005)
    tol = cfg.max_jump + cfg.inlier_distance
    out: list = []
    for rows in used:
        k = len(rows)
        f0 = feet(rows, estimate)
        cam = np.concatenate([centres[rows], centres[rows]])
        a, b = f0[:k], f0[k:]
        d = b - a
        n = np.stack([-d[:, 1], d[:, 0]], 1) / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        off = (a * n).sum(1)  # each view's own line n . x = off
        near = (np.abs(a @ n.T - off) <= tol) & (np.abs(b @ n.T - off) <= tol)  # [i, j]: view i on view j's line
        keep = near[:, int(np.argmax(near.sum(0)))]
        if keep.sum() < cfg.wall_min_frames:
            out.append(None)
            continue
        sel = np.concatenate([keep, keep])
        cost = np.empty(len(grid))
        for g, h in enumerate(grid):
            p = feet(rows, h)[sel]
            w = 1.0 / np.maximum(((p - cam[sel]) ** 2).sum(1), 1e-6)  # (angles: residual over distance)
            c = (w[:, None] * p).sum(0) / w.sum()
            q = p - c
            m = np.linalg.eigh((w[:, None] * q).T @ q)[1][:, 0]  # the line's normal: the least spread's axis
            cost[g] = float(w @ (q @ m) ** 2)
        i = int(np.argmin(cost))
        if not 0 < i < len(grid) - 1:
            out.append(None)
            continue
        curv = (cost[i - 1] - 2 * cost[i] + cost[i + 1]) / (2 * 0.005 ** 2)  # cost ~ curv (h - h*)^2 + cost*
        dof = max(int(sel.sum()) - 3, 1)
        se = np.sqrt(cost[i] / dof / curv) if curv > 0 else np.inf
        out.append((float(grid[i]), float(se)) if np.ptp(cost) > dof * 1e-8 and se <= CREASE_SE else None)
    return out


TRACE_WALLS = 2
""":func:`wall_traces` solves the floor's height only where at least this many walls' traces determine it."""


def _at_heights(V: np.ndarray, heights: dict | None) -> np.ndarray:
    """(V,) each view's offset with its level (floor or flat ceiling) at ``heights``' height instead of the one it
    was taken at: a view from a wall's foot moves along its ray with the floor (``slope``)."""
    d = V[:, 4].copy()
    for key, level in ((FLOOR, 1.0), (CEILING, -1.0)):
        if heights and key in heights:
            sel = V[:, 7] == level
            d[sel] += V[sel, 6] * (heights[key] - V[sel, 5])
    return d


def _matching(planes: list, V: np.ndarray, cfg) -> list[np.ndarray]:
    """For each plane, the rows of ``V`` (:func:`_view_rows`) that are views of it: a normal within
    ``cfg.merge_deg`` of its own and a mesh offset then within ``cfg.wall_match`` of its offset now."""
    c = np.cos(np.radians(cfg.merge_deg))
    return [np.flatnonzero((V[:, :3] @ np.asarray(pl.normal, np.float64) >= c)
                           & (np.abs(V[:, 3] - pl.offset) <= cfg.wall_match)) for pl in planes]


CREASE_SE = 0.02
"""m: :func:`crease_heights` gives a level's height only if its standard error is at most this."""


def crease_heights(planes: list, views: list, cfg, heights: dict) -> dict[str, float]:
    """The floor's and the flat ceiling's heights (world y, m) that put the frames' views of the walls' feet
    (:func:`contact_views`) in agreement, solved with the walls' offsets from the known poses.

    A view from a wall's foot is the ray through the crease, met with the floor's plane: with the floor at height
    h its offset is n · C + (h - C_y) (n · r) / r_y, linear in h with a slope of its own (how far the ray runs
    along n per metre of drop). Frames that see one wall from other places and other heights (the trajectories'
    metric baselines, known) agree on it only at the floor's true height, so the heights and every viewed wall's
    offset are one least-squares problem: view ≈ d_wall + slope (h - h_view), robust (Huber weights at 1.345
    MADs, five reweightings). Where the frames' scale drifted, the floor they saw drifted with it
    (:func:`estimate_heights`); the creases did not. A height is given only where at least ``cfg.wall_min_frames``
    views from it were used, its standard error is at most :data:`CREASE_SE` and it lies within
    ``cfg.gravity_window`` of ``heights`` (the gravity views' estimate); else that level keeps ``heights``'.
    ``planes``: the mesh's planes now (a view belongs to the one it matches, :func:`_matching`; a plane needs two)."""
    if not views or not heights:
        return {}
    V = _view_rows(views)
    owner = np.full(len(V), -1)
    gap = np.full(len(V), np.inf)
    for j, rows in enumerate(_matching(planes, V, cfg)):
        if abs(planes[j].normal[1]) >= np.cos(np.radians(cfg.gravity_snap_deg)):
            continue
        dj = np.abs(V[rows, 3] - planes[j].offset)
        closer = dj < gap[rows]
        owner[rows[closer]], gap[rows[closer]] = j, dj[closer]
    walls = [j for j in np.unique(owner[owner >= 0]) if (owner == j).sum() >= 2]
    use = np.flatnonzero(np.isin(owner, walls))
    levels = [(key, lv) for key, lv in ((FLOOR, 1.0), (CEILING, -1.0))
              if key in heights and (V[use, 7] == lv).sum() >= cfg.wall_min_frames]
    if not levels:
        return {}
    R = V[use]
    A = np.zeros((len(R), len(levels) + len(walls)))
    for i, (_, lv) in enumerate(levels):
        sel = R[:, 7] == lv
        A[sel, i] = -R[sel, 6]
    A[np.arange(len(R)), len(levels) + np.searchsorted(walls, owner[use])] = 1.0
    b = _at_heights(R, heights)  # each view with its level at the height it has now; the solved ones' part moved
    for _, lv in levels:  # to the left: view = d_wall + slope (h - h_now)
        sel = R[:, 7] == lv
        b[sel] -= R[sel, 6] * heights[FLOOR if lv > 0 else CEILING]
    w = np.ones(len(R))
    for _ in range(6):  # Huber's weights
        x, *_ = np.linalg.lstsq(A * w[:, None], b * w, rcond=None)
        r = A @ x - b
        sigma = max(1.4826 * float(np.median(np.abs(r))), 1e-4)
        w = np.sqrt(1.0 / np.maximum(1.0, np.abs(r) / (1.345 * sigma)))
    H = (A * w[:, None] ** 2).T @ A
    if np.linalg.matrix_rank(H) < H.shape[0]:
        return {}
    cov = np.linalg.inv(H) * sigma ** 2
    out: dict[str, float] = {}
    for i, (key, _) in enumerate(levels):
        if np.sqrt(cov[i, i]) <= CREASE_SE and abs(x[i] - heights[key]) <= cfg.gravity_window:
            out[key] = float(x[i])
    return out


def wall_offsets(planes: list, views: list, cfg, heights: dict | None = None) -> list[float | None]:
    """For each of ``planes``, the offset that the frames' own views give it (:func:`wall_views`; ``views``: all of
    them so far): the median of the views of a plane within ``cfg.merge_deg`` of its normal whose mesh offset lay
    within ``cfg.wall_match`` of its offset, if at least ``cfg.wall_min_frames`` frames saw it and the median lies
    more than ``cfg.wall_sigmas`` standard errors from the plane's offset (the standard error of a median,
    1.253 x 1.483 x MAD / sqrt(n)); else None, and the plane keeps its sheet's mean. A view is one frame's own error,
    and the frames' errors are their own: their median is not the chain's. Where the mesh already agrees with the
    frames within their scatter, it is not moved by that scatter. A view from a wall's foot is taken with its floor
    (flat ceiling) at ``heights``' height (:func:`crease_heights`), where given."""
    if not views:
        return [None] * len(planes)
    V = _view_rows(views)
    D = _at_heights(V, heights)
    out: list[float | None] = []
    for pl, match in zip(planes, _matching(planes, V, cfg), strict=True):
        if len(match) < cfg.wall_min_frames:
            out.append(None)
            continue
        d = D[match]
        med = float(np.median(d))
        se = 1.2533 * 1.4826 * float(np.median(np.abs(d - med))) / np.sqrt(len(d))
        out.append(med if abs(med - pl.offset) > cfg.wall_sigmas * se else None)
    return out
