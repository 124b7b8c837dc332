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

Modules: :mod:`.geometry` (samples, distances, scale, stretched faces), :mod:`.views` (cameras inside the room,
renders, hole ratio), :mod:`.images` (PSNR, SSIM, novel views), :mod:`.scorers` (CLIP, Inception) and
:mod:`.run` (a run directory); every name is importable from here.
"""

from ..exports.formats import load_mesh
from .geometry import (
    DISTANCE_METHOD,
    best_scale_about,
    face_areas,
    geometry_metrics,
    part_fscores,
    sample_surface,
    scale_mesh_about,
    shell_faces,
    stretched_face_ratio,
    wall_straightness,
)
from .images import PSNR_CAP_DB, novel_view_metrics, psnr, ssim
from .run import check_run_id, evaluate_run, format_table
from .scorers import DEFAULT_CLIP_MODEL, ClipScorer, InceptionScorer, MetricUnavailable, inception_score_from_probs
from .views import (
    bounding_box_sampler,
    hole_ratio,
    random_views_inside,
    render_views,
    room_free_point_sampler,
    room_sampler,
)

__all__ = [
    "DEFAULT_CLIP_MODEL", "DISTANCE_METHOD", "PSNR_CAP_DB", "ClipScorer", "InceptionScorer", "MetricUnavailable",
    "best_scale_about", "bounding_box_sampler", "check_run_id", "evaluate_run", "face_areas", "format_table",
    "geometry_metrics", "hole_ratio", "inception_score_from_probs", "load_mesh", "novel_view_metrics", "psnr",
    "random_views_inside", "render_views", "room_free_point_sampler", "room_sampler", "sample_surface",
    "part_fscores", "scale_mesh_about", "shell_faces", "ssim", "stretched_face_ratio", "wall_straightness",
]
