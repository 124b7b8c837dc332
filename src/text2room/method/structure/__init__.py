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

With ``structure.wall_views`` a plane that is not level (a wall at any angle, a sloped ceiling) goes not to
its sheet's mean but to the median of the frames' own views of it (:func:`wall_views`, taken as each frame is
pinned): a frame's raw prediction, scaled about its camera by one number, keeps its own proportions, and the frames'
errors are their own, where the mesh's wall is where the first frames that saw it put it. With ``wall_gauge =
'contact'`` a view takes no scale at all (:func:`contact_views`): the ray through the crease between the wall and
the floor (or a flat ceiling) in the prediction meets the floor's plane at the wall's foot. With ``wall_traces``
'lines' or 'floor' (the default) a vertical wall goes onto the line that its views' feet trace on the floor
(:func:`wall_traces`): its direction, too, from the feet, not from the detected plane; with 'floor' the floor's
height, too, where the walls' traces say it differs from the gravity views'.

Before that, with ``structure.gravity`` (:meth:`StructureStage.pin_frame`, called by
:meth:`text2room.run.pipeline.Text2RoomPipeline.step` after a frame's alignment), each frame's disparity scale and
shift are pinned to the scene's floor and flat ceiling (:mod:`.gravity`): one horizontal plane each, whose heights
are the median of many frames' own views. A chain of per-frame fits drifts; a plane that every frame sees near its
own camera does not. ``structure.correct_mesh = false`` keeps only this part.

First of all, with ``structure.denoise`` (:func:`denoise_depth`, called by the pipeline right after a frame's
depth is predicted), the prediction goes through an edge-preserving filter of its log-depth: triangulated at pixel
resolution, per-pixel noise would crumple each surface into several times its area and its normals into noise.

With ``structure.correct_frames`` (off by default) each new frame is also corrected before it is fused
(:func:`correct_frame`): a smooth log-depth field over the image holds its observed pixels on the mesh and moves
its new pixels that see a known plane (:func:`plane_targets`) onto it, and carries its furniture along.

Planes come from a plane source (``structure.planes``; :data:`PLANE_SOURCES`, :func:`register_plane_source`):
'detected' (the default) or one a caller registers, e.g. a benchmark's true planes (an oracle). Where no plane
has enough support nothing changes. Units: metres; planes as (unit normal n into the room, offset d) with
n · x = d on the plane.

The modules follow these parts: :mod:`.planes` (1, 2 and the plane sources), :mod:`.deform` (3), :mod:`.gravity`
(the floor and the ceiling), :mod:`.frames` (the per-frame correction), :mod:`.sheet` (the depth filter);
:class:`StructureStage`, here, composes them, and every public name is re-exported here
(``from text2room.method.structure import ...``; ``PLANE_SOURCES`` is the registry itself).
"""

from __future__ import annotations

import time

import numpy as np

from .deform import Displacement, fit_displacement
from .frames import correct_frame, plane_targets
from .gravity import (
    CREASE_SE,
    contact_views,
    crease_heights,
    estimate_heights,
    gravity_fit,
    gravity_heights,
    gravity_stride,
    oriented_points,
    wall_offsets,
    wall_traces,
    wall_views,
)
from .planes import (
    PLANE_SOURCES,
    SCORE_POINTS,
    Plane,
    PlaneSource,
    capture_sheet,
    detect_planes,
    merge_layers,
    plane_source,
    register_plane_source,
    sheet_curvature,
    smoothed_normals,
    snap_to_gravity,
    vertex_normals,
)
from .sheet import denoise_depth, noise_level

__all__ = [
    "CREASE_SE",
    "PLANE_SOURCES",
    "SCORE_POINTS",
    "Displacement",
    "Plane",
    "PlaneSource",
    "StructureStage",
    "capture_sheet",
    "contact_views",
    "correct_frame",
    "crease_heights",
    "denoise_depth",
    "detect_planes",
    "estimate_heights",
    "fit_displacement",
    "gravity_fit",
    "gravity_heights",
    "gravity_stride",
    "merge_layers",
    "noise_level",
    "oriented_points",
    "plane_source",
    "plane_targets",
    "register_plane_source",
    "sheet_curvature",
    "smoothed_normals",
    "snap_to_gravity",
    "vertex_normals",
    "wall_offsets",
    "wall_traces",
    "wall_views",
]


def _level_offsets(planes: list, offsets: np.ndarray, heights: dict, cfg) -> np.ndarray:
    """``offsets`` with the level plane nearest each of ``heights`` (the floor: normal up, n · x = y; a flat
    ceiling: normal down, n · x = -y), if one lies within ``cfg.gravity_window`` of it, moved onto it."""
    out = offsets.copy()
    c_level = np.cos(np.radians(cfg.gravity_snap_deg))
    for key, sign in (("floor", 1.0), ("ceiling", -1.0)):
        if key not in heights:
            continue
        cand = [j for j, pl in enumerate(planes) if sign * pl.normal[1] >= c_level
                and abs(sign * offsets[j] - heights[key]) <= cfg.gravity_window]
        if cand:
            j = min(cand, key=lambda i: abs(sign * offsets[i] - heights[key]))
            out[j] = sign * heights[key]
    return out


class StructureStage:
    """The ``structure`` stage of a pipeline (``cfg``: a :class:`~text2room.config.StructureConfig`)."""

    def __init__(self, cfg, seed: int = 0):
        self.cfg = cfg
        self.seed = seed

    def pin_frame(self, state, depth: np.ndarray, new_region: np.ndarray, view, fitted: bool,
                  raw: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
        """``(depth', figures)``: a frame's aligned ``depth`` ((H, W) z-depth in metres; ``new_region``: the pixels
        the frame adds; ``fitted``: whether it was aligned to the mesh) with its new pixels pinned to the scene's
        floor and flat ceiling (:func:`gravity_fit`). The frame's own views of them (:func:`gravity_heights`)
        join ``state.gravity_views`` first, from which the heights are estimated (:func:`estimate_heights`); the
        first frame, which is not aligned, only gives its views. With ``cfg.wall_views`` and ``raw`` (the frame's
        prediction before its alignment), its views of the mesh's walls (:func:`wall_views`, of ``state.planes``)
        join ``state.wall_views``. ``figures``: ``{"pixels", "scale", "shift"}``."""
        cfg = self.cfg
        k = gravity_stride(depth.shape, cfg.gravity_resolution)  # every k-th pixel is enough for 2 numbers
        points = oriented_points(depth, view, k)
        for key, y in gravity_heights(points, depth[k // 2::k, k // 2::k] > 0, view, cfg, stride=k).items():
            state.gravity_views.setdefault(key, []).append(y)
        heights = {**estimate_heights(state.gravity_views, cfg.gravity_window, cfg.gravity_min_frames),
                   **state.crease_heights}
        if cfg.wall_views and raw is not None and fitted and state.planes:
            observed = (depth > 0)[k // 2::k, k // 2::k] & ~np.asarray(new_region, bool)[k // 2::k, k // 2::k]
            state.wall_views.extend(wall_views(raw, points, observed, view, state.planes, cfg,
                                               floor_y=heights.get("floor"), ceiling_y=heights.get("ceiling"),
                                               stride=k))
        if not fitted or not heights:
            return depth, {"pixels": 0, "scale": 1.0, "shift": 0.0}
        return gravity_fit(depth, points, new_region, view, heights, cfg, stride=k)

    def detect(self, state) -> list:
        """The planes of ``state.fused`` now (from ``cfg.planes``'s source), for the per-frame correction."""
        if state.fused.n_faces == 0:
            return []
        return self._planes_of(state.fused)[3]

    def _planes_of(self, fused) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """The one lookup of ``cfg.planes``'s source, for both halves of the stage. Of a fused mesh with faces:
        ``(vertices (N, 3) float32, a view into its buffer; (N,) bool: the vertices of a live face; unit vertex
        normals (N, 3) of the live faces; the planes the source finds on them)``."""
        mesh = fused.view()
        used = np.zeros(mesh.n_vertices, bool)
        Nv = vertex_normals(mesh.vertices, mesh.faces, fused.alive, used)
        return mesh.vertices, used, Nv, plane_source(self.cfg.planes)(mesh.vertices, Nv, self.cfg)

    def after_trajectory(self, state) -> dict:
        """Detect the planes of ``state.fused`` and bend its vertices onto them (in place; weights and faces
        kept). With ``cfg.wall_views`` a plane that enough frames viewed (:func:`wall_offsets` of
        ``state.wall_views``) is moved to their views' median, not kept at its sheet's mean; with ``cfg.wall_traces``
        a vertical one onto its feet's line (:func:`wall_traces`), normal and offset. Returns figures for the
        run's stats: planes, captured vertices, median |move| (m), seconds, and with ``cfg.wall_views`` the planes
        moved to their views (``walls_moved``)."""
        t0 = time.perf_counter()
        cfg, fused = self.cfg, state.fused
        out = {"planes": 0, "captured": 0, "median_move_m": 0.0, **({"walls_moved": 0} if cfg.wall_views else {})}
        if fused.n_faces == 0:
            return {**out, "seconds": time.perf_counter() - t0}
        V, used, Nv, planes = self._planes_of(fused)  # V: a view into the buffer, written in place below
        state.planes, state.planes_at = planes, len(state.records)
        rng = np.random.default_rng(self.seed + 7919 * len(state.records))
        has_face = np.flatnonzero(Nv.any(axis=1))  # (unit normals: a vertex of no face has the zero vector)
        sample = has_face if len(has_face) <= cfg.max_samples else \
            np.sort(rng.choice(has_face, cfg.max_samples, replace=False))
        P = V[sample].astype(np.float64)
        N = smoothed_normals(P, Nv[sample], cfg.normal_neighbours)  # the surface's normal, not a pixel's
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
        offsets = np.array([pl.offset for pl in planes])
        normals = np.stack([pl.normal for pl in planes])
        est = estimate_heights(state.gravity_views, cfg.gravity_window, cfg.gravity_min_frames)  # the pinned heights
        if cfg.level_heights and cfg.gravity:  # the floor and a flat ceiling where the frames are pinned to them
            offsets = _level_offsets(planes, offsets, est, cfg)
        if cfg.wall_views:  # where the frames' own views put a wall, not where its first frames did
            heights = None
            traces: list = [None] * len(planes)
            feet = cfg.gravity and cfg.wall_gauge == "contact"
            if feet and (cfg.crease_heights or cfg.wall_traces != "off"):
                if cfg.wall_traces == "floor":  # the floor where the walls' traces are straightest
                    traces, floor = wall_traces(planes, state.wall_views, cfg, est)
                    state.crease_heights = {} if floor is None else {"floor": floor}
                elif cfg.crease_heights:
                    state.crease_heights = crease_heights(planes, state.wall_views, cfg, est)
                heights = {**est, **state.crease_heights}
                if cfg.wall_traces == "lines":  # the walls' traces with the floor as it is
                    traces, _ = wall_traces(planes, state.wall_views, cfg, heights, solve_floor=False)
                offsets = _level_offsets(planes, offsets, state.crease_heights, cfg)
            seen = wall_offsets(planes, state.wall_views, cfg, heights)
            moved = [j for j, d in enumerate(seen) if d is not None or traces[j] is not None]
            for j in moved:
                if traces[j] is not None:
                    normals[j], offsets[j] = traces[j]
                else:
                    offsets[j] = seen[j]
            out["walls_moved"] = len(moved)
        pn = normals[owner[sel]]
        po = offsets[owner[sel]]
        resid = po - (P[sel] * pn).sum(1)
        from ._kernels import kernels

        bounds = kernels().masked_bounds(V, used)  # of the live faces' vertices (no copy of them)
        field = fit_displacement(P[sel], pn, resid, bounds, step=cfg.grid, smoothness=cfg.smoothness)
        moved = field.apply(V)  # every vertex, in place
        out.update(planes=len(planes), captured=int(len(sel)), median_move_m=float(np.median(moved[used])))
        return {**out, "seconds": time.perf_counter() - t0}
