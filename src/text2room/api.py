"""``text2room.generate``: the Python API behind ``text2room generate``.

It resolves the trajectory and the model backend, runs :class:`~text2room.pipeline.Text2RoomPipeline`,
checkpoints after every trajectory (``resume=True`` continues a run that died) and writes the outputs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import trajectories as traj
from .camera import Intrinsics, View
from .config import Text2RoomConfig, check_config, default_config, fast_config, to_dict
from .export import atomic_path, write_json, write_ply
from .mesh import Mesh
from .pipeline import FrameRecord, PipelineState, Text2RoomPipeline, records_json, write_transforms
from .postprocess import is_watertight

log = logging.getLogger("text2room")


class Text2RoomError(ValueError):
    """A user error: bad prompt, settings, paths. Its message is one actionable line."""


@dataclass
class Backend:
    """The two model ports plus what a backend wants written beside the result (e.g. its ground truth)."""

    inpainter: object
    depth_estimator: object
    extra_meshes: dict = field(default_factory=dict)
    """name -> Mesh, written as ``<name>.ply``."""
    info: dict = field(default_factory=dict)
    """Merged into ``run.json``."""


@dataclass
class GenerationResult:
    mesh: Mesh
    """The final (Poisson, watertight) mesh."""
    paths: dict
    """Output name -> path."""
    timings: dict
    """Stage -> seconds."""
    n_frames: int
    watertight: bool


def synthetic_backend(prompt: str, config: Text2RoomConfig, first_camera_center=None) -> Backend:
    """The synthetic world; ``first_camera_center`` anchors the scene's scale (so a resumed run sees the
    same world as an uninterrupted one)."""
    from .synthetic import synthetic_backend as build

    room, inpainter, depth = build(prompt, config.synthetic, seed=config.seed, anchor=first_camera_center)
    info = {
        "room": {
            "room_type": room.room_type,
            "furniture": list(room.furniture),
            "floor_y": float(room.floor_y),
            "ceiling_y": float(room.ceiling_y),
            "footprint": np.asarray(room.footprint).tolist(),
        },
        # the first frame's absolute scale error: the mesh is the GT room scaled by it about the first camera
        "first_frame_scale": float(depth.first_frame_scale),
    }
    return Backend(inpainter, depth, {"ground_truth": room.mesh}, info)


def diffusers_backend(config: Text2RoomConfig, options: dict) -> Backend:
    from .models import load_backend

    inpainter, depth = load_backend(seed=config.seed, **options)
    return Backend(inpainter, depth, {}, {"models": {k: v for k, v in options.items() if k.endswith("model")}})


def make_backend(name: str, prompt: str, config: Text2RoomConfig, options: dict | None = None,
                 first_camera_center=None) -> Backend:
    if name == "synthetic":
        return synthetic_backend(prompt, config, first_camera_center)
    if name == "diffusers":
        return diffusers_backend(config, options or {})
    raise Text2RoomError(f"unknown backend '{name}' (choose synthetic or diffusers)")


def check_out_dir(out_dir: Path) -> Path:
    """Create ``out_dir`` and prove it is writable, or raise a one-line Text2RoomError."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".write_test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as err:
        raise Text2RoomError(f"output directory '{out_dir}' cannot be written: {err.strerror or err}") from None
    return out_dir


def _fingerprint(prompt: str, config: Text2RoomConfig, backend: str) -> str:
    blob = json.dumps({"prompt": prompt, "config": to_dict(config), "backend": backend}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _save_checkpoint(out_dir: Path, state: PipelineState, fingerprint: str) -> None:
    ck = out_dir / "checkpoint"
    ck.mkdir(exist_ok=True)
    with atomic_path(ck / "mesh.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, vertices=state.mesh.vertices, colors=state.mesh.colors, faces=state.mesh.faces,
                     weights=state.weights)
    write_json({"fingerprint": fingerprint, "next_frame": state.next_frame, "records": records_json(state.records),
                "timings": {k: list(v) for k, v in state.timings.items()},
                "stats": {k: list(v) for k, v in state.stats.items()}}, ck / "state.json")


def _load_checkpoint(out_dir: Path, fingerprint: str) -> PipelineState | None:
    ck = out_dir / "checkpoint"
    if not (ck / "state.json").exists() or not (ck / "mesh.npz").exists():
        return None
    data = json.loads((ck / "state.json").read_text())
    if data.get("fingerprint") != fingerprint:
        raise Text2RoomError(
            f"cannot resume in '{out_dir}': it holds a run with another prompt or settings (use a new --out)")
    arrays = np.load(ck / "mesh.npz")
    state = PipelineState(mesh=Mesh(arrays["vertices"], arrays["colors"], arrays["faces"]), next_frame=data["next_frame"],
                          weights=arrays["weights"] if "weights" in arrays else np.zeros(len(arrays["vertices"])))
    for r in data["records"]:
        K = Intrinsics(**r["intrinsics"])
        state.records.append(FrameRecord(r["index"], r["stage"], View(K, np.array(r["world_to_camera"])), r["prompt"],
                                         r["new_faces"], r["removed_faces"], r["unobserved_pixels"]))
    for k, v in data["timings"].items():
        state.timings[k] = list(v)
    for k, v in data.get("stats", {}).items():
        state.stats[k] = list(v)
    return state


def generate(
    prompt: str,
    out_dir: str | Path | None = "outputs/room",
    *,
    config: Text2RoomConfig | None = None,
    trajectory: str | list | None = None,
    backend: str = "synthetic",
    backend_options: dict | None = None,
    inpainter=None,
    depth_estimator=None,
    seed: int | None = None,
    fast: bool = False,
    resume: bool = False,
    progress: bool = True,
) -> GenerationResult:
    """Generate a room mesh from ``prompt``.

    ``trajectory``: a preset name, a trajectory JSON path, a list of entries, or None (``config``'s, 'auto').
    ``inpainter`` / ``depth_estimator``: your own port implementations; when given they replace the
    backend's. ``out_dir=None`` writes nothing and only returns the mesh.
    """
    started = time.perf_counter()
    # 1. check inputs
    if not isinstance(prompt, str) or not prompt.strip():
        raise Text2RoomError("the prompt is empty: describe the room, e.g. \"a bedroom with a bed and a wardrobe\"")
    prompt = prompt.strip()
    config = config or default_config()
    if seed is not None:
        config = dataclasses.replace(config, seed=int(seed))
    if fast:
        config = fast_config(config)
    config = dataclasses.replace(config, backend=backend if inpainter is None else "custom")
    check_config(config)
    spec = trajectory if trajectory is not None else config.trajectory.trajectory
    entries = spec if isinstance(spec, list) else traj.resolve_trajectory(spec, prompt)
    entries = traj.load_trajectory(entries) if isinstance(entries, list) and entries and isinstance(entries[0], dict) else entries
    frames = traj.frames_for(entries, prompt, config.negative_prompt, config.trajectory.n_images,
                             config.trajectory.max_trajectories)
    if not frames:
        raise Text2RoomError("the trajectory has no frames")
    out = check_out_dir(Path(out_dir)) if out_dir is not None else None

    # 2. models
    t0 = time.perf_counter()
    first_center = np.linalg.inv(frames[0].world_to_camera)[:3, 3]  # the first frame is never moved
    be = make_backend(backend, prompt, config, backend_options, first_center) if (inpainter is None or depth_estimator is None) else Backend(None, None)
    be.inpainter = inpainter or be.inpainter
    be.depth_estimator = depth_estimator or be.depth_estimator
    load_time = time.perf_counter() - t0

    # 3. run, resuming where a checkpoint says
    pipe = Text2RoomPipeline(config, be.inpainter, be.depth_estimator, out, progress)
    fingerprint = _fingerprint(prompt, config, config.backend)
    if out is not None and resume:
        state = _load_checkpoint(out, fingerprint)
        if state is not None:
            pipe.state = state
            log.info("resuming at frame %d of %d", state.next_frame, len(frames))
    save = (lambda s: _save_checkpoint(out, s, fingerprint)) if out is not None else None
    t0 = time.perf_counter()
    pipe.run_generation(frames, checkpoint=save)
    stage1_time = time.perf_counter() - t0
    stage1 = pipe.state.mesh
    t0 = time.perf_counter()
    n_completion = pipe.run_completion(prompt, config.negative_prompt, config.seed)
    stage2_time = time.perf_counter() - t0
    stage2 = pipe.state.mesh
    for model in (be.inpainter, be.depth_estimator):  # free model memory before Poisson
        release = getattr(model, "close", None)
        if callable(release):
            release()
    paths: dict = {}
    if out is not None:  # the fused meshes first: a failure in Poisson leaves them on disk
        paths["mesh_stage1"] = write_ply(stage1.compact(), out / "mesh_stage1.ply")
        paths["mesh_stage2"] = write_ply(stage2.compact(), out / "mesh_stage2.ply")
    t0 = time.perf_counter()
    final = pipe.finalize()
    post_time = time.perf_counter() - t0
    watertight = is_watertight(final)

    timings = {"models": load_time, "stage1_generation": stage1_time, "stage2_completion": stage2_time,
               "postprocess": post_time}
    if out is not None:
        # 4. outputs
        paths = {"mesh": write_ply(final, out / "mesh.ply"), **paths}
        for name, m in be.extra_meshes.items():
            paths[name] = write_ply(m, out / f"{name}.ply")
        paths["poses"] = write_json(pipe.records_json(), out / "poses.json")
        paths["config"] = write_json(pipe.config_json(), out / "config.json")
        views = [r.view for r in pipe.state.records]
        stride = max(1, len(views) // max(1, config.output.transforms_views))
        paths["transforms"] = write_transforms(final, views[::stride][: config.output.transforms_views], out)
        if config.output.save_frames:
            paths["frames"] = out / "frames"
        timings["total"] = time.perf_counter() - started
        first = pipe.state.records[0].view.center.tolist() if pipe.state.records else [0.0, 0.0, 0.0]
        run = {
            "prompt": prompt, "seed": config.seed, "backend": config.backend, "first_camera_center": first,
            "frames": len(pipe.state.records), "completion_frames": n_completion,
            "discarded_frames": len(pipe.state.stats["discarded_frames"]),
            "faces": {"stage1": stage1.n_faces, "stage2": stage2.n_faces, "final": final.n_faces},
            "watertight": watertight, "timings_s": timings,
            "per_frame_ms": {k: 1000 * float(np.median(v)) for k, v in pipe.state.timings.items() if v},
            "seam_error_median": float(np.nanmedian(pipe.state.stats["seam_error"])) if pipe.state.stats["seam_error"] else None,
            "resolution": [config.camera.width, config.camera.height],
            **be.info,
        }
        paths["run"] = write_json(run, out / "run.json")
        shutil.rmtree(out / "checkpoint", ignore_errors=True)
    else:
        timings["total"] = time.perf_counter() - started
    return GenerationResult(final, {k: Path(v) for k, v in paths.items()}, timings, len(pipe.state.records), watertight)
