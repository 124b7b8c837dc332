"""A run's output folder and its checkpoint: what lets a run that died resume exactly.

A run writes into a staging folder inside its output folder (:data:`STAGING`) until it is finished, then
moves the finished set into place (:func:`publish`). After a trajectory of stage 1 (the first, the last, and
any other that ends :data:`CHECKPOINT_INTERVAL_S` or more after the last save: :class:`Checkpointer`) it
replaces one checkpoint file there (:data:`CHECKPOINT`): the fused mesh, its consensus weights and the
pipeline state; ``resume`` continues from it if the run's fingerprint (:func:`run_fingerprint`) is the same.
A resumed run gives the same bytes whichever checkpoint it starts from.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np

from .camera import Intrinsics, View
from .config import Text2RoomConfig, to_dict
from .errors import Text2RoomError
from .export import BackgroundWriter, atomic_path
from .mesh import Mesh
from .pipeline import FrameRecord, PipelineState, records_json

STAGING = ".text2room-partial"
"""The folder inside ``out_dir`` where a run writes until it is finished (checkpoint, frames, outputs); the
finished set is then moved into ``out_dir``, ``run.json`` last."""
CHECKPOINT = "checkpoint.npz"
CHECKPOINT_INTERVAL_S = 30.0
"""Seconds of stage 1 between two checkpoints at least (a default run's fused mesh is ~200 MB on disk; one
after every trajectory wrote 4 GB per run): what a run that dies loses at most, besides its last trajectory."""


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
            clear(out)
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


def clear(folder: Path) -> None:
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


class Checkpointer:
    """The ``checkpoint(state)`` callback of :meth:`~text2room.pipeline.Text2RoomPipeline.run_generation`:
    :func:`save_checkpoint` after the first trajectory, after the last (``state.next_frame == n_frames``), and
    after any other that ends :data:`CHECKPOINT_INTERVAL_S` or more after the last save began.

    With a ``writer`` (:class:`~text2room.export.BackgroundWriter`, the one the frames go to) a copy of the
    state is written on its thread, after the frames queued before it (so a checkpoint on disk never runs
    ahead of the frames), and only once the previous checkpoint is written: the same bytes."""

    def __init__(self, staging: Path, fingerprint: str, n_frames: int, writer: BackgroundWriter | None = None):
        self.staging, self.fingerprint, self.n_frames = staging, fingerprint, n_frames
        self.writer = writer
        self._last: float | None = None
        self.saves = 0

    def __call__(self, state: PipelineState) -> None:
        due = self._last is None or time.perf_counter() - self._last >= CHECKPOINT_INTERVAL_S
        if due or state.next_frame >= self.n_frames:
            self._last = time.perf_counter()
            if self.writer is None:
                save_checkpoint(self.staging, state, self.fingerprint)
            else:
                self.writer.wait()  # the previous checkpoint is written: one copy of the state at a time
                self.writer.submit(_write_checkpoint, self.staging, checkpoint_arrays(state, self.fingerprint, True))
            self.saves += 1


def checkpoint_arrays(state: PipelineState, fingerprint: str, copy: bool = False) -> dict[str, np.ndarray]:
    """What :func:`save_checkpoint` writes: the mesh, its weights and the state as JSON (``state``, bytes). The
    fusion buffers are handed over as they are unless ``copy``; the faces as int32 when the vertex count
    allows (half the bytes; :func:`load_checkpoint` reads either)."""
    meta = json.dumps({"fingerprint": fingerprint, "next_frame": state.next_frame,
                       "records": records_json(state.records),
                       "timings": {k: list(v) for k, v in state.timings.items()},
                       "stats": {k: list(v) for k, v in state.stats.items()}})
    fused = state.fused
    live = fused.view()
    faces = fused.live_faces(np.int32 if live.n_vertices < 2**31 else np.int64)
    keep = np.array if copy else np.asarray
    return {"vertices": keep(live.vertices), "colors": keep(live.colors), "faces": faces,
            "weights": keep(fused.weights), "state": np.frombuffer(meta.encode(), np.uint8).copy()}


def _write_checkpoint(staging: Path, arrays: dict[str, np.ndarray]) -> None:
    with atomic_path(staging / CHECKPOINT) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, vertices=arrays["vertices"], colors=arrays["colors"], faces=arrays["faces"],
                     weights=arrays["weights"], state=arrays["state"])


def save_checkpoint(staging: Path, state: PipelineState, fingerprint: str) -> None:
    """One file, replaced atomically: the mesh, its weights and the state as JSON (:func:`checkpoint_arrays`,
    written as they are: no copy of the mesh)."""
    _write_checkpoint(staging, checkpoint_arrays(state, fingerprint))


def load_checkpoint(staging: Path, fingerprint: str) -> PipelineState | None:
    """The state saved by :func:`save_checkpoint` in ``staging`` (None: there is none); refused
    (Text2RoomError) if damaged or written by a run with another fingerprint."""
    path = staging / CHECKPOINT
    if not path.exists():
        return None
    try:
        with np.load(path) as arrays:
            data = json.loads(arrays["state"].tobytes().decode())
            mesh = Mesh(arrays["vertices"], arrays["colors"], arrays["faces"])
            weights = arrays["weights"]
        records = [FrameRecord(r["index"], r["stage"],
                               View(Intrinsics(**r["intrinsics"]), np.array(r["world_to_camera"])),
                               r["prompt"], r["new_faces"], r["removed_faces"], r["unobserved_pixels"],
                               r.get("trajectory", -1))
                   for r in data["records"]]
        next_frame = int(data["next_frame"])
    except Exception as err:  # noqa: BLE001 - any damage: truncated zip, missing key, bad JSON
        raise Text2RoomError(f"checkpoint {path} is damaged ({type(err).__name__}): "
                             f"start over with --overwrite") from None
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
