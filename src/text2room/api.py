"""``text2room.generate``: the Python API behind ``text2room generate``.

It resolves the trajectory and the model backend, runs :class:`~text2room.run.pipeline.Text2RoomPipeline`,
checkpoints after trajectories (at most every 30 s; ``resume=True`` continues a run that died,
:mod:`text2room.run.checkpoint`) and writes the outputs (:mod:`text2room.run.outputs`).
"""

from __future__ import annotations

import dataclasses
import logging
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from . import trajectories as traj
from .config import ModelsConfig, Text2RoomConfig, check_config, default_config, layered
from .errors import ArgumentError, PortContractError, Text2RoomError
from .exports.formats import BackgroundWriter, frame_writer, write_ply
from .mesh import Mesh
from .method.fusion.mesh import FusedMesh
from .method.surface import finalize_mesh, is_watertight
from .models.ports import Closeable, DepthEstimator, Inpainter, conditions_on_known_depth
from .registry import lookup, register
from .run.checkpoint import (  # noqa: F401
    CHECKPOINT,
    STAGING,
    Checkpointer,
    check_out_dir,
    clear,
    load_checkpoint,
    prepare_out_dir,
    publish,
    run_fingerprint,
    save_checkpoint,
    unlock_staging,
)
from .run.outputs import write_outputs
from .run.pipeline import Text2RoomPipeline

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
                backend_options: dict | None = None, custom: bool = False, force: bool | None = None):
    """Check a run's inputs and resolve them as :func:`generate` does, before any work: returns the stripped
    prompt, the resolved config (the trajectory's entries and the backend written into it) and the frames.
    ``backend`` None: the config's. ``force`` not None: :func:`check_budget` too, on the frame count, before
    the frames are made. ``run_fingerprint(prompt, config)`` of the result is the run id that ``run.json``
    will carry."""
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
    flags: dict[str, tuple[object, str]] = {}
    if seed is not None:
        flags["seed"] = (int(seed) if isinstance(seed, np.integer) else seed, "seed")
    if backend_options:
        flags["models"] = (dict(backend_options), "backend_options")
    config = layered(base=config, fast=fast, flags=flags)
    check_config(config)
    spec = trajectory if trajectory is not None else config.trajectory.trajectory
    spec = os.fspath(spec) if isinstance(spec, os.PathLike) else spec
    entries = traj.load_trajectory(spec) if isinstance(spec, list) else traj.resolve_trajectory(spec, prompt)
    if force is not None:  # the memory estimate from the count, before the poses are computed
        t = config.trajectory
        kept = entries[: t.max_trajectories] if t.max_trajectories else entries
        check_budget(config, sum(t.n_images or e.n_images for e in kept), force)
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
    unless ``resume`` (continue its unfinished run) or ``overwrite`` (remove the files of the text2room run it
    holds first; nothing else), and so is one inside another run. ``force``: run even if the estimate says it
    will not fit in memory.

    Everything is checked before ``out_dir`` is written to: the arguments' types (:class:`ArgumentError`), the
    settings and trajectory, the ports (:class:`PortContractError`) and the backend's models. A mesh that comes
    out empty raises :class:`EmptyMeshError`.
    """
    started = time.perf_counter()
    _check_arguments(prompt=prompt, out_dir=out_dir, config=config, trajectory=trajectory, backend=backend,
                     backend_options=backend_options, seed=seed, fast=fast, resume=resume, overwrite=overwrite,
                     force=force, progress=progress)
    for name, port, method in (("inpainter", inpainter, "inpaint"), ("depth_estimator", depth_estimator, "predict")):
        if port is not None and not callable(getattr(port, method, None)):
            raise PortContractError(f"{name} has no {method}() method: see text2room.models.ports")
    backend = (config or default_config()).backend if backend is None else backend
    # 1. check inputs, all before any work and before anything is written
    prompt, config, frames = resolve_run(prompt, config, trajectory=trajectory, backend=backend, seed=seed,
                                         fast=fast, backend_options=backend_options, custom=inpainter is not None,
                                         force=force)
    _warn_unused(config, backend, inpainter is not None and depth_estimator is not None)
    fingerprint = run_fingerprint(prompt, config)
    out = Path(out_dir) if out_dir is not None else None
    staging = state = None
    try:
        if out is not None:
            check_out_dir(out, resume=resume, overwrite=overwrite)
            if resume and (out / STAGING).is_dir():  # the checkpoint before the models load: nothing new written
                staging = prepare_out_dir(out, resume=resume, overwrite=overwrite)
                state = _load_state(staging, fingerprint, frames, config)

        # 2. models (and their ports checked) before the output folder is touched
        t0 = time.perf_counter()
        first_center = np.linalg.inv(frames[0].world_to_camera)[:3, 3]  # the first frame is never moved
        be = (make_backend(backend, prompt, config, first_center) if (inpainter is None or depth_estimator is None)
              else Backend(None, None))
        be.inpainter = inpainter or be.inpainter
        be.depth_estimator = depth_estimator or be.depth_estimator
        for name, port, method in (("inpainter", be.inpainter, "inpaint"),
                                   ("depth estimator", be.depth_estimator, "predict")):
            if not callable(getattr(port, method, None)):
                raise PortContractError(f"the {backend} backend's {name} has no {method}() method")
        conditions_on_known_depth(be.depth_estimator)  # a flag that is not a bool breaks the contract here
        timings = {"models": time.perf_counter() - t0}
        if out is not None and staging is None:
            staging = prepare_out_dir(out, resume=resume, overwrite=overwrite)

        # 3. resume where the checkpoint says, or start; frames, checkpoints and the stage-1 mesh are written on a
        # background thread (the same bytes), which is done before Poisson (it holds the GIL)
        writer = BackgroundWriter() if staging is not None else None
        try:
            return _run(prompt, config, frames, be, staging, out, state, fingerprint, timings, started, progress,
                        writer)
        except EmptyMeshError:
            if writer is not None:
                writer.close(raise_errors=False)
            if staging is not None:  # no resume can help: the same settings give the same empty mesh
                unlock_staging(staging)
                shutil.rmtree(staging, ignore_errors=True)
                assert out is not None
                if out.is_dir() and not any(out.iterdir()):
                    out.rmdir()
            raise
        finally:
            if writer is not None:
                writer.close(raise_errors=False)  # (after a failure; a finished run has waited for its writes)
    finally:
        if staging is not None:
            unlock_staging(staging)


class EmptyMeshError(Text2RoomError):
    """The fused or final mesh came out empty (or too small to be a room): the settings or the depth cannot
    make one. The message names the stage and the likely cause."""


MIN_FACES = 100
"""Fewer faces than this after a stage is not a room (the --fast bedroom has about 300k after stage 1)."""


def _check_mesh(mesh: Mesh, stage: str, config: Text2RoomConfig, depth_medians: list) -> None:
    """Raise :class:`EmptyMeshError` if ``mesh`` (after ``stage``) has fewer than :data:`MIN_FACES` faces,
    naming the likely cause: frames too small, or depth the fusion cannot use (``depth_medians``: the median
    aligned depth of each fused frame, metres)."""
    if mesh.n_faces >= MIN_FACES:
        return
    w, h = config.camera.width, config.camera.height
    causes = []
    if min(w, h) < MIN_RESOLUTION:
        causes.append(f"the frames are too small ({w}x{h} px: use --resolution {MIN_RESOLUTION} or more)")
    d = float(np.median(depth_medians)) if depth_medians else None
    if d is None or not MIN_DEPTH_M <= d <= MAX_DEPTH_M or not causes:
        seen = f"median {d:.3g} m" if d is not None else "no frame fused"
        causes.append(f"the depth is unusable ({seen}; it must be z-depth in metres, about {MIN_DEPTH_M:g} to "
                      f"{MAX_DEPTH_M:g}: uint16 millimetres must be divided by 1000)")
    raise EmptyMeshError(f"the mesh is empty after {stage} ({mesh.n_faces} faces): likely " + ", or ".join(causes))


MIN_RESOLUTION = 64
"""Frames smaller than this (pixels, the shorter side) are the likely cause of an empty mesh."""
MIN_DEPTH_M, MAX_DEPTH_M = 0.05, 100.0
"""A median aligned depth outside this range (metres) is the likely cause of an empty mesh."""


def _load_state(staging: Path, fingerprint: str, frames: list, config: Text2RoomConfig):
    return load_checkpoint(staging, fingerprint, len(frames),
                           staging / "frames" if config.output.save_frames else None)


_BOOL_ARGS = ("fast", "resume", "overwrite", "force", "progress")


def _type(v) -> str:
    return type(v).__name__


def _check_arguments(**args) -> None:
    """:func:`generate`'s arguments of the wrong type: an :class:`ArgumentError` naming the first."""

    def bad(name: str, expected: str):
        return ArgumentError(f"generate({name}=...) must be {expected}, got {_type(args[name])} {args[name]!r:.60}")

    if not isinstance(args["prompt"], str):
        raise bad("prompt", "a string")
    if args["out_dir"] is not None and not isinstance(args["out_dir"], (str, os.PathLike)):
        raise bad("out_dir", "a folder path (str or Path) or None")
    if args["config"] is not None and not isinstance(args["config"], Text2RoomConfig):
        raise bad("config", "a Text2RoomConfig (text2room.config.default_config(), update(...)) or None")
    if args["trajectory"] is not None and not isinstance(args["trajectory"], (str, os.PathLike, list)):
        raise bad("trajectory", "a preset name, a trajectory JSON path or a list of entries")
    if args["backend"] is not None and not isinstance(args["backend"], str):
        raise bad("backend", "a backend name (str) or None")
    if args["backend_options"] is not None and not isinstance(args["backend_options"], dict):
        raise bad("backend_options", "a dict of models settings or None")
    seed = args["seed"]
    if seed is not None and (isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer))):
        raise bad("seed", "an int or None")
    for name in _BOOL_ARGS:
        if not isinstance(args[name], (bool, np.bool_)):
            raise bad(name, "True or False")


def _warn_unused(config: Text2RoomConfig, backend: str, own_ports: bool) -> None:
    """One warning line for the ``models`` settings a run does not use (they are set, but the backend is
    'synthetic', or both ports are the caller's), e.g. ``--start-image`` with the synthetic backend. (A
    backend you registered may read them: no warning.)"""
    if backend != "synthetic" and not own_ports:
        return
    default = ModelsConfig()
    unused = [f.name for f in dataclasses.fields(ModelsConfig)
              if f.name != "resolution" and getattr(config.models, f.name) != getattr(default, f.name)]
    if unused:
        who = "your own ports" if own_ports else f"the {backend} backend"
        flags = ", ".join("--" + n.replace("_", "-") for n in unused)
        log.warning("warning: %s not used by %s (only by --backend diffusers): ignored", flags, who)


def _run(prompt, config, frames, be, staging, out, state, fingerprint, timings, started, progress, writer):
    """:func:`generate`'s stages 1 to 3 and the outputs (see there)."""
    depth_medians: list = []  # (for the message of an empty mesh)
    on_frame = [lambda record, image, mask, depth: depth_medians.append(float(np.median(depth[::8, ::8])))]
    if staging is not None and config.output.save_frames:
        on_frame.append(frame_writer(staging / "frames", writer))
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
    _check_mesh(stage1, "stage 1", config, depth_medians)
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
    _check_mesh(stage2, "stage 2", config, depth_medians)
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
    try:
        final = finalize_mesh(stage2, config.postprocess, config.seed, steps)
    except ValueError as err:  # e.g. Poisson on a mesh the cleanup emptied
        if isinstance(err, Text2RoomError) or "empty" not in str(err):
            raise
        final = Mesh()
    _check_mesh(final, "the final surface (Poisson and cleanup)", config, depth_medians)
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
