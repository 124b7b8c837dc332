"""The planes of the structure stage: detection, capture and the plane sources (``structure`` config).

:func:`detect_planes` finds the large planes of the fused mesh at any orientation by RANSAC over oriented vertices
(a hypothesis: one vertex and its neighbourhood's mean normal; inliers: near the plane *and* with an agreeing
normal), one plane after the other; gravity (world +y) is the only prior (:func:`snap_to_gravity`).
:func:`capture_sheet` follows a plane's sheet over a grid of cells in the plane's own coordinates;
:func:`merge_layers` merges the parts or layers of one surface. Planes come from a plane source
(``structure.planes``; :data:`PLANE_SOURCES`, :func:`register_plane_source`). Units: metres; planes as (unit
normal n into the room, offset d) with n · x = d on the plane.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import KDTree

from ...registry import lookup, register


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


def plane_source(name: str) -> PlaneSource:
    """The plane source registered as ``name`` (``structure.planes``); an unknown name: a one-line ConfigError."""
    return lookup(PLANE_SOURCES, name, "plane source")


# ---------------------------------------------------------------------------------------------- normals
def vertex_normals(vertices: np.ndarray, faces: np.ndarray, alive: np.ndarray | None = None,
                   used: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) float64 unit area-weighted vertex normals by the right-hand rule (fused faces face their camera, so
    they point into the room); zero for vertices of no face. ``vertices``: (N, 3) float32 or float64; ``faces``:
    (F, 3) integer vertex indices. With ``alive`` ((F,) bool) only the faces with ``alive[f]`` count (a
    :class:`~text2room.method.fusion.mesh.FusedMesh`'s slots, dead ones included: no live copy); ``used`` ((N,)
    bool, written where given) is set True at the counted faces' corners. The corners' sums of the faces' cross
    products (in float64) in a numba kernel, in the order of ``np.add.at`` over corner 0, 1, then 2 of every face
    (the same floats)."""
    from ._kernels import kernels

    K = kernels()
    acc = np.zeros((len(vertices), 3))
    alive = np.ones(len(faces), bool) if alive is None else np.ascontiguousarray(alive, bool)
    used = np.zeros(len(vertices), bool) if used is None else used
    K.corner_sums(np.ascontiguousarray(vertices), np.ascontiguousarray(faces), alive, acc, used)
    K.unit_rows(acc)
    return acc


def smoothed_normals(points: np.ndarray, normals: np.ndarray, k: int) -> np.ndarray:
    """(N, 3) unit normals: each point's mean normal over its ``k`` nearest ``points`` (itself included; k <= 1:
    ``normals`` as they are). A fused surface is crumpled at the scale of a pixel (its per-pixel depth noise
    over the pixel's footprint: at 512 px a floor's vertex normals tilt by about 50 degrees at their 10th
    percentile), while a plane's sheet is judged at the scale of its cells: the neighbourhood's mean normal
    is the surface's. (At a clean 90-degree crease, at the stage's sampling density of about 600 vertices a
    square metre, no vertex of one side comes within 25 degrees of the other's normal.)"""
    if k <= 1 or len(points) < 2:
        return normals
    _, nb = KDTree(points).query(points, k=min(int(k), len(points)))
    out = normals[nb].mean(1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)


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
    most ``cfg.max_jump`` (with ``cfg.step_sigmas`` > 0: that lie where the sheet's trend puts them, within its own
    roughness), and within ``cfg.band`` of their cell's median. Empty if it covers less than ``cfg.min_area`` m²."""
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
    jump, seed, trend = cfg.max_jump, plane.seed_tolerance, cfg.step_sigmas > 0
    if trend:  # a bend goes on, a step does not: the tolerance at the sheet's own second differences
        second = np.concatenate([np.abs(np.diff(grid_med, 2, axis=0)).ravel(),
                                 np.abs(np.diff(grid_med, 2, axis=1)).ravel()])
        second = second[np.isfinite(second)]
        if len(second):
            jump = min(jump, max(cfg.step_sigmas * float(np.median(second)), cfg.step_floor))
        seed = min(seed, jump)
    seeds = np.isfinite(grid_med) & (np.abs(np.nan_to_num(grid_med, nan=np.inf)) <= seed)
    reached = seeds.copy()
    frontier = list(zip(*np.nonzero(seeds), strict=True))
    while frontier:  # breadth-first over the cells (a few hundred): not per vertex
        i, j = frontier.pop()
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a, b = i + di, j + dj
            if not (0 <= a < shape[0] and 0 <= b < shape[1]) or reached[a, b] or not np.isfinite(grid_med[a, b]):
                continue
            expect = grid_med[i, j]
            p, q = i - di, j - dj
            if trend and 0 <= p < shape[0] and 0 <= q < shape[1] and reached[p, q]:
                expect = 2 * grid_med[i, j] - grid_med[p, q]  # the step from the cell before, in the sheet
            if abs(grid_med[a, b] - expect) <= jump:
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
    ``cfg.normal_deg`` (by their mean normal over ``cfg.normal_neighbours``, :func:`smoothed_normals`); the best
    refined by a least-squares fit of its inliers, snapped to gravity, and kept if its sheet
    (:func:`capture_sheet`) covers ``cfg.min_area``; its sheet then leaves the pool."""
    rng = np.random.default_rng(seed)
    good = np.flatnonzero(np.einsum("ij,ij->i", normals, normals) > 0.25)  # (|n| > 0.5: a vertex of a face)
    idx = good if len(good) <= cfg.max_samples else np.sort(rng.choice(good, cfg.max_samples, replace=False))
    P, N = vertices[idx].astype(np.float64), normals[idx].astype(np.float64)
    if len(P) < 100:
        return []
    Ns = smoothed_normals(P, N, 16)  # the hypotheses' normals: the crumpled surface's pixel-scale noise averaged out
    # the normals that the inliers and the sheets are judged by
    N = Ns if cfg.normal_neighbours == 16 else smoothed_normals(P, N, cfg.normal_neighbours)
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
