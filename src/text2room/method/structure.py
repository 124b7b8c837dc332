"""World-frame structure priors: the large planes of the fused mesh pin its smooth bending (``structure`` config).

A smooth bending of the whole scene looks, to every frame, like that frame's own scale and shift, so no
per-frame alignment can see it. What can is knowledge in the world frame: a floor, a wall, a ceiling is one
plane, seen by many frames from many places. After each trajectory (:meth:`StructureStage.after_trajectory`,
called by :meth:`text2room.run.pipeline.Text2RoomPipeline.run_generation` when ``structure.enabled``):

1. **Detect** (:func:`detect_planes`): the large planes of the fused mesh at any orientation, by RANSAC over
   oriented vertices (a hypothesis: one vertex and its neighbourhood's mean normal; inliers: near the plane
   *and* with an agreeing normal), one plane after the other. Gravity (world +y) is the only prior: a normal
   within ``gravity_snap_deg`` of vertical or horizontal is snapped to it. No right angles are assumed.
2. **Capture** (:func:`capture_sheet`): a plane's sheet is followed over a grid of cells in the plane's own
   coordinates, from the cells that lie on it to neighbours whose median offset differs by at most ``max_jump``
   (a smoothly bent wall is followed up to ``capture`` away; a wardrobe in front of it is a jump, not a bend).
   A plane is kept only if its sheet covers ``min_area`` m².
3. **Correct** (:func:`fit_displacement`): a smooth world-frame displacement field on a grid of ``grid`` m,
   trilinear in each cell, fitted by sparse least squares so that every captured vertex lands on its plane
   (n · (x + u(x)) = d) under a membrane term (``smoothness``) and a weak pull to zero, then applied to every
   vertex of the fused mesh: furniture moves with its surroundings. Consensus weights are kept.

With ``structure.correct_frames`` (off by default) each new frame is also corrected before it is fused
(:func:`correct_frame`): a smooth log-depth field over the image holds its observed pixels on the mesh and moves
its new pixels that see a known plane (:func:`plane_targets`) onto it, and carries its furniture along.

Planes come from a plane source (``structure.planes``; :data:`PLANE_SOURCES`, :func:`register_plane_source`):
'detected' (the default) or one a caller registers, e.g. a benchmark's true planes (an oracle). Where no plane
has enough support nothing changes. Units: metres; planes as (unit normal n into the room, offset d) with
n · x = d on the plane.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve
from scipy.spatial import KDTree

from ..registry import lookup, register


@dataclass
class Plane:
    """A plane n · x = d (``normal`` (3,) unit, into the room), with how its vertices are sought:
    ``seed_tolerance``: the cells whose median offset is within it start the sheet (metres)."""

    normal: np.ndarray
    offset: float
    seed_tolerance: float = 0.05
    name: str = ""
    band: float | None = None
    """Metres: a captured vertex lies within this of its cell's median offset (None: ``structure.band``)."""


SCORE_POINTS = 8000
"""RANSAC scores each hypothesis on this many of the pool's points (a random subset)."""

PlaneSource = Callable[[np.ndarray, np.ndarray, object], list]
"""``source(vertices (N, 3), normals (N, 3) unit, structure config) -> [Plane]``."""


def _detected(vertices: np.ndarray, normals: np.ndarray, cfg) -> list:
    return detect_planes(vertices, normals, cfg)


PLANE_SOURCES: dict[str, PlaneSource] = {"detected": _detected}
"""``structure.planes`` -> the plane source (see :func:`register_plane_source`)."""


def register_plane_source(name: str, source: PlaneSource) -> None:
    """Make ``structure.planes = name`` take its planes from ``source(vertices, normals, cfg) -> [Plane]``
    (called after each trajectory on the fused mesh's vertices and unit vertex normals)."""
    register(PLANE_SOURCES, name, source, "plane source")


# ---------------------------------------------------------------------------------------------- normals
def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(N, 3) unit area-weighted vertex normals by the right-hand rule (fused faces face their camera, so
    they point into the room); zero for vertices of no face."""
    tri = vertices[faces].astype(np.float64)
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    acc = np.zeros((len(vertices), 3))
    for k in range(3):
        np.add.at(acc, faces[:, k], cross)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)


def snap_to_gravity(normal: np.ndarray, snap_deg: float) -> np.ndarray:
    """The unit ``normal`` made exactly vertical (floor, flat ceiling) or exactly horizontal (a wall) when it is
    within ``snap_deg`` of that (world +y is up)."""
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    s = np.sin(np.radians(snap_deg))
    if abs(n[1]) < s:
        n = np.array([n[0], 0.0, n[2]])
    elif np.hypot(n[0], n[2]) < s:
        n = np.array([0.0, np.sign(n[1]), 0.0])
    return n / np.linalg.norm(n)


# ---------------------------------------------------------------------------------------------- capture
def _plane_axes(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def capture_sheet(vertices: np.ndarray, normals: np.ndarray, plane: Plane, cfg) -> np.ndarray:
    """Indices of the vertices on ``plane``'s sheet: normal within ``cfg.normal_deg`` of the plane's, at most
    ``cfg.capture`` from it, in a cell (``cfg.cell`` m, in the plane's coordinates) reached from the seed
    cells (median offset within ``plane.seed_tolerance``) through neighbours whose median offsets differ by at
    most ``cfg.max_jump``, and within ``cfg.band`` of their cell's median. Empty if it covers less than
    ``cfg.min_area`` m²."""
    n = plane.normal
    d = vertices @ n - plane.offset
    cand = np.flatnonzero((np.abs(d) <= cfg.capture) & (normals @ n >= np.cos(np.radians(cfg.normal_deg))))
    if len(cand) == 0:
        return cand
    u, v = _plane_axes(n)
    ij = np.floor(np.c_[vertices[cand] @ u, vertices[cand] @ v] / cfg.cell).astype(np.int64)
    ij -= ij.min(0)
    shape = ij.max(0) + 1
    cell = ij[:, 0] * shape[1] + ij[:, 1]
    dc = d[cand]
    order = np.lexsort((dc, cell))  # by cell, then offset: a cell's (lower) median is its middle element
    uniq, start, count = np.unique(cell[order], return_index=True, return_counts=True)
    med = dc[order][start + (count - 1) // 2]
    ok = count >= cfg.min_cell_points
    grid_med = np.full(shape[0] * shape[1], np.nan)
    grid_med[uniq[ok]] = med[ok]
    grid_med = grid_med.reshape(shape)
    seeds = np.isfinite(grid_med) & (np.abs(np.nan_to_num(grid_med, nan=np.inf)) <= plane.seed_tolerance)
    reached = seeds.copy()
    frontier = list(zip(*np.nonzero(seeds), strict=True))
    while frontier:  # breadth-first over the cells (a few hundred): not per vertex
        i, j = frontier.pop()
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a, b = i + di, j + dj
            if 0 <= a < shape[0] and 0 <= b < shape[1] and not reached[a, b] and np.isfinite(grid_med[a, b]) \
                    and abs(grid_med[a, b] - grid_med[i, j]) <= cfg.max_jump:
                reached[a, b] = True
                frontier.append((a, b))
    if reached.sum() * cfg.cell ** 2 < cfg.min_area:
        return np.zeros(0, np.int64)
    flat_med = grid_med.ravel()
    band = cfg.band if plane.band is None else plane.band
    keep = reached.ravel()[cell] & (np.abs(d[cand] - flat_med[cell]) <= band)
    return cand[keep]


# ---------------------------------------------------------------------------------------------- detect
def detect_planes(vertices: np.ndarray, normals: np.ndarray, cfg, seed: int = 0) -> list:
    """The large planes of a mesh (``vertices`` (N, 3), unit ``normals`` (N, 3) into the room), largest
    first, at most ``cfg.max_planes``: RANSAC with ``cfg.ransac_iterations`` oriented hypotheses (a vertex
    and the mean normal of its 16 nearest sampled neighbours), inliers within ``cfg.inlier_distance`` and
    ``cfg.normal_deg``; the best refined by a least-squares fit of its inliers, snapped to gravity, and kept
    if its sheet (:func:`capture_sheet`) covers ``cfg.min_area``; its sheet then leaves the pool."""
    rng = np.random.default_rng(seed)
    good = np.flatnonzero(np.linalg.norm(normals, axis=1) > 0.5)
    idx = good if len(good) <= cfg.max_samples else np.sort(rng.choice(good, cfg.max_samples, replace=False))
    P, N = vertices[idx].astype(np.float64), normals[idx].astype(np.float64)
    if len(P) < 100:
        return []
    tree = KDTree(P)
    _, nb = tree.query(P, k=min(16, len(P)))
    Ns = N[nb].mean(1)  # the neighbourhood's mean normal: the crumpled surface's pixel-scale noise averaged out
    Ns /= np.maximum(np.linalg.norm(Ns, axis=1, keepdims=True), 1e-12)
    cos_n = np.cos(np.radians(cfg.normal_deg))
    pool = np.ones(len(P), bool)
    planes: list = []
    sheets: list = []
    failures = 0
    while len(planes) < cfg.max_planes and failures < 3 and pool.sum() >= 100:
        live = np.flatnonzero(pool)
        hyp = rng.choice(live, min(cfg.ransac_iterations, len(live)), replace=False)
        hn = Ns[hyp]
        hd = (hn * P[hyp]).sum(1)
        Pl, Nl = P[live], N[live]
        scored = rng.choice(len(live), min(SCORE_POINTS, len(live)), replace=False)  # hypotheses scored on these
        Ps, Nss = Pl[scored], Nl[scored]
        score = np.zeros(len(hyp), np.int64)
        for s in range(0, len(hyp), 64):  # (64 hypotheses x the scored points at a time)
            h = slice(s, s + 64)
            inl = (np.abs(Ps @ hn[h].T - hd[h]) <= cfg.inlier_distance) & (Nss @ hn[h].T >= cos_n)
            score[h] = inl.sum(0)
        best = int(np.argmax(score))
        n, dd = hn[best], hd[best]
        for _ in range(3):  # refine: the least-squares plane of the inliers, its normal kept into the room
            inl = live[(np.abs(Pl @ n - dd) <= cfg.inlier_distance) & (Nl @ n >= cos_n)]
            if len(inl) < 3:
                break
            c = P[inl].mean(0)
            w, vecs = np.linalg.eigh(np.cov((P[inl] - c).T))
            m = vecs[:, 0] * (1.0 if vecs[:, 0] @ n >= 0 else -1.0)
            n = snap_to_gravity(m, cfg.gravity_snap_deg)
            dd = float(np.median(P[inl] @ n))
        plane = Plane(n, float(dd), cfg.inlier_distance)
        sheet = capture_sheet(P[live], N[live], plane, cfg)
        for _ in range(2):  # the plane of the whole sheet (a bent wall: its mean plane), and its sheet again
            if len(sheet) < 3:
                break
            c = P[live[sheet]].mean(0)
            w, vecs = np.linalg.eigh(np.cov((P[live[sheet]] - c).T))
            m = vecs[:, 0] * (1.0 if vecs[:, 0] @ plane.normal >= 0 else -1.0)
            n = snap_to_gravity(m, cfg.gravity_snap_deg)
            plane = Plane(n, float(np.median(P[live[sheet]] @ n)), cfg.inlier_distance)
            sheet = capture_sheet(P[live], N[live], plane, cfg)
        sheet = live[sheet]
        if len(sheet) and sheet_curvature(P[sheet], plane) > cfg.max_curvature:  # a curved surface, not a plane
            sheet = sheet[:0]
        if len(sheet) == 0:
            failures += 1
            pool[live[(np.abs(Pl @ n - dd) <= cfg.inlier_distance) & (Nl @ n >= cos_n)]] = False
            continue
        planes.append(plane)
        sheets.append(sheet)
        pool[sheet] = False
    planes = merge_layers(planes, sheets, P, cfg)
    for k, plane in enumerate(planes):
        plane.name = f"plane_{k}"
    return planes


def sheet_curvature(points: np.ndarray, plane: Plane) -> float:
    """1/m: the largest principal curvature of the quadric height field d(s, t) = a s² + b s t + c t² + ... fitted
    by least squares to ``points``' offsets from ``plane`` over its coordinates (s, t): about 1/radius for a
    sphere or a cylinder, and 8 h / L² for a wall bowed by h over a length L."""
    u, v = _plane_axes(plane.normal)
    s, t = points @ u, points @ v
    s, t = s - s.mean(), t - t.mean()
    d = points @ plane.normal - plane.offset
    A = np.c_[s * s, s * t, t * t, s, t, np.ones_like(s)]
    (a, b, c, *_), *_ = np.linalg.lstsq(A, d, rcond=None)
    return float(np.abs(np.linalg.eigvalsh(np.array([[2 * a, b], [b, 2 * c]]))).max())


def merge_layers(planes: list, sheets: list, P: np.ndarray, cfg) -> list:
    """Planes that are parts or layers of one surface (normals within ``cfg.merge_deg``, each sheet's median
    distance to the other plane within ``cfg.merge_distance``, and the sheets touch or overlap: within two
    cells of each other in the plane) merged into one: the median plane of both sheets, whose capture seeds on
    and takes in both. A wall bent by the depth error falls into such parts. ``sheets``: each plane's point
    indices into ``P``."""
    planes, sheets = list(planes), list(sheets)
    cos_m = np.cos(np.radians(cfg.merge_deg))
    again = True
    while again:
        again = False
        for i in range(len(planes)):
            for j in range(i + 1, len(planes)):
                a, b = planes[i], planes[j]
                if a.normal @ b.normal < cos_m:
                    continue
                apart = max(np.median(np.abs(P[sheets[j]] @ a.normal - a.offset)),
                            np.median(np.abs(P[sheets[i]] @ b.normal - b.offset)))
                if apart > cfg.merge_distance:
                    continue
                u, v = _plane_axes(a.normal)
                small, big = sorted((sheets[i], sheets[j]), key=len)
                dist, _ = KDTree(np.c_[P[big] @ u, P[big] @ v]).query(np.c_[P[small] @ u, P[small] @ v],
                                                                       distance_upper_bound=2 * cfg.cell)
                if not np.isfinite(dist).any():  # apart in the plane: two surfaces, not one
                    continue
                union = np.concatenate([sheets[i], sheets[j]])
                n = snap_to_gravity(len(sheets[i]) * a.normal + len(sheets[j]) * b.normal, cfg.gravity_snap_deg)
                off = float(np.median(P[union] @ n))
                gap = float(np.percentile(np.abs(P[union] @ n - off), 90))
                planes[i] = Plane(n, off, gap + cfg.inlier_distance, band=gap + cfg.band)
                sheets[i] = union
                del planes[j], sheets[j]
                again = True
                break
            if again:
                break
    return planes


# ---------------------------------------------------------------------------------------------- correct
def _trilinear(points: np.ndarray, origin: np.ndarray, step: float, shape: np.ndarray):
    """(M, 8) node indices and weights of ``points`` in a grid of ``shape`` nodes, ``step`` m apart."""
    g = (points - origin) / step
    i0 = np.clip(np.floor(g).astype(np.int64), 0, shape - 2)
    f = np.clip(g - i0, 0.0, 1.0)
    idx, wts = [], []
    for c in range(8):
        o = np.array([(c >> 2) & 1, (c >> 1) & 1, c & 1])
        ii = i0 + o
        idx.append((ii[:, 0] * shape[1] + ii[:, 1]) * shape[2] + ii[:, 2])
        wts.append(np.prod(np.where(o == 1, f, 1.0 - f), axis=1))
    return np.stack(idx, 1), np.stack(wts, 1)


@dataclass
class Displacement:
    """A smooth displacement field: (G, 3) node displacements on a grid (``origin``, ``step`` m, ``shape``)."""

    origin: np.ndarray
    step: float
    shape: np.ndarray
    nodes: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(M, 3) displacement at ``points`` (trilinear; clamped at the grid's border)."""
        idx, w = _trilinear(np.asarray(points, np.float64), self.origin, self.step, self.shape)
        return (self.nodes[idx] * w[..., None]).sum(1)


def fit_displacement(points: np.ndarray, normals: np.ndarray, residual: np.ndarray, bounds: np.ndarray,
                     *, step: float, smoothness: float, anchor: float = 1e-3) -> Displacement:
    """The smooth field u on a grid of ``step`` m over ``bounds`` ((2, 3) min, max) that minimises
    Σ_i w_i (n_i · u(p_i) - r_i)² + smoothness Σ_edges |u_a - u_b|² + anchor Σ |u_a|², with w_i = 1 / (the
    number of constraints in p_i's nearest node's cell), so that every node holds its data term to about 1:
    ``points`` (M, 3), their plane's ``normals`` (M, 3), ``residual`` (M,) the distance to move along them."""
    lo = bounds[0] - 0.5 * step
    shape = np.maximum(np.ceil((bounds[1] + 0.5 * step - lo) / step).astype(np.int64) + 1, 2)
    G = int(np.prod(shape))
    idx, w = _trilinear(points, lo, step, shape)
    nearest = idx[np.arange(len(points)), w.argmax(1)]
    per_node = np.bincount(nearest, minlength=G).astype(np.float64)
    row_w = np.sqrt(1.0 / per_node[nearest])
    M = len(points)
    rows = np.repeat(np.arange(M), 24)
    cols = (idx[:, :, None] * 3 + np.arange(3)[None, None, :]).reshape(M, 24).ravel()
    vals = (w[:, :, None] * normals[:, None, :]).reshape(M, 24) * row_w[:, None]
    A = sparse.csr_matrix((vals.ravel(), (rows, cols)), shape=(M, 3 * G))
    b = residual * row_w
    # membrane: each grid edge, each component
    grid = np.arange(G).reshape(shape)
    pairs = []
    for ax in range(3):
        a = np.take(grid, np.arange(shape[ax] - 1), axis=ax).ravel()
        c = np.take(grid, np.arange(1, shape[ax]), axis=ax).ravel()
        pairs.append(np.c_[a, c])
    e = np.concatenate(pairs)
    E = len(e)
    r = np.repeat(np.arange(3 * E), 2)
    cc = np.stack([3 * e[:, None, 0] + np.arange(3), 3 * e[:, None, 1] + np.arange(3)], -1).reshape(-1)
    vv = np.tile([1.0, -1.0], 3 * E) * np.sqrt(smoothness)
    L = sparse.csr_matrix((vv, (r, cc)), shape=(3 * E, 3 * G))
    H = (A.T @ A + L.T @ L + anchor * sparse.identity(3 * G)).tocsc()
    x = spsolve(H, A.T @ b)
    return Displacement(lo, step, shape, np.asarray(x).reshape(G, 3))


# ---------------------------------------------------------------------------------------------- the stage
class StructureStage:
    """The ``structure`` stage of a pipeline (``cfg``: a :class:`~text2room.config.StructureConfig`)."""

    def __init__(self, cfg, seed: int = 0):
        self.cfg = cfg
        self.seed = seed

    def detect(self, state) -> list:
        """The planes of ``state.fused`` now (from ``cfg.planes``'s source), for the per-frame correction."""
        fused = state.fused
        if fused.n_faces == 0:
            return []
        V = fused.view().vertices
        return lookup(PLANE_SOURCES, self.cfg.planes, "plane source")(V, vertex_normals(V, fused.live_faces()),
                                                                       self.cfg)

    def after_trajectory(self, state) -> dict:
        """Detect the planes of ``state.fused`` and bend its vertices onto them (in place; weights and faces
        kept). Returns figures for the run's stats: planes, captured vertices, median |move| (m), seconds."""
        t0 = time.perf_counter()
        cfg, fused = self.cfg, state.fused
        out = {"planes": 0, "captured": 0, "median_move_m": 0.0}
        if fused.n_faces == 0:
            return {**out, "seconds": time.perf_counter() - t0}
        view = fused.view()
        faces = fused.live_faces()
        V = view.vertices  # a view into the buffer: written in place below
        Nv = vertex_normals(V, faces)
        planes = lookup(PLANE_SOURCES, cfg.planes, "plane source")(V, Nv, cfg)
        state.planes, state.planes_at = planes, len(state.records)
        rng = np.random.default_rng(self.seed + 7919 * len(state.records))
        has_face = np.flatnonzero(np.linalg.norm(Nv, axis=1) > 0.5)
        sample = has_face if len(has_face) <= cfg.max_samples else \
            np.sort(rng.choice(has_face, cfg.max_samples, replace=False))
        P, N = V[sample].astype(np.float64), Nv[sample]
        owner = np.full(len(P), -1)
        dist = np.full(len(P), np.inf)
        for j, pl in enumerate(planes):
            sheet = capture_sheet(P, N, pl, cfg)
            dj = np.abs(P[sheet] @ pl.normal - pl.offset)
            closer = dj < dist[sheet]
            owner[sheet[closer]], dist[sheet[closer]] = j, dj[closer]
        sel = np.flatnonzero(owner >= 0)
        if len(sel) < 100:
            return {**out, "planes": len(planes), "seconds": time.perf_counter() - t0}
        pn = np.stack([planes[j].normal for j in owner[sel]])
        po = np.array([planes[j].offset for j in owner[sel]])
        resid = po - (P[sel] * pn).sum(1)
        live = np.unique(faces)
        bounds = np.stack([V[live].min(0), V[live].max(0)]).astype(np.float64)
        field = fit_displacement(P[sel], pn, resid, bounds, step=cfg.grid, smoothness=cfg.smoothness)
        moves = field(V.astype(np.float64))
        V += moves.astype(V.dtype)
        out.update(planes=len(planes), captured=int(len(sel)),
                   median_move_m=float(np.median(np.linalg.norm(moves[live], axis=1))))
        return {**out, "seconds": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------------- one frame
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
    ``dist`` (as :func:`~..fusion.consensus.depth_edges` marks jumps, here of a signed distance with NaN holes)."""
    jump = np.zeros(dist.shape, bool)
    with np.errstate(invalid="ignore"):  # NaN - x: no jump (a comparison with NaN is False)
        dx = np.abs(np.diff(dist, axis=1)) > max_jump
        dy = np.abs(np.diff(dist, axis=0)) > max_jump
    jump[:, 1:] |= dx
    jump[:, :-1] |= dx
    jump[1:, :] |= dy
    jump[:-1, :] |= dy
    return np.isfinite(dist) & ~jump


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

    from ..camera import camera_rays

    H, W = depth.shape
    rays = camera_rays(view.intrinsics)
    c2w = view.camera_to_world
    R, C = c2w[:3, :3], c2w[:3, 3]
    observed = (rendered > 0) & ~new_region
    z = np.where(observed, rendered, depth).astype(np.float64)  # the frame as fused: the mesh where observed
    zb = cv2.blur(z, (5, 5))
    Pc = rays * zb[..., None]
    nc = -np.cross(np.gradient(Pc, axis=1), np.gradient(Pc, axis=0))  # towards the camera (OpenCV: y down)
    nc /= np.maximum(np.linalg.norm(nc, axis=-1, keepdims=True), 1e-12)
    Nw = nc @ R.T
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
