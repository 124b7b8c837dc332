"""The completion stage (§3.4 'Completion Stage'): viewpoint selection and its inpainting rounds.

The scene's bounding box is divided into uniform cells; in each cell random poses are sampled, those too
close to the geometry (or outside the scene) are discarded, and the one that sees the most unobserved
pixels is kept — if it sees at least ``min_unobserved_pixels`` and at most ``max_unobserved_ratio`` of its
image unobserved (more means it looks out of the scene). Each round (:func:`completion_rounds`) then
inpaints, in that order, the selected poses that still see holes, with dilated masks. Poses are
world-to-camera, OpenCV frame.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import trajectories as traj
from ..camera import Intrinsics, View, pose_from_yaw_pitch
from ..config import CompletionConfig
from ..mesh import Mesh
from ..progress import progress_bar
from .render import MeshRenderer, RasterRenderer

# 14 directions: the 6 axes and the 8 diagonals
_PROBE_DIRS = np.concatenate([np.eye(3), -np.eye(3), np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)])
_PROBE_DIRS = _PROBE_DIRS / np.linalg.norm(_PROBE_DIRS, axis=1, keepdims=True)


@dataclass
class Candidate:
    view: View
    unobserved_pixels: int
    """Estimated at full resolution."""
    unobserved_ratio: float
    cell: tuple[int, int, int]


def inside_scene(renderer: MeshRenderer, points: np.ndarray) -> np.ndarray:
    """(n,) bool: points that see the front side (the camera-facing side) of most surfaces around them.

    Fused faces face the cameras that made them, i.e. into the room; from outside, rays hit back sides.
    """
    points = np.asarray(points, np.float64).reshape(-1, 3)
    n = len(points)
    origins = np.repeat(points, len(_PROBE_DIRS), axis=0)
    dirs = np.tile(_PROBE_DIRS, (n, 1))
    hit = renderer.cast(origins, dirs)
    ids = hit["primitive_ids"]
    ok = ids >= 0
    facing = np.zeros(len(ids))
    facing[ok] = -(renderer.mesh.face_normals(ids[ok]) * dirs[ok]).sum(1)  # > 0: front side seen
    front = (facing > 0).reshape(n, -1).sum(1)
    back = (ok & (facing <= 0)).reshape(n, -1).sum(1)
    return front > 2 * back


def sample_candidates(renderer: MeshRenderer, intrinsics: Intrinsics, cfg: CompletionConfig, rng: np.random.Generator):
    """Best candidate pose per cell (see the module docstring); sorted by unobserved pixels, descending."""
    lo, hi = renderer.mesh.bounds()
    margin = 0.1 * (hi - lo)
    lo, hi = lo + margin, hi - margin
    counts = np.maximum(1, np.ceil((hi - lo) / cfg.voxel_size).astype(int))
    cell = (hi - lo) / counts
    score_K = intrinsics.scaled(cfg.score_resolution,
                                max(2, round(cfg.score_resolution * intrinsics.height / intrinsics.width)))
    pixel_scale = (intrinsics.width * intrinsics.height) / (score_K.width * score_K.height)
    best: list[Candidate] = []
    for ix in range(counts[0]):
        for iy in range(counts[1]):
            for iz in range(counts[2]):
                corner = lo + cell * np.array([ix, iy, iz])
                pos = corner + rng.random((cfg.samples_per_cell, 3)) * cell
                yaw = rng.uniform(0, 360, cfg.samples_per_cell)
                pitch = rng.uniform(-45, 45, cfg.samples_per_cell)
                ok = renderer.distance_to_surface(pos) >= cfg.min_distance
                ok &= inside_scene(renderer, pos)
                top = None
                for k in np.nonzero(ok)[0]:
                    view = View(score_K, pose_from_yaw_pitch(pos[k], yaw[k], pitch[k]))
                    r = renderer.render(view)
                    holes = int(r.mask.sum())
                    ratio = holes / r.mask.size
                    est = int(round(holes * pixel_scale))
                    if est < cfg.min_unobserved_pixels or ratio > cfg.max_unobserved_ratio:
                        continue
                    if top is None or est > top.unobserved_pixels:
                        top = Candidate(View(intrinsics, view.world_to_camera), est, ratio, (ix, iy, iz))
                if top is not None:
                    best.append(top)
    best.sort(key=lambda c: -c.unobserved_pixels)
    return best[: cfg.max_poses]


def completion_rounds(step: Callable, renderer_for: Callable[[View], MeshRenderer | RasterRenderer],
                      mesh: Callable[[], Mesh], intrinsics: Intrinsics, cfg: CompletionConfig, *, prompt: str,
                      negative_prompt: str, seed: int, timings: dict, progress: bool = True) -> int:
    """Up to ``cfg.rounds`` rounds: select candidates (:func:`sample_candidates`) on the whole mesh, then fuse
    each one that still sees at least ``cfg.min_unobserved_pixels`` holes, with ``cfg.dilate_iterations``.
    Returns the number of frames fused.

    ``step(renderer, view, prompt, negative_prompt, dilate_iterations=, stage=, upkeep=)``: the pipeline's
    one-frame step (a record, or None when the view saw no hole); ``renderer_for(view)``: a renderer of the
    current mesh for ``view``; ``mesh()``: the current mesh (a copy); ``timings``: name -> list of seconds
    (gets ``completion_select``). The poses' prompts follow :func:`text2room.trajectories.prompt_for_view`."""
    done = 0
    rng = np.random.default_rng([seed, 2])
    for round_index in range(cfg.rounds):
        t0 = time.perf_counter()
        candidates = sample_candidates(MeshRenderer(mesh()), intrinsics, cfg, rng)
        timings["completion_select"].append(time.perf_counter() - t0)
        if not candidates:
            break
        for cand in progress_bar(candidates, desc=f"stage 2: completion {round_index + 1}/{cfg.rounds}", unit="pose",
                                 disable=not progress):
            t0 = time.perf_counter()
            renderer = renderer_for(cand.view)
            score_K = intrinsics.scaled(cfg.score_resolution, cfg.score_resolution)
            holes = renderer.render(View(score_K, cand.view.world_to_camera)).mask
            upkeep = time.perf_counter() - t0
            if holes.sum() * (intrinsics.width / cfg.score_resolution) ** 2 < cfg.min_unobserved_pixels:
                continue  # an earlier completion pose already filled it
            p, n = traj.prompt_for_view(cand.view.world_to_camera, prompt, negative_prompt)
            if step(renderer, cand.view, p, n, dilate_iterations=cfg.dilate_iterations, stage="completion",
                    upkeep=upkeep):
                done += 1
    return done
