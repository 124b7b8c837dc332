"""A finished run's outputs: the final mesh (PLY, GLB), the poses and their preview, the config, nerfstudio's
``transforms.json``, the fly-through video (:func:`write_result_files`) and ``run.json`` (:func:`run_record`, the
run's summary, written last).

Everything is written into the run's staging folder and then moved into its output folder as one set
(:meth:`text2room.run.run.Run.write_outputs`, :func:`text2room.run.folder.publish`).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..exports.formats import write_json, write_ply, write_transforms
from ..exports.preview import plot_poses, record_groups
from ..mesh import Mesh
from ..models.ports import model_name
from .pipeline import Text2RoomPipeline


def write_result_files(staging: Path, pipe: Text2RoomPipeline, final: Mesh, extra_meshes: dict, *, prompt: str,
                       fingerprint: str, timings: dict, steps: dict, progress: bool = True) -> dict:
    """Write the outputs of the run ``pipe`` made (``final``: its final mesh) into ``staging``, all but
    ``run.json``; returns output name -> path.

    ``extra_meshes``: name -> Mesh, written as ``<name>.ply``; ``timings``: stage -> seconds, gets ``glb``;
    ``steps``: stage -> {step: seconds}, gets the GLB's steps."""
    config = pipe.config
    paths = {"mesh": write_ply(final, staging / "mesh.ply", fingerprint)}
    if config.output.glb:
        t0 = time.perf_counter()
        from ..exports.texture import textured_mesh, write_glb

        o = config.output
        steps["glb"] = {}
        tm = textured_mesh(final, o.glb_faces, o.texture_size, steps["glb"])
        t1 = time.perf_counter()
        paths["glb"] = write_glb(tm, staging / "mesh.glb", o.texture_format)
        del tm  # its texture alone is 200 MB at 4096²: not kept through the other outputs
        steps["glb"]["write"] = time.perf_counter() - t1
        timings["glb"] = time.perf_counter() - t0
    for name, m in extra_meshes.items():
        paths[name] = write_ply(m, staging / f"{name}.ply", fingerprint)
    paths["poses"] = write_json(pipe.records_json(), staging / "poses.json")
    paths["trajectory_plot"] = plot_poses(record_groups(pipe.state.records), staging / "trajectory.png",
                                          pipe.intrinsics, f"{len(pipe.state.records)} poses used — {prompt}")
    paths["config"] = write_json(pipe.config_json(), staging / "config.json")
    views = [r.view for r in pipe.state.records]
    stride = max(1, len(views) // max(1, config.output.transforms_views))
    if config.output.transforms_views and views:
        paths["transforms"] = write_transforms(final, views[::stride][: config.output.transforms_views], staging)
    if config.output.save_frames:
        paths["frames"] = staging / "frames"
    if config.output.video:
        from ..exports.video import make_flythrough

        paths["video"] = make_flythrough(staging, progress=progress)
    return paths


def run_record(pipe: Text2RoomPipeline, *, prompt: str, fingerprint: str, faces: dict, n_completion: int,
               watertight: bool, timings: dict, info: dict) -> dict:
    """``run.json``: the run id, its inputs, frame and face counts, timings (seconds; per frame: median
    milliseconds), the median seam error of the alignment, and the backend's ``info``."""
    config, state = pipe.config, pipe.state
    first = state.records[0].view.center.tolist() if state.records else [0.0, 0.0, 0.0]
    return {
        "run_id": fingerprint, "prompt": prompt, "seed": config.seed, "backend": config.backend,
        "first_camera_center": first,
        "frames": len(state.records), "completion_frames": n_completion,
        "discarded_frames": len(state.stats["discarded_frames"]),
        "faces": faces,
        "watertight": watertight, "timings_s": timings,
        "per_frame_ms": {k: 1000 * float(np.median(v)) for k, v in state.timings.items() if v},
        "seam_error_median": float(np.nanmedian(state.stats["seam_error"])) if state.stats["seam_error"] else None,
        "resolution": [config.camera.width, config.camera.height],
        "depth_model": depth_model_record(pipe),
        **({"structure": structure_record(state, config.structure)} if config.structure.enabled else {}),
        **info,
    }


def structure_record(state, cfg) -> dict:
    """``run.json``'s ``structure`` (with ``structure.enabled``; ``cfg``: the ``structure`` config): per call of
    the mesh correction (after a trajectory) its seconds, planes, captured vertices and median vertex move (m), and
    its total seconds per fused frame in ms (``mesh_correction_ms_per_frame``; the stage's work on each frame is
    ``per_frame_ms.structure_per_frame``);
    with ``structure.correct_frames`` also ``frames``: how many frames the per-frame correction moved, of how many
    it saw, the median of their pixels that saw a known plane, and how many plane detections it ran; with
    ``structure.gravity`` also ``gravity``: how many frames were pinned to the floor and the ceiling (``pinned``)
    of how many it saw, how many frames saw each (``views``) and the heights at the end (world y, m;
    ``crease_heights``: those solved from the walls' feet, which the frames were pinned to instead, where solved);
    with ``structure.wall_views`` also ``walls``: how many views of the walls the frames gave and, per call, how
    many planes were moved to their views' median or their feet's line."""
    keys = ("planes", "captured", "median_move_m")
    seconds = [float(x) for x in state.timings["structure"]]
    record = {"seconds": seconds, **{k: list(state.stats[f"structure_{k}"]) for k in keys},
              # the mesh correction's seconds spread over the frames (it runs every few trajectories, not per frame)
              "mesh_correction_ms_per_frame": 1000 * sum(seconds) / max(len(state.records), 1)}
    if state.wall_views:  # structure.wall_views: the frames' views of the walls, and the walls moved to them per call
        record["walls"] = {"views": len(state.wall_views), "moved": list(state.stats["structure_walls_moved"])}
    pixels = state.stats["structure_frame_pixels"]
    if pixels:  # structure.correct_frames: the frames corrected to the known planes, and the detections
        record["frames"] = {"corrected": int(sum(p > 0 for p in pixels)), "of": len(pixels),
                            "median_pixels_on_planes": float(np.median(pixels)),
                            "detections": len(state.timings["structure_detect"])}
    pinned = state.stats["structure_gravity_pixels"]
    if pinned:  # structure.gravity: the frames pinned to the floor and ceiling, and the heights at the end
        from ..method.structure import estimate_heights

        record["gravity"] = {"pinned": int(sum(p > 0 for p in pinned)), "of": len(pinned),
                             "views": {k: len(v) for k, v in state.gravity_views.items()},
                             "heights": estimate_heights(state.gravity_views, cfg.gravity_window,
                                                         cfg.gravity_min_frames),
                             **({"crease_heights": dict(state.crease_heights)} if state.crease_heights else {})}
    return record


def depth_model_record(pipe: Text2RoomPipeline) -> dict:
    """``run.json``'s ``depth_model``: its name, whether it conditioned on the known depth (the paper's depth
    inpainting) and, if so with consensus fusion, where the votes came from (``fusion.votes``)."""
    record = {"name": model_name(pipe.depth_estimator), "conditioned_on_known_depth": pipe.depth_conditioned}
    if pipe.depth_conditioned and pipe.fusion.uses_votes:
        record["votes"] = pipe.config.fusion.votes
    return record
