"""``text2room.generate``: the Python API behind ``text2room generate``.

It resolves the trajectory and the model backend, runs :class:`~text2room.pipeline.Text2RoomPipeline`,
checkpoints after trajectories (at most every 30 s; ``resume=True`` continues a run that died,
:mod:`text2room.checkpoint`) and writes the outputs (:mod:`text2room.outputs`).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from . import trajectories as traj
from .checkpoint import (  # noqa: F401
    CHECKPOINT,
    STAGING,
    Checkpointer,
    clear,
    load_checkpoint,
    prepare_out_dir,
    publish,
    run_fingerprint,
    save_checkpoint,
)
from .config import Text2RoomConfig, check_config, default_config, fast_config, update
from .errors import Text2RoomError
from .export import BackgroundWriter, frame_writer, write_ply
from .fusion import FusedMesh
from .mesh import Mesh
from .outputs import write_outputs
from .pipeline import Text2RoomPipeline
from .ports import Closeable, DepthEstimator, Inpainter
from .postprocess import finalize_mesh, is_watertight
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
            **room.shell_info(),  # floor_y, ceiling_y, footprint, ceiling_planes, columns, planes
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
    state = load_checkpoint(staging, fingerprint) if staging is not None and resume else None

    # 2. models
    t0 = time.perf_counter()
    first_center = np.linalg.inv(frames[0].world_to_camera)[:3, 3]  # the first frame is never moved
    be = (make_backend(backend, prompt, config, first_center) if (inpainter is None or depth_estimator is None)
          else Backend(None, None))
    be.inpainter = inpainter or be.inpainter
    be.depth_estimator = depth_estimator or be.depth_estimator
    timings = {"models": time.perf_counter() - t0}

    # 3. resume where the checkpoint says, or start; frames, checkpoints and the stage-1 mesh are written on a
    # background thread (the same bytes), which is done before Poisson (it holds the GIL)
    writer = BackgroundWriter() if staging is not None else None
    try:
        return _run(prompt, config, frames, be, staging, out, state, fingerprint, timings, started, progress, writer)
    finally:
        if writer is not None:
            writer.close(raise_errors=False)  # (after a failure; a finished run has waited for its writes)


def _run(prompt, config, frames, be, staging, out, state, fingerprint, timings, started, progress, writer):
    """:func:`generate`'s stages 1 to 3 and the outputs (see there)."""
    on_frame = frame_writer(staging / "frames", writer) if staging is not None and config.output.save_frames else None
    # (the pipeline checks at run time that they have inpaint() / predict())
    pipe = Text2RoomPipeline(config, cast(Inpainter, be.inpainter), cast(DepthEstimator, be.depth_estimator),
                             progress=progress, on_frame=on_frame)
    if state is not None:
        pipe.state = state
        log.info("resuming at frame %d of %d", state.next_frame, len(frames))
    elif staging is not None:  # an unfinished run that died before its first checkpoint: start it afresh
        clear(staging)
    save = Checkpointer(staging, fingerprint, len(frames), writer) if staging is not None else None

    # 4. stage 1: the trajectories
    t0 = time.perf_counter()
    pipe.run_generation(frames, checkpoint=save)
    timings["stage1_generation"] = time.perf_counter() - t0
    paths: dict = {}
    stage1 = pipe.state.mesh
    faces = {"stage1": stage1.n_faces}
    if staging is not None:  # written during stage 2; its copy is not kept through Poisson
        assert writer is not None  # (made with the staging folder)
        paths["mesh_stage1"] = staging / "mesh_stage1.ply"
        writer.submit(write_ply, stage1.compact(), paths["mesh_stage1"], fingerprint)
    del stage1

    # 5. stage 2: completion
    t0 = time.perf_counter()
    n_completion = pipe.run_completion(prompt, config.negative_prompt, config.seed)
    timings["stage2_completion"] = time.perf_counter() - t0
    stage2 = pipe.state.mesh
    faces["stage2"] = stage2.n_faces
    pipe.state.fused = FusedMesh()  # the fusion buffers are done with: free them before Poisson
    for model in (be.inpainter, be.depth_estimator):  # free model memory before Poisson
        if isinstance(model, Closeable):
            model.close()
    if staging is not None:
        assert writer is not None
        writer.wait()
        paths["mesh_stage2"] = write_ply(stage2.compact(), staging / "mesh_stage2.ply", fingerprint)

    # 6. finalize: Poisson and cleanup
    t0 = time.perf_counter()
    steps: dict = {}
    final = finalize_mesh(stage2, config.postprocess, config.seed, steps)
    timings["postprocess"] = time.perf_counter() - t0
    watertight = is_watertight(final)

    # 7. outputs, into the staging folder, then moved into place as one set
    if staging is not None:
        assert out is not None  # (staging is only made in an out folder)
        paths = write_outputs(staging, out, pipe, final, prompt=prompt, fingerprint=fingerprint, paths=paths,
                              timings=timings, faces=faces, n_completion=n_completion, watertight=watertight,
                              extra_meshes=be.extra_meshes, info=be.info, started=started, progress=progress,
                              steps={"postprocess": steps})
    else:
        timings["total"] = time.perf_counter() - started
    return GenerationResult(final, {k: Path(v) for k, v in paths.items()}, timings, len(pipe.state.records), watertight)
