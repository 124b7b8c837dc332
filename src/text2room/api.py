"""``text2room.generate``: the Python API behind ``text2room generate``.

It checks and resolves a run's inputs (:func:`resolve_run`: the prompt, the layered config, the trajectory), builds
the model backend (:mod:`text2room.run.backends`) and runs the pipeline in a :class:`~text2room.run.run.Run`, which
owns the output folder, the checkpoint (``resume=True`` continues a run that died) and the outputs.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from . import trajectories as traj
from .config import Text2RoomConfig, check_config, default_config, layered
from .errors import ArgumentError, PortContractError, Text2RoomError
from .registry import lookup
from .run.backends import BACKENDS, Backend, make_backend, register_backend, warn_unused_options
from .run.budget import check_budget
from .run.run import EmptyMeshError, GenerationResult, Run

__all__ = ["generate", "resolve_run", "GenerationResult", "EmptyMeshError", "Backend", "BACKENDS", "register_backend",
           "make_backend", "Text2RoomError"]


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
    warn_unused_options(config, backend, inpainter is not None and depth_estimator is not None)
    with Run(prompt, config, frames, out_dir, resume=resume, overwrite=overwrite, progress=progress,
             started=started) as run:
        run.check_folder()  # 2. the folder's refusals, and a checkpoint to resume, before any work
        be = run.load_backend(backend, inpainter=inpainter, depth_estimator=depth_estimator)  # 3. the models
        run.open()  # 4. the staging folder (nothing is written before the models and their ports are checked)
        return run.execute(be)  # 5. stages 1 and 2, the final surface, the outputs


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
