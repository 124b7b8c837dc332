"""Adaptive observation distance (§3.4 'Generation Stage').

A pose of a predefined trajectory that stands too close to the geometry fused so far is moved back along its
look-at direction, ``T <- T - step · L``, while its mean rendered depth keeps growing; one that is still too
close after the last step is discarded. A trajectory whose entry names ``adaptive`` args (e.g. a sphere's
radius) steps those args instead. Poses are (4, 4) float64 world-to-camera matrices (OpenCV camera frame:
+z looks ahead), depths z-depth in metres.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .. import trajectories as traj
from ..camera import Intrinsics, View
from ..config import TrajectoryConfig
from .render import MeshRenderer, RasterRenderer, Render


def mean_depth(renderer: MeshRenderer | RasterRenderer, intrinsics: Intrinsics, E: np.ndarray) -> float:
    """Mean rendered z-depth (metres) of the pixels that see geometry from world-to-camera ``E``, rendered 48
    pixels wide; 0 if none does."""
    small = intrinsics.scaled(48, max(2, round(48 * intrinsics.height / intrinsics.width)))
    return rendered_mean_depth(renderer.render(View(small, E)))


def rendered_mean_depth(render: Render) -> float:
    """Mean z-depth (metres) of the pixels of ``render`` that see geometry; 0 if none does."""
    seen = ~render.mask
    return float(render.depth[seen].mean()) if seen.any() else 0.0


def adapt_pose(renderer: MeshRenderer | RasterRenderer, frame: traj.Frame, tc: TrajectoryConfig,
               intrinsics: Intrinsics, *, n_faces: int,
               whole_mesh: Callable[[], MeshRenderer | RasterRenderer],
               rendered: Render | None = None) -> np.ndarray | None:
    """``frame``'s world-to-camera pose, stepped back while the view is too close (mean rendered depth below
    ``tc.adaptive_min_depth``) and the mean depth keeps growing; ``None`` (discard) if still too close after
    the last step.

    ``renderer``: one of the current mesh for the frame's own view (its frustum's faces may be all it holds);
    ``n_faces``: the live faces of the mesh; ``whole_mesh``: makes a renderer of all of them (stepping back
    looks behind the view), called only when ``renderer`` holds fewer. ``rendered``: optionally the frame's
    own render at its pose (any size, e.g. the full frame the pipeline renders anyway): its mean depth then
    decides whether the view is too close, instead of a 48-pixel render (the steps back compare those)."""
    E = np.asarray(frame.world_to_camera, np.float64)
    if not tc.adaptive_distance or n_faces == 0:
        return E
    d = mean_depth(renderer, intrinsics, E) if rendered is None else rendered_mean_depth(rendered)
    if d == 0.0 or d >= tc.adaptive_min_depth:
        return E
    if rendered is not None:  # the steps compare 48-pixel renders: start from one
        d = mean_depth(renderer, intrinsics, E)
        if d == 0.0 or d >= tc.adaptive_min_depth:
            return E
    if renderer.n_scene_faces < n_faces:  # stepping back looks behind the view: the whole
        renderer = whole_mesh()            # mesh is needed
    args = traj.adaptive_values(frame) if frame.adaptive else None
    for _ in range(tc.adaptive_max_steps):
        if args is not None:  # the trajectory names the args to step (e.g. a sphere's radius)
            args = traj.advance_adaptive(frame, args)
            if args is None:
                break
            E_new = traj.pose_with_adaptive(frame, args)
        else:  # T <- T - step * L
            c2w = np.linalg.inv(E)
            c2w[:3, 3] -= tc.adaptive_step * c2w[:3, 2]
            E_new = np.linalg.inv(c2w)
        c_old, c_new = np.linalg.inv(E)[:3, 3], np.linalg.inv(E_new)[:3, 3]
        move = c_new - c_old
        dist = float(np.linalg.norm(move))
        if dist < 1e-9:
            break
        hit = renderer.cast(c_old[None], (move / dist)[None])["t_hit"][0]
        if hit < dist + 0.1:  # would pass through (or end at) existing geometry
            break
        d_new = mean_depth(renderer, intrinsics, E_new)
        if d_new <= d:
            break
        E, d = E_new, d_new
        if d >= tc.adaptive_min_depth:
            return E
    return E if d >= tc.adaptive_min_depth else None
