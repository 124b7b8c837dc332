"""``text2room eval``: every metric of a run directory into ``metrics.json``, and its table.

A run directory is what ``text2room generate`` writes: ``mesh.ply``, optionally ``ground_truth.ply`` and
``run.json`` (the prompt, the first camera centre, the room).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..camera import Intrinsics
from ..errors import Text2RoomError
from ..exports.formats import load_mesh, ply_run_id, write_rgb
from ..mesh import Mesh
from .geometry import geometry_metrics, part_fscores, scale_mesh_about, stretched_face_ratio, wall_straightness
from .images import _novel_view_from_renders
from .scorers import DEFAULT_CLIP_MODEL, ClipScorer, InceptionScorer, MetricUnavailable
from .views import hole_ratio, random_views_inside, render_views


def check_run_id(run_dir: Path, info: dict) -> None:
    """Raise Text2RoomError if a mesh of ``run_dir`` was written by another run than its ``run.json``."""
    run_id = info.get("run_id")
    if run_id is None:  # a folder written before run ids
        return
    for name in ("mesh.ply", "mesh_stage1.ply", "mesh_stage2.ply", "ground_truth.ply"):
        path = run_dir / name
        if path.is_file() and ply_run_id(path) != run_id:
            raise Text2RoomError(f"{path} is not from the run in {run_dir / 'run.json'} (the folder mixes two runs): "
                                 f"regenerate it with --overwrite")


def _jsonable(x) -> Any:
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


def evaluate_run(run_dir: str | Path, reference: str | Path | Mesh | None = None, *, n_views: int = 60,
                 seed: int = 0, clip_model: str | None = DEFAULT_CLIP_MODEL,
                 thresholds: Sequence[float] = (0.05, 0.1), n_points: int = 200_000, resolution: int = 256,
                 fov_deg: float = 55.0, inception_model: str | None = None, device: str = "cpu",
                 save_views: bool = True) -> dict:
    """Evaluate ``run_dir/mesh.ply`` and write ``run_dir/metrics.json``; returns the same dict.

    * Reference: ``reference`` (path or Mesh), else ``run_dir/ground_truth.ply`` if present; without one the
      geometry and novel-view metrics are ``{"skipped": ...}``.
    * ``run_dir/run.json`` (optional) gives ``"prompt"`` (for CLIP), ``"first_camera_center"`` [x, y, z]
      (the centre of the scale fit) and optionally ``"room": {"floor_y", "ceiling_y", "footprint"}`` (with
      ``ceiling_planes`` and ``columns`` for a ceiling that is not flat, a room with columns) for the camera
      positions; otherwise they come from the reference's (else the result's) bounding box.
    * With the room's true ``planes`` in ``run.json`` (a synthetic run records them), ``geometry.walls`` is the
      wall straightness (:func:`~.geometry.wall_straightness`) of ``mesh.ply`` after the best scale, and
      ``geometry.walls_fused`` that of the fused surface ``mesh_stage2.ply`` at the same scale, and
      ``geometry.parts`` the F-score at the first threshold on the true shell and on the rest, the furniture
      (:func:`~.geometry.part_fscores`, at the same scale).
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
        planes = (room or {}).get("planes")
        if not planes:
            geo["walls"] = {"skipped": "run.json's room lists no planes (a synthetic run records them)"}
        else:
            s = geo.get("scale") if isinstance(geo.get("scale"), float) else None
            geo["walls"] = wall_straightness(pred, ref, planes, n_points, seed, scale=s, center=center)
            geo["parts"] = {"tau": float(thresholds[0]),
                            **part_fscores(pred, ref, planes, thresholds[0], n_points, seed, scale=s, center=center)}
            fused = run_dir / "mesh_stage2.ply"
            if fused.is_file():  # the fused surface before Poisson, at the final mesh's scale
                geo["walls_fused"] = wall_straightness(load_mesh(fused), ref, planes, n_points, seed, scale=s,
                                                       center=center)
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
            write_rgb(im, out / f"view_{i:03d}.png")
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


_UNITS = {"accuracy": "m", "completeness": "m", "chamfer_l1": "m", "depth_l1": "m", "psnr": "dB", "median_rms": "m",
          "max_rms": "m", "capture_m": "m"}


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
            unit = _UNITS.get(name.split(".")[-1].replace("_scaled", ""), "m" if ".rms." in name else "")
            rows.append((name + (f" ({unit})" if unit else ""), f"{v:.4f}" if isinstance(v, float) else str(v)))
    if not rows:
        return "(no metrics)"
    w = max(len(n) for n, _ in rows)
    return "\n".join([f"{'metric':<{w}}  value", f"{'-' * w}  -----"] + [f"{n:<{w}}  {v}" for n, v in rows])
