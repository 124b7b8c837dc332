"""``text2room.generate``: the Python API behind ``text2room generate``.

It resolves the trajectory and the model backend, runs :class:`~text2room.pipeline.Text2RoomPipeline`,
checkpoints after every trajectory (``resume=True`` continues a run that died) and writes the outputs.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from . import trajectories as traj
from .camera import Intrinsics, View
from .config import Text2RoomConfig, check_config, default_config, fast_config, to_dict, update
from .errors import Text2RoomError
from .export import atomic_path, write_json, write_ply
from .mesh import Mesh
from .pipeline import FrameRecord, PipelineState, Text2RoomPipeline, records_json, write_transforms
from .fusion import FusedMesh
from .ports import Closeable
from .postprocess import finalize_mesh, is_watertight
from .preview import plot_poses, record_groups
from .registry import lookup, register

log = logging.getLogger("text2room")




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
    from .synthetic import synthetic_world

    room, inpainter, depth = synthetic_world(prompt, config.synthetic, seed=config.seed, anchor=first_camera_center)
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


def diffusers_backend(prompt: str, config: Text2RoomConfig, first_camera_center=None) -> Backend:
    """The real models, loaded with the options of the ``models`` config section."""
    from .models import load_backend

    options = dataclasses.asdict(config.models)
    inpainter, depth = load_backend(seed=config.seed, **options)
    return Backend(inpainter, depth, {}, {"models": {k: v for k, v in options.items() if k.endswith("model")}})


BACKENDS: dict[str, Callable[..., Backend]] = {"synthetic": synthetic_backend, "diffusers": diffusers_backend}
"""``backend`` -> the function that builds its :class:`Backend` (see :func:`register_backend`)."""


def register_backend(name: str, factory: Callable[..., Backend]) -> None:
    """Make ``backend = name`` (``generate(backend=name)``, or ``backend`` in a config) build its ports with
    ``factory(prompt, config, first_camera_center) -> Backend``: ``config`` is the run's resolved config (the
    ``models`` section holds the model options), ``first_camera_center`` the (3,) centre of the first camera.
    A name registered again replaces the earlier factory; 'custom' is reserved (your own ports, see
    :func:`generate`)."""
    if name == "custom":
        raise Text2RoomError("the backend name 'custom' is reserved for runs with your own ports")
    register(BACKENDS, name, factory, "backend")


def make_backend(name: str, prompt: str, config: Text2RoomConfig, first_camera_center=None) -> Backend:
    """The :class:`Backend` of the registered backend ``name`` (a one-line error for an unknown name)."""
    return lookup(BACKENDS, name, "backend")(prompt, config, first_camera_center)


STAGING = ".text2room-partial"
"""The folder inside ``out_dir`` where a run writes until it is finished (checkpoint, frames, outputs); the
finished set is then moved into ``out_dir``, ``run.json`` last."""
CHECKPOINT = "checkpoint.npz"


def run_fingerprint(prompt: str, config: Text2RoomConfig) -> str:
    """The run id: a hash of everything the result depends on (prompt and the resolved config, which holds the
    trajectory, the backend and the model options). Two runs with the same id give the same files."""
    blob = json.dumps({"prompt": prompt, "config": to_dict(config)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _describe_folder(out: Path) -> str:
    if (out / STAGING).is_dir():
        return "an unfinished run"
    if (out / "run.json").is_file():
        return "a finished run"
    return "files that are not a text2room run"


def prepare_out_dir(out: Path, *, resume: bool = False, overwrite: bool = False) -> Path:
    """Make ``out`` ready for a run and return its staging folder (see :data:`STAGING`).

    An empty or missing folder is used as it is. A non-empty one is refused unless ``resume`` (it must hold
    an unfinished run: its checkpoint is used) or ``overwrite`` (it must hold a text2room run, finished or
    not: it is cleared first; other folders are never cleared)."""
    if str(out) in ("", "."):
        raise Text2RoomError("the output folder is empty or '.': name a new folder, e.g. --out outputs/room")
    if out.exists() and not out.is_dir():
        raise Text2RoomError(f"output folder '{out}' is a file: choose another --out")
    entries = sorted(out.iterdir()) if out.is_dir() else []
    staging = out / STAGING
    if entries:
        what = _describe_folder(out)
        if overwrite:
            if what.startswith("files"):
                raise Text2RoomError(f"output folder '{out}' holds {what}: --overwrite clears only a text2room "
                                     f"output folder; choose another --out")
            _clear(out)
        elif resume:
            if not staging.is_dir():
                raise Text2RoomError(f"cannot resume in '{out}': it holds {what}, no unfinished run "
                                     f"(--overwrite to redo it, or another --out)")
        else:
            raise Text2RoomError(f"output folder '{out}' is not empty (it holds {what}): --resume continues an "
                                 f"unfinished run, --overwrite replaces it, or choose another --out")
    try:
        staging.mkdir(parents=True, exist_ok=True)
        probe = staging / ".write_test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as err:
        raise Text2RoomError(f"output folder '{out}' cannot be written: {err.strerror or err}") from None
    return staging


def _clear(folder: Path) -> None:
    """Remove everything inside ``folder`` (links themselves, never what they point to)."""
    for e in folder.iterdir():
        shutil.rmtree(e) if e.is_dir() and not e.is_symlink() else e.unlink()


def publish(staging: Path, out: Path) -> None:
    """Move the finished outputs from ``staging`` into ``out`` (``run.json`` last, so that a folder with a
    ``run.json`` holds a complete run), then remove ``staging``."""
    names = sorted(p.name for p in staging.iterdir() if p.name != CHECKPOINT and not p.name.startswith("."))
    names.sort(key=lambda n: n == "run.json")
    for name in names:
        target = out / name
        if target.is_dir() and not target.is_symlink():  # left by a publish that died (resume redoes it)
            shutil.rmtree(target)
        os.replace(staging / name, target)
    shutil.rmtree(staging)


def _save_checkpoint(staging: Path, state: PipelineState, fingerprint: str) -> None:
    """One file, replaced atomically: the mesh, its weights and the state as JSON."""
    meta = json.dumps({"fingerprint": fingerprint, "next_frame": state.next_frame, "records": records_json(state.records),
                       "timings": {k: list(v) for k, v in state.timings.items()},
                       "stats": {k: list(v) for k, v in state.stats.items()}})
    with atomic_path(staging / CHECKPOINT) as tmp:
        with open(tmp, "wb") as fh:
            mesh = state.mesh
            np.savez(fh, vertices=mesh.vertices, colors=mesh.colors, faces=mesh.faces,
                     weights=state.weights, state=np.frombuffer(meta.encode(), np.uint8))


def _load_checkpoint(staging: Path, fingerprint: str) -> PipelineState | None:
    path = staging / CHECKPOINT
    if not path.exists():
        return None
    try:
        with np.load(path) as arrays:
            data = json.loads(arrays["state"].tobytes().decode())
            mesh = Mesh(arrays["vertices"], arrays["colors"], arrays["faces"])
            weights = arrays["weights"]
        records = [FrameRecord(r["index"], r["stage"], View(Intrinsics(**r["intrinsics"]), np.array(r["world_to_camera"])),
                               r["prompt"], r["new_faces"], r["removed_faces"], r["unobserved_pixels"],
                               r.get("trajectory", -1))
                   for r in data["records"]]
        next_frame = int(data["next_frame"])
    except Exception as err:  # noqa: BLE001 - any damage: truncated zip, missing key, bad JSON
        raise Text2RoomError(f"checkpoint {path} is damaged ({type(err).__name__}): start over with --overwrite") from None
    if data.get("fingerprint") != fingerprint:
        raise Text2RoomError(f"cannot resume in '{staging.parent}': it holds a run with another prompt, trajectory or "
                             f"settings (--overwrite to replace it, or another --out)")
    state = PipelineState(mesh=mesh, next_frame=next_frame, weights=weights)
    state.records.extend(records)
    for k, v in data["timings"].items():
        state.timings[k] = list(v)
    for k, v in data.get("stats", {}).items():
        state.stats[k] = list(v)
    return state


def estimate_run(config: Text2RoomConfig, n_frames: int) -> dict:
    """Frames and peak memory (bytes) a run is expected to need: the fused mesh grows by about 0.12 faces per
    pixel and frame, about 500 bytes per face at the peak (measured on the default bedroom run: 242 frames at
    512², 7M faces, 3.3 GB)."""
    c = config.completion
    frames = n_frames + (c.max_poses * c.rounds if c.enabled else 0)
    faces = 0.12 * frames * config.camera.width * config.camera.height
    return {"frames": frames, "faces": faces, "bytes": 0.4e9 + 500.0 * faces}


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return float("inf")


def check_budget(config: Text2RoomConfig, n_frames: int, force: bool = False) -> dict:
    """Log the run's estimate; refuse (Text2RoomError) one that cannot fit in this machine's memory."""
    est = estimate_run(config, n_frames)
    have = _physical_memory()
    log.info("%d frames at %dx%d, about %.1f GB peak memory", est["frames"], config.camera.width,
             config.camera.height, est["bytes"] / 1e9)
    if est["bytes"] > 0.9 * have and not force:
        raise Text2RoomError(f"this run needs about {est['bytes'] / 1e9:.0f} GB ({est['frames']} frames at "
                             f"{config.camera.width}x{config.camera.height}) but the machine has {have / 1e9:.0f} GB: "
                             f"use fewer frames (trajectory.n_images) or smaller ones, or --force")
    return est


def resolve_run(prompt: str, config: Text2RoomConfig | None = None, *, trajectory: str | list | None = None,
                backend: str | None = None, seed: int | None = None, fast: bool = False,
                backend_options: dict | None = None, custom: bool = False):
    """Check a run's inputs and resolve them as :func:`generate` does, before any work: returns the stripped
    prompt, the resolved config (the trajectory's entries and the backend written into it) and the frames.
    ``backend`` None: the config's. ``run_fingerprint(prompt, config)`` of the result is the run id that
    ``run.json`` will carry."""
    if not isinstance(prompt, str) or not prompt.strip():
        raise Text2RoomError("the prompt is empty: describe the room, e.g. \"a bedroom with a bed and a wardrobe\"")
    try:
        prompt.encode("utf-8")
    except UnicodeEncodeError:
        raise Text2RoomError("the prompt is not valid UTF-8 text") from None
    prompt = prompt.strip()
    config = config or default_config()
    backend = config.backend if backend is None else backend
    if backend == "custom" and not custom:
        raise Text2RoomError("backend 'custom' stands for your own ports: pass inpainter and depth_estimator to "
                             "text2room.generate, or choose another backend")
    if backend != "custom":
        lookup(BACKENDS, backend, "backend")
    if seed is not None:
        config = update(config, {"seed": int(seed) if isinstance(seed, np.integer) else seed})
    if fast:
        config = fast_config(config)
    if backend_options:
        config = update(config, {"models": dict(backend_options)})
    check_config(config)
    spec = trajectory if trajectory is not None else config.trajectory.trajectory
    entries = traj.load_trajectory(spec) if isinstance(spec, list) else traj.resolve_trajectory(spec, prompt)
    # the resolved trajectory goes into the config: config.json replays it, and the run id covers it
    config = dataclasses.replace(
        config, backend="custom" if custom else backend,
        trajectory=dataclasses.replace(config.trajectory, trajectory=[e.to_dict() for e in entries]))
    frames = traj.frames_for(entries, prompt, config.negative_prompt, config.trajectory.n_images,
                             config.trajectory.max_trajectories)
    if not frames:
        raise Text2RoomError("the trajectory has no frames")
    return prompt, config, frames


def generate(
    prompt: str,
    out_dir: str | Path | None = "outputs/room",
    *,
    config: Text2RoomConfig | None = None,
    trajectory: str | list | None = None,
    backend: str | None = None,
    backend_options: dict | None = None,
    inpainter=None,
    depth_estimator=None,
    seed: int | None = None,
    fast: bool = False,
    resume: bool = False,
    overwrite: bool = False,
    force: bool = False,
    progress: bool = True,
) -> GenerationResult:
    """Generate a room mesh from ``prompt``.

    ``trajectory``: a preset name, a trajectory JSON path, a list of entries, or None (``config``'s, 'auto').
    ``backend``: a name in :data:`BACKENDS` ('synthetic', 'diffusers', or one you registered), or None
    (``config``'s, 'synthetic').
    ``backend_options``: settings of the ``models`` config section (e.g. ``{"steps": 30}``) for 'diffusers'.
    ``inpainter`` / ``depth_estimator``: your own port implementations; when given they replace the
    backend's. ``out_dir=None`` writes nothing and only returns the mesh; a non-empty ``out_dir`` is refused
    unless ``resume`` (continue its unfinished run) or ``overwrite`` (clear it first). ``force``: run even if
    the estimate says it will not fit in memory.
    """
    started = time.perf_counter()
    backend = (config or default_config()).backend if backend is None else backend
    # 1. check inputs, all before any work
    prompt, config, frames = resolve_run(prompt, config, trajectory=trajectory, backend=backend, seed=seed,
                                         fast=fast, backend_options=backend_options, custom=inpainter is not None)
    check_budget(config, len(frames), force)
    fingerprint = run_fingerprint(prompt, config)
    out = Path(out_dir) if out_dir is not None else None
    staging = prepare_out_dir(out, resume=resume, overwrite=overwrite) if out is not None else None
    state = _load_checkpoint(staging, fingerprint) if staging is not None and resume else None

    # 2. models
    t0 = time.perf_counter()
    first_center = np.linalg.inv(frames[0].world_to_camera)[:3, 3]  # the first frame is never moved
    be = make_backend(backend, prompt, config, first_center) if (inpainter is None or depth_estimator is None) else Backend(None, None)
    be.inpainter = inpainter or be.inpainter
    be.depth_estimator = depth_estimator or be.depth_estimator
    load_time = time.perf_counter() - t0

    # 3. run, resuming where the checkpoint says
    pipe = Text2RoomPipeline(config, be.inpainter, be.depth_estimator, staging, progress)
    if state is not None:
        pipe.state = state
        log.info("resuming at frame %d of %d", state.next_frame, len(frames))
    elif staging is not None:  # an unfinished run that died before its first checkpoint: start it afresh
        _clear(staging)
    save = (lambda s: _save_checkpoint(staging, s, fingerprint)) if staging is not None else None
    t0 = time.perf_counter()
    pipe.run_generation(frames, checkpoint=save)
    stage1_time = time.perf_counter() - t0
    paths: dict = {}
    stage1 = pipe.state.mesh
    n_stage1 = stage1.n_faces
    if staging is not None:  # written now, so that its copy need not be kept through stage 2 and Poisson
        paths["mesh_stage1"] = write_ply(stage1.compact(), staging / "mesh_stage1.ply", fingerprint)
    del stage1
    t0 = time.perf_counter()
    n_completion = pipe.run_completion(prompt, config.negative_prompt, config.seed)
    stage2_time = time.perf_counter() - t0
    stage2 = pipe.state.mesh
    pipe.state.fused = FusedMesh()  # the fusion buffers are done with: free them before Poisson
    for model in (be.inpainter, be.depth_estimator):  # free model memory before Poisson
        if isinstance(model, Closeable):
            model.close()
    if staging is not None:
        paths["mesh_stage2"] = write_ply(stage2.compact(), staging / "mesh_stage2.ply", fingerprint)
    t0 = time.perf_counter()
    final = finalize_mesh(stage2, config.postprocess, config.seed)
    post_time = time.perf_counter() - t0
    watertight = is_watertight(final)

    timings = {"models": load_time, "stage1_generation": stage1_time, "stage2_completion": stage2_time,
               "postprocess": post_time}
    if staging is not None:
        # 4. outputs, into the staging folder, then moved into place as one set
        paths = {"mesh": write_ply(final, staging / "mesh.ply", fingerprint), **paths}
        if config.output.glb:
            t0 = time.perf_counter()
            from .texture import textured_mesh, write_glb

            o = config.output
            paths["glb"] = write_glb(textured_mesh(final, o.glb_faces, o.texture_size), staging / "mesh.glb",
                                     o.texture_format)
            timings["glb"] = time.perf_counter() - t0
        for name, m in be.extra_meshes.items():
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
            from .video import make_flythrough

            paths["video"] = make_flythrough(staging, progress=progress)
        timings["total"] = time.perf_counter() - started
        first = pipe.state.records[0].view.center.tolist() if pipe.state.records else [0.0, 0.0, 0.0]
        run = {
            "run_id": fingerprint, "prompt": prompt, "seed": config.seed, "backend": config.backend,
            "first_camera_center": first,
            "frames": len(pipe.state.records), "completion_frames": n_completion,
            "discarded_frames": len(pipe.state.stats["discarded_frames"]),
            "faces": {"stage1": n_stage1, "stage2": stage2.n_faces, "final": final.n_faces},
            "watertight": watertight, "timings_s": timings,
            "per_frame_ms": {k: 1000 * float(np.median(v)) for k, v in pipe.state.timings.items() if v},
            "seam_error_median": float(np.nanmedian(pipe.state.stats["seam_error"])) if pipe.state.stats["seam_error"] else None,
            "resolution": [config.camera.width, config.camera.height],
            **be.info,
        }
        paths["run"] = write_json(run, staging / "run.json")
        publish(staging, out)
        paths = {k: out / Path(v).relative_to(staging) for k, v in paths.items()}
    else:
        timings["total"] = time.perf_counter() - started
    return GenerationResult(final, {k: Path(v) for k, v in paths.items()}, timings, len(pipe.state.records), watertight)
