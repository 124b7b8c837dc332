"""Geometry of a result against a reference: surface samples, exact distances, the best scale, stretched faces.

Points are (n, 3) float64 world coordinates in metres; meshes are :class:`text2room.mesh.Mesh`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Literal, cast, overload

import numpy as np

from ..config import FusionConfig
from ..geometry import edge_lengths, triangles
from ..geometry import face_areas as triangle_areas
from ..mesh import Mesh

DISTANCE_METHOD = "exact point-to-triangle (open3d RaycastingScene.compute_distance)"


def face_areas(mesh: Mesh) -> np.ndarray:
    """(M,) float64 triangle areas in m²."""
    return triangle_areas(triangles(mesh.vertices, mesh.faces))


@overload
def sample_surface(mesh: Mesh, n: int, rng: np.random.Generator | int | None = None,
                   return_faces: Literal[False] = False) -> np.ndarray: ...
@overload
def sample_surface(mesh: Mesh, n: int, rng: np.random.Generator | int | None,
                   return_faces: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...
@overload
def sample_surface(mesh: Mesh, n: int, rng: np.random.Generator | int | None = None, *,
                   return_faces: Literal[True]) -> tuple[np.ndarray, np.ndarray]: ...
def sample_surface(mesh: Mesh, n: int, rng: np.random.Generator | int | None = None,
                   return_faces: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Sample ``n`` points uniformly by area on the mesh surface.

    Returns (n, 3) float64 points, and with ``return_faces`` also the (n,) int64 face of each point.
    Raises ValueError for a mesh without area.
    """
    rng = np.random.default_rng(rng)
    areas = face_areas(mesh)
    total = float(areas.sum())
    if not mesh.n_faces or not total > 0:
        raise ValueError("cannot sample the surface of a mesh with no faces (or zero area)")
    cdf = np.cumsum(areas)
    faces = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"), len(cdf) - 1)
    r1, r2 = rng.random(n), rng.random(n)
    s1 = np.sqrt(r1)
    w = np.stack([1 - s1, s1 * (1 - r2), s1 * r2], -1)
    tri = mesh.vertices[mesh.faces[faces]].astype(np.float64)
    pts = np.einsum("nk,nkc->nc", w, tri)
    return (pts, faces.astype(np.int64)) if return_faces else pts


class _Surface:
    """Exact unsigned point-to-mesh distance (open3d BVH); coordinates are shifted by ``origin`` first
    so that float32 keeps sub-micrometre precision."""

    def __init__(self, mesh: Mesh, origin: np.ndarray):
        from .._o3d import o3d, tensor

        if not mesh.n_faces:
            raise ValueError("cannot measure distances to a mesh with no faces")
        self.origin = np.asarray(origin, np.float64)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            tensor(np.ascontiguousarray(mesh.vertices.astype(np.float64) - self.origin, np.float32)),
            tensor(np.ascontiguousarray(mesh.faces, np.uint32)),
        )

    def distance(self, points: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 3) - self.origin, np.float32)
        if not len(q):
            return np.zeros(0)
        from .._o3d import tensor

        return self._scene.compute_distance(tensor(q)).numpy().astype(np.float64)


def _scores(d_pred: np.ndarray, d_ref: np.ndarray, thresholds: Iterable[float], suffix: str = "") -> dict:
    acc, comp = float(d_pred.mean()), float(d_ref.mean())
    out = {f"accuracy{suffix}": acc, f"completeness{suffix}": comp, f"chamfer_l1{suffix}": 0.5 * (acc + comp)}
    for tau in thresholds:
        p, r = float((d_pred < tau).mean()), float((d_ref < tau).mean())
        f = 2 * p * r / (p + r) if p + r > 0 else 0.0
        out[f"precision@{tau:g}{suffix}"] = p
        out[f"recall@{tau:g}{suffix}"] = r
        out[f"fscore@{tau:g}{suffix}"] = f
    return out


class _Pair:
    """A result and a reference mesh with their samples and distance structures, built once.

    Distances of the result scaled by ``s`` about ``c`` use only the unscaled structures:
    d(q, c + s(P - c)) = s · d(c + (q - c) / s, P).
    """

    def __init__(self, pred: Mesh, ref: Mesh, n_points: int, seed: int):
        rng = np.random.default_rng(seed)
        self.pred_pts = sample_surface(pred, n_points, rng)
        self.ref_pts = sample_surface(ref, n_points, rng)
        bounds = ref.bounds()
        origin = 0.5 * (bounds[0] + bounds[1])
        self.pred_surface = _Surface(pred, origin)
        self.ref_surface = _Surface(ref, origin)
        self._trees = None
        self.n_tree = 50_000  # points of the KD-trees of the approximate search (far queries cost ~ tree size)

    def exact(self, s: float = 1.0, c=None, idx=None) -> tuple[np.ndarray, np.ndarray]:
        """Exact distances (pred -> ref, ref -> pred) with the result scaled by ``s`` about ``c``."""
        P = self.pred_pts if idx is None else self.pred_pts[idx]
        Q = self.ref_pts if idx is None else self.ref_pts[idx]
        if s == 1.0 or c is None:
            return self.ref_surface.distance(P), self.pred_surface.distance(Q)
        c = np.asarray(c, np.float64)
        return self.ref_surface.distance(c + s * (P - c)), s * self.pred_surface.distance(c + (Q - c) / s)

    def approx_chamfer(self, s: float, c: np.ndarray, idx: np.ndarray, eps: float = 0.0) -> float:
        """Chamfer-L1 between the point samples (nearest sample instead of nearest surface point;
        ``eps`` > 0: approximate nearest neighbours within a factor 1 + eps)."""
        from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] - compiled, no stub

        if self._trees is None:  # samples are i.i.d., so a prefix is a random subsample; small trees stay fast
            self._trees = cKDTree(self.pred_pts[: self.n_tree]), cKDTree(self.ref_pts[: self.n_tree])
        tree_pred, tree_ref = self._trees
        P, Q = self.pred_pts[idx], self.ref_pts[idx]
        d_pred = tree_ref.query(c + s * (P - c), eps=eps, workers=-1)[0]
        d_ref = s * tree_pred.query(c + (Q - c) / s, eps=eps, workers=-1)[0]
        return 0.5 * float(d_pred.mean() + d_ref.mean())

    def best_scale(self, center, bounds=(0.5, 2.0), n_search: int = 20_000, n_refine: int = 10_000,
                   seed: int = 0) -> float:
        """Scale minimising Chamfer-L1 about ``center``: a log-spaced grid and Brent's method on the
        point samples, then Brent's method on exact distances in a ±3 % bracket."""
        from scipy.optimize import OptimizeResult, minimize_scalar

        lo, hi = math.log(bounds[0]), math.log(bounds[1])
        if not lo < hi:
            raise ValueError(f"scale bounds must be increasing and positive, got {bounds}")
        c = np.asarray(center, np.float64).reshape(3)
        rng = np.random.default_rng(seed + 1)
        n = len(self.pred_pts)
        idx = rng.choice(n, min(n, n_search), replace=False)
        # 1. coarse grid in log s on a few points (KD-trees of the samples: fast also far from the surface)
        grid = np.linspace(lo, hi, 25)
        vals = [self.approx_chamfer(math.exp(t), c, idx[:5000], eps=0.5) for t in grid]
        i = int(np.argmin(vals))
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        res = cast(OptimizeResult, minimize_scalar(lambda t: self.approx_chamfer(math.exp(t), c, idx), bounds=(a, b),
                                                   method="bounded", options={"xatol": 1e-4}))
        t0 = float(res.x)
        # 2. refine on exact point-to-triangle distances
        idx = idx[: min(len(idx), n_refine)]

        def exact_chamfer(t):
            dp, dr = self.exact(math.exp(t), c, idx)
            return 0.5 * float(dp.mean() + dr.mean())

        a, b = max(lo, t0 - 0.03), min(hi, t0 + 0.03)
        res = cast(OptimizeResult,
                   minimize_scalar(exact_chamfer, bounds=(a, b), method="bounded", options={"xatol": 1e-4}))
        return float(math.exp(res.x))


def geometry_metrics(pred: Mesh, ref: Mesh, n_points: int = 200_000, thresholds: Sequence[float] = (0.05,),
                     seed: int = 0, *, center=None, scale_bounds: tuple[float, float] = (0.5, 2.0)) -> dict:
    """Accuracy, completeness, Chamfer-L1, precision / recall / F-score at each τ in ``thresholds`` (metres).

    ``n_points`` points are sampled uniformly by area on each mesh; distances are exact point-to-triangle
    distances to the other mesh. With ``center`` (3,) — the first camera centre — the best scale about it
    (:func:`best_scale_about`) is found and every metric is also reported after scaling, as ``<key>_scaled``,
    with the ``scale``.
    """
    pair = _Pair(pred, ref, n_points, seed)
    out = _scores(*pair.exact(), thresholds)
    out["n_points"] = int(n_points)
    out["distance"] = DISTANCE_METHOD
    if center is not None:
        s = pair.best_scale(center, scale_bounds, seed=seed)
        out["scale"] = s
        out["scale_center"] = [float(x) for x in np.asarray(center, np.float64).reshape(3)]
        out.update(_scores(*pair.exact(s, center), thresholds, suffix="_scaled"))
    return out


def best_scale_about(pred: Mesh, ref: Mesh, center, n_points: int = 50_000,
                     bounds: tuple[float, float] = (0.5, 2.0), seed: int = 0) -> float:
    """The single scale ``s`` in ``bounds`` such that ``c + s (p - c)`` of the result best matches the
    reference (minimum Chamfer-L1), ``c`` = ``center`` (3,), e.g. the first camera centre."""
    pair = _Pair(pred, ref, n_points, seed)
    return pair.best_scale(center, bounds, n_search=n_points, seed=seed)


def scale_mesh_about(mesh: Mesh, center, s: float) -> Mesh:
    """The mesh with its vertices mapped to ``c + s (v - c)``."""
    c = np.asarray(center, np.float64).reshape(3)
    return Mesh(c + s * (mesh.vertices.astype(np.float64) - c), mesh.colors, mesh.faces)


def stretched_face_ratio(mesh: Mesh, edge_threshold: float = FusionConfig.edge_threshold,
                         view_dirs: np.ndarray | None = None,
                         normal_threshold: float = FusionConfig.surface_normal_threshold) -> float:
    """Fraction of faces the fusion filters of §3.3 would remove.

    A face counts when any edge is longer than ``edge_threshold`` (δ_edge, metres). The grazing-angle
    filter needs the camera each face came from, which only the pipeline knows: pass ``view_dirs`` (M, 3),
    the unit direction from each face towards its generating camera, and faces with n·v <= ``normal_threshold``
    (δ_sn) count too. Without ``view_dirs`` only the edge test is applied.
    """
    if not mesh.n_faces:
        return 0.0
    edges = edge_lengths(triangles(mesh.vertices, mesh.faces))  # (M, 3)
    bad = (edges > edge_threshold).any(1)
    if view_dirs is not None:
        v = np.asarray(view_dirs, np.float64)
        if v.shape != (mesh.n_faces, 3):
            raise ValueError(f"view_dirs must be ({mesh.n_faces}, 3), got {v.shape}")
        v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
        bad |= (mesh.face_normals() * v).sum(1) <= normal_threshold
    return float(bad.mean())


WALL_CAPTURE = 0.6
"""Metres: a surface point counts for a true plane only within this distance of it (walls of a bent
reconstruction sit 30-56 cm off; the metric is meant to see them, not to skip them)."""
ON_PLANE = 1e-4
"""Metres: a reference face whose corners lie this close to a plane (inside its outline) belongs to it."""


def _plane_frame(normal: np.ndarray) -> np.ndarray:
    """(2, 3) two unit vectors spanning the plane of ``normal`` (3,)."""
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    u = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(n, u)])


def _in_outline(points: np.ndarray, plane: dict) -> np.ndarray:
    """(n,) True where points (n, 3) project into the plane's polygon and outside its holes."""
    from ..geometry import inside_polygon

    B = _plane_frame(np.asarray(plane["normal"], np.float64))
    ok = inside_polygon(points @ B.T, np.asarray(plane["polygon"], np.float64) @ B.T)
    for hole in plane.get("holes") or ():
        ok &= ~inside_polygon(points @ B.T, np.asarray(hole, np.float64) @ B.T)
    return ok


def shell_faces(ref: Mesh, planes: Sequence[dict]) -> np.ndarray:
    """(F,) bool: the reference's faces that lie on one of ``planes`` (corners within :data:`ON_PLANE`, centre
    inside its outline): the shell's planar elements; the rest is furniture, fixtures, baseboards, curved walls,
    columns."""
    tri = ref.vertices[ref.faces].astype(np.float64)
    on_any = np.zeros(ref.n_faces, bool)
    for pl in planes:
        n = np.asarray(pl["normal"], np.float64)
        n = n / np.linalg.norm(n)
        idx = np.flatnonzero((np.abs(tri @ n - float(pl["offset"])) < ON_PLANE).all(1))
        on_any[idx[_in_outline(tri[idx].mean(1), pl)]] = True
    return on_any


def part_fscores(pred: Mesh, ref: Mesh, planes: Sequence[dict], tau: float = 0.05, n_points: int = 200_000,
                 seed: int = 0, *, scale: float | None = None, center=None) -> dict:
    """Precision, recall and F-score at ``tau`` (metres) of the result on each part of the reference: ``"shell"``
    (its faces on the true ``planes``, :func:`shell_faces`) and ``"rest"`` (the others: furniture and the rest).
    ``n_points`` points are sampled by area on each mesh (the result's scaled by ``scale`` about ``center``
    first, when given). Recall of a part: its reference points within ``tau`` of the result. Precision of a part:
    the result's points whose nearer part is this one, within ``tau`` of it. Exact point-to-triangle distances.
    Returns ``{"shell": {"precision", "recall", "fscore", "area_fraction"}, "rest": {...}}`` (``area_fraction``:
    of the reference's area; a part with no face has None for its scores)."""
    rng = np.random.default_rng(seed)
    on = shell_faces(ref, planes)
    pts = sample_surface(pred, n_points, rng)
    if scale is not None and center is not None:
        c = np.asarray(center, np.float64).reshape(3)
        pts = c + float(scale) * (pts - c)
        pred = scale_mesh_about(pred, c, float(scale))
    g, gf = sample_surface(ref, n_points, rng, return_faces=True)
    b = ref.bounds()
    origin = 0.5 * (b[0] + b[1])
    d_ref = _Surface(pred, origin).distance(g)
    parts = {"shell": on, "rest": ~on}
    d_part = {k: (_Surface(Mesh(ref.vertices, ref.colors, ref.faces[m]), origin).distance(pts) if m.any()
                  else np.full(len(pts), np.inf)) for k, m in parts.items()}
    nearer_shell = d_part["shell"] <= d_part["rest"]
    area = face_areas(ref)
    out: dict = {}
    for k, m in parts.items():
        mine = nearer_shell if k == "shell" else ~nearer_shell
        at = m[gf]
        frac = float(area[m].sum() / max(area.sum(), 1e-12))
        if not m.any() or not at.any() or not mine.any():
            out[k] = {"precision": None, "recall": None, "fscore": None, "area_fraction": frac}
            continue
        p = float((d_part[k][mine] < tau).mean())
        r = float((d_ref[at] < tau).mean())
        out[k] = {"precision": p, "recall": r, "fscore": 2 * p * r / (p + r) if p + r > 0 else 0.0,
                  "area_fraction": frac}
    return out


def wall_straightness(pred: Mesh, ref: Mesh, planes: Sequence[dict], n_points: int = 200_000, seed: int = 0, *,
                      scale: float | None = None, center=None, capture: float = WALL_CAPTURE,
                      min_points: int = 50) -> dict:
    """RMS distance (metres) of the result's surface to each true planar element of the shell.

    ``planes``: [{"name", "normal" (3,), "offset" (n . x = offset on it), "polygon" (k, 3), "holes"}] (as
    :meth:`text2room.synthetic.SyntheticRoom.planes` and ``run.json``'s "room" give them). ``n_points`` points
    are sampled by area on ``pred`` (scaled by ``scale`` about ``center`` first, when given). A point counts
    for plane j when it projects into j's polygon (outside its holes), lies within ``capture`` of j, j is the
    nearest such plane, and it is no farther from j than from the rest of the reference (the reference's
    faces that lie on no plane: furniture, fixtures, baseboards, curved walls, columns), so that a sofa
    against a wall does not count as the wall bending. The reference itself scores 0; a wall moved by 5 cm
    scores 0.05. Returns ``{"rms": {name: m or None (fewer than ``min_points`` points)}, "mean": {name: signed
    mean distance, m, positive into the room}, "n": {name: count}, "median_rms", "max_rms" (over the planes
    with a value), "missing" (the planes without one: nothing of the result within ``capture`` of them),
    "capture_m", "n_points"}``.
    """
    if not planes:
        raise ValueError("no planes to measure the walls against")
    rng = np.random.default_rng(seed)
    pts = sample_surface(pred, n_points, rng)
    if scale is not None and center is not None:
        c = np.asarray(center, np.float64).reshape(3)
        pts = c + float(scale) * (pts - c)
    on_any = shell_faces(ref, planes)  # the reference's faces on no plane: what a point may be nearer to
    dist = np.full((len(planes), len(pts)), np.inf)
    for j, pl in enumerate(planes):
        n = np.asarray(pl["normal"], np.float64)
        n = n / np.linalg.norm(n)
        off = float(pl["offset"])
        d = np.abs(pts @ n - off)
        cand = np.flatnonzero(d <= capture)
        cand = cand[_in_outline(pts[cand], pl)]
        dist[j, cand] = d[cand]
    best = dist.argmin(0)
    d_best = dist[best, np.arange(len(pts))]
    rest = ~on_any
    if rest.any():
        others = Mesh(ref.vertices, ref.colors, ref.faces[rest])
        b = ref.bounds()
        cand = np.flatnonzero(np.isfinite(d_best))
        d_other = np.full(len(pts), np.inf)
        d_other[cand] = _Surface(others, 0.5 * (b[0] + b[1])).distance(pts[cand])
        d_best = np.where(d_best <= d_other, d_best, np.inf)
    rms: dict = {}
    mean: dict = {}
    count: dict = {}
    for j, pl in enumerate(planes):
        sel = (best == j) & np.isfinite(d_best)
        n = np.asarray(pl["normal"], np.float64)
        signed = pts[sel] @ (n / np.linalg.norm(n)) - float(pl["offset"])
        count[pl["name"]] = int(sel.sum())
        ok = sel.sum() >= min_points
        rms[pl["name"]] = float(np.sqrt(np.mean(d_best[sel] ** 2))) if ok else None
        mean[pl["name"]] = float(signed.mean()) if ok else None
    vals = [v for v in rms.values() if v is not None]
    return {"rms": rms, "mean": mean, "n": count, "median_rms": float(np.median(vals)) if vals else None,
            "max_rms": float(np.max(vals)) if vals else None,
            "missing": [k for k, v in rms.items() if v is None], "capture_m": float(capture),
            "n_points": int(n_points)}
