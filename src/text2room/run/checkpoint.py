"""A run's checkpoint: what lets a run that died resume exactly.

A run writes into a staging folder inside its output folder (:mod:`text2room.run.folder`) until it is finished.
After a trajectory of stage 1 (the first, the last, and any other that ends :data:`CHECKPOINT_INTERVAL_S` or more
after the last save: :class:`Checkpointer`) it replaces one checkpoint file there (``checkpoint.npz``): the fused
mesh, its consensus weights and the pipeline state; ``resume`` continues from it if the run's fingerprint
(:func:`run_fingerprint`) is the same. A resumed run gives the same bytes whichever checkpoint it starts from.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from .._files import atomic_path
from ..camera import Intrinsics, View
from ..config import Text2RoomConfig, to_dict
from ..errors import Text2RoomError
from ..exports.formats import BackgroundWriter
from ..mesh import Mesh
from .folder import CHECKPOINT
from .pipeline import FrameRecord, PipelineState, records_json

CHECKPOINT_INTERVAL_S = 30.0
"""Seconds of stage 1 between two checkpoints at least (a default run's fused mesh is ~200 MB on disk; one
after every trajectory wrote 4 GB per run): what a run that dies loses at most, besides its last trajectory."""


def run_fingerprint(prompt: str, config: Text2RoomConfig) -> str:
    """The run id: a hash of everything the result depends on (prompt and the resolved config, which holds the
    trajectory, the backend and the model options). Two runs with the same id give the same files."""
    blob = json.dumps({"prompt": prompt, "config": to_dict(config)}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class Checkpointer:
    """The ``checkpoint(state)`` callback of :meth:`~text2room.run.pipeline.Text2RoomPipeline.run_generation`:
    :func:`save_checkpoint` after the first trajectory, after the last (``state.next_frame == n_frames``), and
    after any other that ends :data:`CHECKPOINT_INTERVAL_S` or more after the last save began.

    With a ``writer`` (:class:`~text2room.exports.formats.BackgroundWriter`, the one the frames go to) a copy of the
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


def planes_json(planes: list) -> list[dict]:
    """The structure stage's planes as JSON (floats round-trip exactly)."""
    return [{"normal": [float(x) for x in p.normal], "offset": float(p.offset), "seed_tolerance": p.seed_tolerance,
             "name": p.name, "band": p.band} for p in planes]


def planes_from_json(items: list) -> list:
    from ..method.structure import Plane

    return [Plane(np.array(p["normal"], np.float64), float(p["offset"]), float(p["seed_tolerance"]), p["name"],
                  p["band"]) for p in items]


def checkpoint_arrays(state: PipelineState, fingerprint: str, copy: bool = False) -> dict[str, np.ndarray]:
    """What :func:`save_checkpoint` writes: the mesh, its weights and the state as JSON (``state``, bytes). The
    fusion buffers are handed over as they are unless ``copy``; the faces as int32 when the vertex count
    allows (half the bytes; :func:`load_checkpoint` reads either)."""
    meta = json.dumps({"fingerprint": fingerprint, "next_frame": state.next_frame,
                       "records": records_json(state.records),
                       "timings": {k: list(v) for k, v in state.timings.items()},
                       "stats": {k: list(v) for k, v in state.stats.items()},
                       **({"structure_at": state.structure_at} if state.structure_at else {}),
                       **({"planes": planes_json(state.planes), "planes_at": state.planes_at}
                          if state.planes is not None else {}),
                       **({"gravity_views": state.gravity_views} if state.gravity_views else {}),
                       **({"wall_views": state.wall_views} if state.wall_views else {}),
                       **({"crease_heights": state.crease_heights} if state.crease_heights else {})})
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


def load_checkpoint(staging: Path, fingerprint: str, n_frames: int | None = None,
                    frames_dir: Path | None = None) -> PipelineState | None:
    """The state saved by :func:`save_checkpoint` in ``staging`` (None: there is none); refused
    (Text2RoomError, one line) if written by a run with another fingerprint, or damaged: unreadable, or not
    consistent with itself and the run (``n_frames``: the run's stage-1 frame count; ``frames_dir``: where its
    frames are, when it writes them): see :func:`_check_state`."""
    path = staging / CHECKPOINT
    if not path.exists():
        return None

    def damaged(why: str) -> Text2RoomError:
        return Text2RoomError(f"checkpoint {path} is damaged ({why}): start over with --overwrite")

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
        next_frame = data["next_frame"]
    except Exception as err:  # noqa: BLE001 - any damage: truncated zip, missing key, bad JSON
        raise damaged(type(err).__name__) from None
    if data.get("fingerprint") != fingerprint:
        raise Text2RoomError(f"cannot resume in '{staging.parent}': it holds a run with another prompt, trajectory or "
                             f"settings (--overwrite to replace it, or another --out)")
    why = _check_state(mesh, weights, next_frame, records, data, n_frames=n_frames, frames_dir=frames_dir)
    if why:
        raise damaged(why)
    state = PipelineState(mesh=mesh, next_frame=int(next_frame), weights=weights)
    state.records.extend(records)
    state.structure_at = int(data.get("structure_at", 0))  # (structure.every_frames: where the stage last ran)
    if "planes" in data:  # the per-frame correction's planes (structure.detect_every: when they were found)
        try:
            state.planes, state.planes_at = planes_from_json(data["planes"]), int(data["planes_at"])
        except Exception as err:  # noqa: BLE001 - any damage: a missing key, a wrong type
            raise damaged(f"planes: {type(err).__name__}") from None
    if "gravity_views" in data:  # the floor's and the ceiling's heights as each frame saw them
        try:
            state.gravity_views = {str(k): [float(y) for y in v] for k, v in dict(data["gravity_views"]).items()}
        except Exception as err:  # noqa: BLE001 - any damage: a wrong type
            raise damaged(f"gravity_views: {type(err).__name__}") from None
    if "wall_views" in data:  # each frame's own views of the mesh's walls
        from ..method.structure.gravity import ROW

        try:
            state.wall_views = [[float(x) for x in v] for v in data["wall_views"]]
            if any(len(v) not in (5, 8, ROW) for v in state.wall_views):  # (5, 8: older runs' rows)
                raise ValueError
        except Exception as err:  # noqa: BLE001 - any damage: a wrong type or length
            raise damaged(f"wall_views: {type(err).__name__}") from None
    if "crease_heights" in data:  # the floor's and the ceiling's heights from the walls' feet
        try:
            state.crease_heights = {str(k): float(v) for k, v in dict(data["crease_heights"]).items()}
        except Exception as err:  # noqa: BLE001 - any damage: a wrong type
            raise damaged(f"crease_heights: {type(err).__name__}") from None
    for k, v in data["timings"].items():
        state.timings[k] = list(v)
    for k, v in data.get("stats", {}).items():
        state.stats[k] = list(v)
    return state


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _check_state(mesh: Mesh, weights, next_frame, records: list, data: dict, *, n_frames: int | None,
                 frames_dir: Path | None) -> str | None:
    """Why a loaded checkpoint cannot be the state of this run (None: it can): the arrays' shapes, types and
    values (finite; colours in [0, 1]; face indices in range; weights >= 0, one per vertex), ``next_frame``
    in 1..``n_frames``, the records numbered 0, 1, ... (at most one per frame done), their poses finite, the
    timings and stats lists of numbers, and the frames the records count present in ``frames_dir``."""
    v, c, f, w = (np.asarray(a) for a in (mesh.vertices, mesh.colors, mesh.faces, weights))
    n = len(v)
    if v.ndim != 2 or v.shape[1:] != (3,) or not np.issubdtype(v.dtype, np.floating):
        return f"vertices of shape {v.shape} and type {v.dtype}"
    if c.shape != v.shape or not np.issubdtype(c.dtype, np.floating):
        return f"{len(c)} colours for {n} vertices"
    if f.ndim != 2 or f.shape[1:] != (3,) or not np.issubdtype(f.dtype, np.integer):
        return f"faces of shape {f.shape} and type {f.dtype}"
    if w.shape != (n,) or not np.issubdtype(w.dtype, np.floating):
        return f"{w.size} weights for {n} vertices"
    if not (np.isfinite(v).all() and np.isfinite(c).all() and np.isfinite(w).all()):
        return "values that are NaN or inf"
    if c.size and (c.min() < 0 or c.max() > 1):
        return "colours outside 0..1"
    if w.size and w.min() < 0:
        return "negative weights"
    if f.size and (f.min() < 0 or f.max() >= n):
        return f"face indices outside 0..{n - 1}"
    if not _is_int(next_frame) or next_frame < 1 or (n_frames is not None and next_frame > n_frames):
        return f"next frame {next_frame!r} of {n_frames if n_frames is not None else '?'}"
    if len(records) > next_frame:
        return f"{len(records)} frames recorded but {next_frame} done"
    for k, r in enumerate(records):
        if r.index != k or not np.asarray(r.view.world_to_camera).shape == (4, 4) \
                or not np.isfinite(r.view.world_to_camera).all():
            return f"frame record {k}"
    for section in ("timings", "stats"):
        lists = data.get(section, {})
        if not isinstance(lists, dict) or not all(isinstance(x, list) for x in lists.values()):
            return section
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for xs in lists.values() for x in xs):
            return f"{section} that are not numbers"
    if any(not _is_int(k) or not 0 <= k < next_frame for k in data.get("stats", {}).get("discarded_frames", [])):
        return "discarded frames out of range"
    if frames_dir is not None and records:
        have = {p.name for p in frames_dir.iterdir()} if frames_dir.is_dir() else set()
        for r in records:
            for kind in ("rgb", "mask", "depth"):
                if f"{r.index:04d}_{kind}.png" not in have:
                    return f"frame {r.index:04d}_{kind}.png is missing"
    return None
