"""Evaluation of a generated room: geometry against a reference, holes, stretched faces, novel views, CLIP.

Data forms (see :mod:`text2room.camera` for the camera convention, :mod:`text2room.mesh` for meshes):

* points: (n, 3) float64 world coordinates in metres.
* images: (H, W, 3) float32 RGB in [0, 1]; views: :class:`text2room.camera.View`.

Metrics
-------
* **Geometry** (:func:`geometry_metrics`): ``n_points`` points are sampled uniformly by area on each mesh;
  distances are **exact point-to-triangle distances** to the other mesh (open3d
  ``RaycastingScene.compute_distance``, float32, coordinates centred first), not nearest-sample distances.
  ``accuracy`` = mean distance pred -> ref, ``completeness`` = mean distance ref -> pred,
  ``chamfer_l1`` = (accuracy + completeness) / 2, ``precision@τ`` / ``recall@τ`` = fraction of pred / ref
  points closer than τ to the other mesh, ``fscore@τ`` their harmonic mean.
* **Scale** (:func:`best_scale_about`): generated rooms have an arbitrary metric scale, fixed by the first
  depth prediction. The best single scale ``s`` about the first camera centre ``c``
  (``p' = c + s (p - c)``) minimises the Chamfer distance; the geometry metrics are reported raw and after
  that scale (``*_scaled`` keys, plus ``scale``).
* **Hole ratio** (:func:`hole_ratio`): fraction of pixels that see no surface, over random views inside
  the room (:func:`random_views_inside`).
* **Stretched faces** (:func:`stretched_face_ratio`): fraction of faces with an edge longer than
  δ_edge (the fusion filter of §3.3), optionally also those seen at a grazing angle.
* **Novel views** (:func:`novel_view_metrics`): PSNR / SSIM of renders of the result against renders of
  the reference from the same views.
* **CLIP score** (:class:`ClipScorer`) and **Inception score** (:class:`InceptionScorer`) need model
  weights; when they cannot be loaded, :class:`MetricUnavailable` is raised and :func:`evaluate_run`
  records ``{"skipped": "<reason>"}`` — a metric is never faked.

:func:`evaluate_run` evaluates a run directory and writes ``metrics.json``; :func:`format_table` prints it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from .camera import Intrinsics, View, pose_from_yaw_pitch
from .config import FusionConfig
from .errors import Text2RoomError
from .mesh import Mesh
from .render import MeshRenderer, Render

DEFAULT_CLIP_MODEL = "openai/clip-vit-base-patch16"
DISTANCE_METHOD = "exact point-to-triangle (open3d RaycastingScene.compute_distance)"
PSNR_CAP_DB = 100.0
"""Per-view PSNR is capped at this many dB before averaging (identical views would give inf)."""


class MetricUnavailable(Text2RoomError, RuntimeError):
    """A metric cannot be computed here (a model or package is missing); ``reason`` is one line.
    :func:`evaluate_run` records it as the metric's ``skipped`` reason."""

    exit_code = 3

    def __init__(self, reason: str):
        reason = " ".join(str(reason).split()) or "unavailable"
        super().__init__(reason)
        self.reason = reason


# --------------------------------------------------------------------------------------------------------
# Surface sampling and distances
# --------------------------------------------------------------------------------------------------------


def face_areas(mesh: Mesh) -> np.ndarray:
    """(M,) float64 triangle areas in m²."""
    tri = mesh.vertices[mesh.faces].astype(np.float64)
    return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


def sample_surface(mesh: Mesh, n: int, rng: np.random.Generator | int | None = None,
                   return_faces: bool = False):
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
        from ._o3d import o3d

        if not mesh.n_faces:
            raise ValueError("cannot measure distances to a mesh with no faces")
        self._o3d = o3d
        self.origin = np.asarray(origin, np.float64)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(mesh.vertices.astype(np.float64) - self.origin, np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(mesh.faces, np.uint32)),
        )

    def distance(self, points: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 3) - self.origin, np.float32)
        if not len(q):
            return np.zeros(0)
        return self._scene.compute_distance(self._o3d.core.Tensor(q)).numpy().astype(np.float64)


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
        from scipy.spatial import cKDTree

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
        from scipy.optimize import minimize_scalar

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
        res = minimize_scalar(lambda t: self.approx_chamfer(math.exp(t), c, idx), bounds=(a, b),
                              method="bounded", options={"xatol": 1e-4})
        t0 = float(res.x)
        # 2. refine on exact point-to-triangle distances
        idx = idx[: min(len(idx), n_refine)]

        def exact_chamfer(t):
            dp, dr = self.exact(math.exp(t), c, idx)
            return 0.5 * float(dp.mean() + dr.mean())

        a, b = max(lo, t0 - 0.03), min(hi, t0 + 0.03)
        res = minimize_scalar(exact_chamfer, bounds=(a, b), method="bounded", options={"xatol": 1e-4})
        return float(math.exp(res.x))


def geometry_metrics(pred: Mesh, ref: Mesh, n_points: int = 200_000, thresholds: Sequence[float] = (0.05,),
                     seed: int = 0, center=None, scale_bounds: tuple[float, float] = (0.5, 2.0)) -> dict:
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


# --------------------------------------------------------------------------------------------------------
# Views inside the room and hole ratio
# --------------------------------------------------------------------------------------------------------


def _points_in_polygon(xz: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: (n,) bool, points (n, 2) inside the polygon (m, 2)."""
    x, z = xz[:, :1], xz[:, 1:]
    a, b = poly, np.roll(poly, -1, axis=0)
    crosses = (a[:, 1] > z) != (b[:, 1] > z)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[:, 0] + (z - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (crosses & (x < x_at)).sum(1) % 2 == 1


def _distance_to_polygon_edges(xz: np.ndarray, poly: np.ndarray) -> np.ndarray:
    a, b = poly[None], np.roll(poly, -1, axis=0)[None]
    ab = b - a
    t = np.clip(((xz[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0, 1)
    return np.linalg.norm(xz[:, None] - (a + t[..., None] * ab), axis=-1).min(1)


def room_free_point_sampler(floor_y: float, ceiling_y: float, footprint, margin: float = 0.3
                            ) -> Callable[[int, np.random.Generator], np.ndarray]:
    """``sample_free_points(n, rng) -> (n, 3)`` for a room given as a floor polygon ``footprint``
    [[x, z], ...] between heights ``floor_y`` and ``ceiling_y``: uniform inside, at least ``margin`` metres
    from the walls, floor and ceiling."""
    poly = np.asarray(footprint, np.float64).reshape(-1, 2)
    if len(poly) < 3:
        raise ValueError(f"room footprint needs at least 3 corners, got {len(poly)}")
    y0, y1 = float(floor_y) + margin, float(ceiling_y) - margin
    if not y0 < y1:
        raise ValueError(f"room from y={floor_y} to y={ceiling_y} has no room for a {margin} m margin")
    lo, hi = poly.min(0), poly.max(0)

    def sample_free_points(n: int, rng: np.random.Generator) -> np.ndarray:
        out, have = [], 0
        for _ in range(200):
            xz = lo + rng.random((max(4 * n, 64), 2)) * (hi - lo)
            xz = xz[_points_in_polygon(xz, poly)]
            xz = xz[_distance_to_polygon_edges(xz, poly) > margin]
            y = rng.uniform(y0, y1, len(xz))
            out.append(np.stack([xz[:, 0], y, xz[:, 1]], -1))
            have += len(xz)
            if have >= n:
                break
        pts = np.concatenate(out)
        if len(pts) < n:
            raise ValueError(f"room footprint leaves no space {margin} m away from its walls")
        return pts[:n]

    return sample_free_points


def bounding_box_sampler(mesh: Mesh, shrink: float = 0.2) -> Callable[[int, np.random.Generator], np.ndarray]:
    """``sample_free_points(n, rng)``: uniform in the mesh's bounding box scaled by ``1 - shrink`` about its
    centre (``shrink`` = 0.2 removes 10 % of each extent on either side)."""
    b = mesh.bounds().astype(np.float64)
    mid, half = 0.5 * (b[0] + b[1]), 0.5 * (b[1] - b[0]) * (1 - shrink)

    def sample_free_points(n: int, rng: np.random.Generator) -> np.ndarray:
        return mid - half + rng.random((n, 3)) * 2 * half

    return sample_free_points


def random_views_inside(room_or_sampler, n: int = 60, intrinsics: Intrinsics | None = None, seed: int = 0,
                        pitch_range: tuple[float, float] = (-30.0, 30.0), avoid: Mesh | None = None,
                        min_distance: float = 0.3, shrink: float = 0.2) -> list[View]:
    """``n`` random cameras inside a room, with yaw uniform in [0, 360) and pitch uniform in ``pitch_range``
    degrees (:func:`text2room.camera.pose_from_yaw_pitch`).

    ``room_or_sampler`` gives the positions:

    * a callable ``sample_free_points(n, rng) -> (n, 3)``, or an object with such a method;
    * a room dict ``{"floor_y", "ceiling_y", "footprint": [[x, z], ...]}`` (:func:`room_free_point_sampler`);
    * a :class:`Mesh` (a plain reference mesh): uniform in its bounding box shrunk by ``shrink`` (20 %),
      kept only if farther than ``min_distance`` (0.3 m) from its surface.

    Positions closer than ``min_distance`` to ``avoid`` (a mesh) are rejected as well.
    ``intrinsics`` default to 256 x 256 pixels with a 55° field of view.
    """
    rng = np.random.default_rng(seed)
    intrinsics = intrinsics or Intrinsics.from_fov(55.0, 256, 256)
    if isinstance(room_or_sampler, Mesh):
        avoid = avoid if avoid is not None else room_or_sampler
        sampler = bounding_box_sampler(room_or_sampler, shrink)
    elif isinstance(room_or_sampler, dict):
        missing = {"floor_y", "ceiling_y", "footprint"} - set(room_or_sampler)
        if missing:
            raise ValueError(f"room description lacks {', '.join(sorted(missing))}")
        sampler = room_free_point_sampler(room_or_sampler["floor_y"], room_or_sampler["ceiling_y"],
                                          room_or_sampler["footprint"], margin=min_distance)
    elif hasattr(room_or_sampler, "sample_free_points"):
        sampler = room_or_sampler.sample_free_points
    elif callable(room_or_sampler):
        sampler = room_or_sampler
    else:
        raise TypeError("random_views_inside needs a sample_free_points callable, a room dict or a Mesh, "
                        f"got {type(room_or_sampler).__name__}")
    surface = None
    if avoid is not None and avoid.n_faces:
        b = avoid.bounds()
        surface = _Surface(avoid, 0.5 * (b[0] + b[1]))
    found, have = [], 0
    for _ in range(100):
        pts = np.asarray(sampler(max(2 * (n - have), 16), rng), np.float64).reshape(-1, 3)
        if surface is not None:
            pts = pts[surface.distance(pts) > min_distance]
        found.append(pts)
        have += len(pts)
        if have >= n:
            break
    pts = np.concatenate(found)[:n]
    if len(pts) < n:
        raise ValueError(f"found only {len(pts)} of {n} camera positions at least {min_distance} m from the surface")
    yaw = rng.uniform(0.0, 360.0, n)
    pitch = rng.uniform(pitch_range[0], pitch_range[1], n)
    return [View(intrinsics, pose_from_yaw_pitch(p, y, a)) for p, y, a in zip(pts, yaw, pitch)]


def _renderer(mesh_or_renderer) -> MeshRenderer:
    return mesh_or_renderer if isinstance(mesh_or_renderer, MeshRenderer) else MeshRenderer(mesh_or_renderer)


def render_views(mesh_or_renderer, views: Sequence[View]) -> list[Render]:
    r = _renderer(mesh_or_renderer)
    return [r.render(v) for v in views]


def hole_ratio(mesh_or_renderer, views: Sequence[View], renders: Sequence[Render] | None = None) -> float:
    """Fraction of pixels, over all ``views``, whose ray hits no surface. Pass ``renders`` to reuse them."""
    renders = renders if renders is not None else render_views(mesh_or_renderer, views)
    if not len(renders):
        raise ValueError("hole_ratio needs at least one view")
    return float(np.mean([r.mask.mean() for r in renders]))


# --------------------------------------------------------------------------------------------------------
# Stretched faces
# --------------------------------------------------------------------------------------------------------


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
    tri = mesh.vertices[mesh.faces].astype(np.float64)
    edges = np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=-1)  # (M, 3)
    bad = (edges > edge_threshold).any(1)
    if view_dirs is not None:
        v = np.asarray(view_dirs, np.float64)
        if v.shape != (mesh.n_faces, 3):
            raise ValueError(f"view_dirs must be ({mesh.n_faces}, 3), got {v.shape}")
        v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
        bad |= (mesh.face_normals() * v).sum(1) <= normal_threshold
    return float(bad.mean())


# --------------------------------------------------------------------------------------------------------
# Image metrics
# --------------------------------------------------------------------------------------------------------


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
    for p, r in zip(pred, ref):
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


# --------------------------------------------------------------------------------------------------------
# Model-based scores
# --------------------------------------------------------------------------------------------------------


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}".strip().rstrip(":")


def _hub_unreachable() -> str | None:
    """Why the Hugging Face hub cannot be reached (its host name does not resolve), or None if it may be.

    Checked before a download so that an offline machine fails at once instead of after minutes of retries.
    Behind a proxy nothing is checked.
    """
    import os
    import socket
    from urllib.parse import urlparse

    if os.environ.get("HF_HUB_OFFLINE", "").lower() in ("1", "true", "yes"):
        return "HF_HUB_OFFLINE is set"
    if any(os.environ.get(k) for k in ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy")):
        return None
    host = urlparse(os.environ.get("HF_ENDPOINT") or "https://huggingface.co").hostname or "huggingface.co"
    try:
        socket.getaddrinfo(host, 443)
    except OSError as err:
        return f"{host} is unreachable ({err.strerror or err})"
    return None


def _load_pretrained(what: str, model_id: str, loaders: Sequence[Callable]) -> list:
    """``[load(model_id, local_files_only=...) for load in loaders]``: from a folder or the local cache
    first, then from the hub if it is reachable; any failure raises :class:`MetricUnavailable`."""
    path = Path(model_id).expanduser()
    if model_id.startswith(("/", "./", "../", "~", ".\\")) and not path.exists():
        raise MetricUnavailable(f"cannot load {what} '{model_id}': no such folder")
    try:
        return [load(model_id, local_files_only=True) for load in loaders]
    except Exception as err:  # noqa: BLE001 - any loading failure makes the metric unavailable
        local_error = err
    offline = _hub_unreachable()
    if path.exists() or offline:
        why = _first_line(local_error) if not offline else f"not in the local cache and {offline}"
        raise MetricUnavailable(f"cannot load {what} '{model_id}': {why}") from None
    try:
        return [load(model_id, local_files_only=False) for load in loaders]
    except Exception as err:  # noqa: BLE001
        raise MetricUnavailable(f"cannot load {what} '{model_id}': {_first_line(err)}") from None


def _to_uint8(images) -> list[np.ndarray]:
    out = []
    for im in images:
        im = np.asarray(im)
        if im.ndim != 3 or im.shape[2] != 3:
            raise ValueError(f"expected (H, W, 3) images, got {im.shape}")
        if im.dtype != np.uint8:
            im = (np.clip(im.astype(np.float32), 0, 1) * 255).round().astype(np.uint8)
        out.append(im)
    if not out:
        raise ValueError("no images to score")
    return out


def _pixel_batches(image_processor, images, batch_size: int, device):
    """Model-ready ``pixel_values`` tensors for ``images`` ((H, W, 3) float in [0, 1]), ``batch_size`` at a time."""
    ims = _to_uint8(images)
    for i in range(0, len(ims), batch_size):
        yield image_processor(images=ims[i:i + batch_size], return_tensors="pt")["pixel_values"].to(device)


class ClipScorer:
    """CLIP score of images against a prompt with a transformers CLIP model (``CLIPModel`` + its tokenizer and
    image processor).

    ``score`` is the mean over images of 100·cos(image embedding, text embedding) — plain cosine, **not**
    clamped at 0 (torchmetrics clamps), so the value lies in [-100, 100].
    Loading failure (missing package, weights or network) raises :class:`MetricUnavailable`.
    """

    def __init__(self, model_id_or_path: str = DEFAULT_CLIP_MODEL, device: str = "cpu", batch_size: int = 16):
        try:
            import torch
            from transformers import AutoImageProcessor, AutoTokenizer, CLIPModel
        except ImportError as err:
            raise MetricUnavailable(f"CLIP score needs torch and transformers (pip install 'text2room[models]'): "
                                    f"{_first_line(err)}") from None
        self._torch = torch
        self.model_id = str(model_id_or_path)
        self.device = device
        self.batch_size = batch_size
        self.model, self.tokenizer, self.image_processor = _load_pretrained(
            "CLIP model", self.model_id,
            [CLIPModel.from_pretrained, AutoTokenizer.from_pretrained, AutoImageProcessor.from_pretrained])
        self.model = self.model.eval().to(device)

    def text_embedding(self, prompt: str):
        torch = self._torch
        max_len = getattr(self.model.config.text_config, "max_position_embeddings", 77)
        tok = self.tokenizer([prompt], padding=True, truncation=True, max_length=max_len, return_tensors="pt")
        with torch.no_grad():
            e = self.model.get_text_features(input_ids=tok["input_ids"].to(self.device),
                                             attention_mask=tok["attention_mask"].to(self.device))
        e = e if isinstance(e, torch.Tensor) else e.pooler_output  # transformers >= 5 returns an output object
        return torch.nn.functional.normalize(e.float(), dim=-1)

    def image_embeddings(self, images):
        torch = self._torch
        out = []
        for px in _pixel_batches(self.image_processor, images, self.batch_size, self.device):
            with torch.no_grad():
                e = self.model.get_image_features(pixel_values=px)
            e = e if isinstance(e, torch.Tensor) else e.pooler_output
            out.append(torch.nn.functional.normalize(e.float(), dim=-1))
        return torch.cat(out)

    def score(self, images: Sequence[np.ndarray], prompt: str) -> float:
        """Mean over ``images`` ((H, W, 3) float32 in [0, 1] or uint8) of 100·cos(image, ``prompt``)."""
        cos = self.image_embeddings(images) @ self.text_embedding(prompt).T
        return float(100.0 * cos.mean())


def inception_score_from_probs(probs: np.ndarray, eps: float = 1e-12) -> float:
    """IS = exp(E_x KL(p(y|x) || p(y))) of class probabilities (n, k) (rows summing to 1)."""
    p = np.asarray(probs, np.float64)
    if p.ndim != 2 or not len(p):
        raise ValueError(f"expected class probabilities (n, k), got {p.shape}")
    py = p.mean(0, keepdims=True)
    kl = (p * (np.log(p + eps) - np.log(py + eps))).sum(1)
    return float(np.exp(kl.mean()))


class InceptionScorer:
    """Inception score exp(E_x KL(p(y|x) || p(y))) of a set of images.

    ``model_id_or_path=None`` uses torchmetrics' ``InceptionScore`` (FID Inception-v3 weights, which
    torch-fidelity downloads); a path or hub id instead loads a transformers image classification model
    (``AutoModelForImageClassification`` + ``AutoImageProcessor``) whose softmax is p(y|x).
    Loading failure raises :class:`MetricUnavailable`.
    """

    def __init__(self, model_id_or_path: str | None = None, device: str = "cpu", batch_size: int = 16):
        self.device, self.batch_size, self.model_id = device, batch_size, model_id_or_path
        try:
            import torch
        except ImportError:
            raise MetricUnavailable("Inception score needs torch (pip install 'text2room[models]')") from None
        self._torch = torch
        if model_id_or_path is None:
            try:
                from torchmetrics.image.inception import InceptionScore
            except ImportError as err:
                raise MetricUnavailable(f"Inception score needs torchmetrics and torch-fidelity (pip install "
                                        f"torchmetrics torch-fidelity) or a classifier path: {_first_line(err)}"
                                        ) from None
            try:
                self._metric = InceptionScore(normalize=True, splits=1).to(device)
            except Exception as err:  # noqa: BLE001
                raise MetricUnavailable(f"cannot load the Inception-v3 weights: {_first_line(err)}") from None
            self._kind = "torchmetrics"
        else:
            try:
                from transformers import AutoImageProcessor, AutoModelForImageClassification
            except ImportError as err:
                raise MetricUnavailable(f"Inception score with a classifier needs transformers: {_first_line(err)}"
                                        ) from None
            self.model, self.image_processor = _load_pretrained(
                "image classifier", str(model_id_or_path),
                [AutoModelForImageClassification.from_pretrained, AutoImageProcessor.from_pretrained])
            self.model = self.model.eval().to(device)
            self._kind = "transformers"

    def class_probabilities(self, images) -> np.ndarray:
        """(n, k) p(y|x) of the transformers classifier."""
        torch = self._torch
        out = []
        for px in _pixel_batches(self.image_processor, images, self.batch_size, self.device):
            with torch.no_grad():
                logits = self.model(pixel_values=px).logits
            out.append(torch.softmax(logits.float(), -1).cpu().numpy())
        return np.concatenate(out)

    def score(self, images: Sequence[np.ndarray]) -> float:
        if self._kind == "transformers":
            return inception_score_from_probs(self.class_probabilities(images))
        torch = self._torch
        x = torch.from_numpy(np.stack(_to_uint8(images))).permute(0, 3, 1, 2).float() / 255.0
        self._metric.reset()
        self._metric.update(x.to(self.device))
        return float(self._metric.compute()[0])


# --------------------------------------------------------------------------------------------------------
# A run directory
# --------------------------------------------------------------------------------------------------------


def check_run_id(run_dir: Path, info: dict) -> None:
    """Raise Text2RoomError if a mesh of ``run_dir`` was written by another run than its ``run.json``."""
    from .export import ply_run_id

    run_id = info.get("run_id")
    if run_id is None:  # a folder written before run ids
        return
    for name in ("mesh.ply", "mesh_stage1.ply", "mesh_stage2.ply", "ground_truth.ply"):
        path = run_dir / name
        if path.is_file() and ply_run_id(path) != run_id:
            raise Text2RoomError(f"{path} is not from the run in {run_dir / 'run.json'} (the folder mixes two runs): "
                                 f"regenerate it with --overwrite")


def load_mesh(path: str | Path) -> Mesh:
    """Read a triangle mesh (PLY, OBJ, GLB, ...) with trimesh, keeping vertex colours (grey without)."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise Text2RoomError(f"mesh file not found: {path}")
    try:
        tm = trimesh.load(str(path), process=False, force="mesh")
    except Exception as err:  # noqa: BLE001
        raise Text2RoomError(f"cannot read mesh {path}: {_first_line(err)}") from None
    vertices = np.asarray(getattr(tm, "vertices", np.zeros((0, 3))))
    if len(vertices) and not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices).all(axis=1)).sum())
        raise Text2RoomError(f"{path} has {bad:,} vertices that are NaN or inf")
    if not hasattr(tm, "faces") or not len(tm.faces):
        raise Text2RoomError(f"{path} holds no triangles")
    return Mesh.from_trimesh(tm)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    return x


def _save_png(path: Path, rgb: np.ndarray):
    import cv2

    im = (np.clip(rgb, 0, 1) * 255).round().astype(np.uint8)
    if not cv2.imwrite(str(path), cv2.cvtColor(im, cv2.COLOR_RGB2BGR)):
        raise Text2RoomError(f"cannot write image {path} (is the disk full?)")


def evaluate_run(run_dir: str | Path, reference: str | Path | Mesh | None = None, n_views: int = 60,
                 seed: int = 0, clip_model: str | None = DEFAULT_CLIP_MODEL,
                 thresholds: Sequence[float] = (0.05, 0.1), n_points: int = 200_000, resolution: int = 256,
                 fov_deg: float = 55.0, inception_model: str | None = None, device: str = "cpu",
                 save_views: bool = True) -> dict:
    """Evaluate ``run_dir/mesh.ply`` and write ``run_dir/metrics.json``; returns the same dict.

    * Reference: ``reference`` (path or Mesh), else ``run_dir/ground_truth.ply`` if present; without one the
      geometry and novel-view metrics are ``{"skipped": ...}``.
    * ``run_dir/run.json`` (optional) gives ``"prompt"`` (for CLIP), ``"first_camera_center"`` [x, y, z]
      (the centre of the scale fit) and optionally ``"room": {"floor_y", "ceiling_y", "footprint"}`` for the
      camera positions; otherwise they come from the reference's (else the result's) bounding box.
    * ``n_views`` random views at ``resolution``² pixels give the hole ratio, the novel-view metrics and the
      CLIP / Inception images; the result's renders are saved as ``run_dir/eval_views/view_XXX.png`` with
      their cameras in ``eval_views/cameras.json``, so that they can be re-scored with other models.
    * ``clip_model=None`` skips the CLIP score; a model that cannot be loaded is recorded as skipped.
    """
    run_dir = Path(run_dir)
    if isinstance(n_views, bool) or not isinstance(n_views, int) or n_views < 1:
        raise Text2RoomError(f"the number of views must be a positive integer, got {n_views!r}")
    if not run_dir.is_dir():
        raise Text2RoomError(f"run folder not found: {run_dir}")
    # 1. inputs
    pred = load_mesh(run_dir / "mesh.ply")
    info = {}
    if (run_dir / "run.json").is_file():
        try:
            info = json.loads((run_dir / "run.json").read_bytes().decode("utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise Text2RoomError(f"{run_dir / 'run.json'} is not valid JSON: {getattr(err, 'msg', err)}") from None
        check_run_id(run_dir, info)
    ref, ref_path = None, None
    if isinstance(reference, Mesh):
        ref, ref_path = reference, "<mesh>"
    elif reference is not None:
        ref, ref_path = load_mesh(reference), str(reference)
    elif (run_dir / "ground_truth.ply").is_file():
        ref, ref_path = load_mesh(run_dir / "ground_truth.ply"), str(run_dir / "ground_truth.ply")
    prompt = info.get("prompt")
    center = info.get("first_camera_center")
    room = info.get("room")
    metrics: dict = {"mesh": str(run_dir / "mesh.ply"), "reference": ref_path, "prompt": prompt,
                     "n_vertices": pred.n_vertices, "n_faces": pred.n_faces}

    # 2. geometry against the reference
    if ref is None:
        metrics["geometry"] = {"skipped": "no reference mesh (pass --reference or add ground_truth.ply)"}
    else:
        geo = geometry_metrics(pred, ref, n_points, thresholds, seed, center=center)
        if center is None:
            geo["scale"] = {"skipped": "run.json has no first_camera_center"}
        metrics["geometry"] = geo

    # 3. views: the room, else the reference's / the result's bounding box
    intr = Intrinsics.from_fov(fov_deg, resolution, resolution)
    if room is not None:
        views = random_views_inside(room, n_views, intr, seed, avoid=ref if ref is not None else pred)
        source = "room"
    else:
        views = random_views_inside(ref if ref is not None else pred, n_views, intr, seed)
        source = "reference bounding box" if ref is not None else "result bounding box"
    metrics["views"] = {"n": n_views, "width": resolution, "height": resolution, "fov_deg": fov_deg,
                        "seed": seed, "positions": source}
    # the views live in the reference's frame; the first frame fixed the result's scale, so the result is
    # brought to the reference's scale about the first camera centre before it is rendered from them
    scale = metrics.get("geometry", {}).get("scale") if isinstance(metrics.get("geometry"), dict) else None
    if isinstance(scale, float) and center is not None:
        pred = scale_mesh_about(pred, center, scale)
        metrics["views"]["result_scaled_by"] = scale
    pred_renders = render_views(pred, views)

    # 4. holes, stretched faces, novel views
    metrics["hole_ratio"] = hole_ratio(None, views, pred_renders)
    metrics["stretched_face_ratio"] = stretched_face_ratio(pred)
    if ref is None:
        metrics["novel_view"] = {"skipped": "no reference mesh"}
    else:
        ref_renders = render_views(ref, views)
        metrics["reference_hole_ratio"] = hole_ratio(None, views, ref_renders)
        metrics["novel_view"] = _novel_view_from_renders(pred_renders, ref_renders)

    # 5. renders for prompt faithfulness
    images = [r.rgb for r in pred_renders]
    if save_views:
        out = run_dir / "eval_views"
        out.mkdir(exist_ok=True)
        for i, im in enumerate(images):
            _save_png(out / f"view_{i:03d}.png", im)
        cams = {"fov_deg": fov_deg, "width": resolution, "height": resolution,
                "intrinsics": intr.matrix.tolist(), "convention": "world_to_camera, OpenCV camera frame, +y up",
                "views": [{"file": f"view_{i:03d}.png", "world_to_camera": v.world_to_camera.tolist()}
                          for i, v in enumerate(views)]}
        (out / "cameras.json").write_text(json.dumps(cams, indent=1))

    # 6. model-based scores
    if clip_model is None:
        metrics["clip_score"] = {"skipped": "disabled"}
    elif not prompt:
        metrics["clip_score"] = {"skipped": "run.json has no prompt"}
    else:
        try:
            metrics["clip_score"] = ClipScorer(clip_model, device).score(images, prompt)
        except MetricUnavailable as err:
            metrics["clip_score"] = {"skipped": err.reason}
    try:
        metrics["inception_score"] = InceptionScorer(inception_model, device).score(images)
    except MetricUnavailable as err:
        metrics["inception_score"] = {"skipped": err.reason}

    metrics = _jsonable(metrics)
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False))
    return metrics


_UNITS = {"accuracy": "m", "completeness": "m", "chamfer_l1": "m", "depth_l1": "m", "psnr": "dB"}


def _flatten(d: dict, prefix: str = "") -> list[tuple[str, object]]:
    rows = []
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and "skipped" not in v:
            rows += _flatten(v, f"{name}.")
        else:
            rows.append((name, v))
    return rows


def format_table(metrics: dict) -> str:
    """A two-column text table of the numeric metrics (and skipped ones with their reason)."""
    rows = []
    for name, v in _flatten(metrics):
        if isinstance(v, dict) and "skipped" in v:
            rows.append((name, f"skipped: {v['skipped']}"))
        elif isinstance(v, bool) or v is None:
            continue
        elif isinstance(v, (int, float)):
            if name.endswith(("n_points", "n_vertices", "n_faces", ".n", ".width", ".height", ".seed", "n_views")):
                continue
            unit = _UNITS.get(name.split(".")[-1].replace("_scaled", ""), "")
            rows.append((name + (f" ({unit})" if unit else ""), f"{v:.4f}" if isinstance(v, float) else str(v)))
    if not rows:
        return "(no metrics)"
    w = max(len(n) for n, _ in rows)
    return "\n".join([f"{'metric':<{w}}  value", f"{'-' * w}  -----"] + [f"{n:<{w}}  {v}" for n, v in rows])
