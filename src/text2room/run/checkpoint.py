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
import logging
import os
import re
import shutil
import time
from pathlib import Path

import numpy as np

from ..camera import Intrinsics, View
from ..config import Text2RoomConfig, to_dict
from ..errors import Text2RoomError
from ..exports.formats import BackgroundWriter, atomic_path
from ..mesh import Mesh
from .pipeline import FrameRecord, PipelineState, records_json

log = logging.getLogger("text2room")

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


LOCK = ".lock"
"""The file in the staging folder that a working run holds an exclusive ``flock`` on (:func:`lock_staging`):
a second process on the same folder is refused; the OS releases the lock when the process ends, however."""

RUN_FILES = ("run.json", "mesh.ply", "mesh_stage1.ply", "mesh_stage2.ply", "mesh.glb", "ground_truth.ply",
             "poses.json", "trajectory.png", "trajectory_cameras.json", "config.json", "transforms.json",
             "flythrough.mp4")
"""The files `text2room generate` writes into a run folder (besides ``frames/``, ``renders/`` and the
backend's own meshes, whose PLY headers carry the run id)."""
LATER_FILES = ("metrics.json", "viewer.html", "mesh_export.glb", "mesh_export.ply", "mesh_export.obj",
               "mesh_export.mtl", "mesh_export_texture.png", "mesh_export_texture.jpg")
"""What the other subcommands write into a run folder by default (``eval``, ``view``, ``export``)."""
_RUN_SUBFOLDERS = {"frames": re.compile(r"\d{4,}_(rgb|mask|depth)\.png"), "renders": re.compile(r"\d{4,}\.png"),
                   "eval_views": re.compile(r"view_\d{3,}\.png|cameras\.json")}
_RUN_ID = re.compile(r"[0-9a-f]{16}")


def run_id_of(folder: Path) -> str | None:
    """The run id of ``folder`` if it provably holds a finished text2room run: its ``run.json`` is a JSON
    object whose ``run_id`` (16 hex digits) is the one in the header of one of its meshes (``mesh.ply``,
    ``mesh_stage1.ply``, ``mesh_stage2.ply``); else None (another tool's ``run.json`` is not ours)."""
    from ..exports.formats import ply_run_id

    path = folder / "run.json"
    try:
        if not path.is_file() or path.stat().st_size > 16 << 20:
            return None
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    run_id = data.get("run_id") if isinstance(data, dict) else None
    if not isinstance(run_id, str) or not _RUN_ID.fullmatch(run_id):
        return None
    for name in ("mesh.ply", "mesh_stage1.ply", "mesh_stage2.ply"):
        try:
            if (folder / name).is_file() and ply_run_id(folder / name) == run_id:
                return run_id
        except OSError:
            continue
    return None


def is_run_folder(folder: Path) -> bool:
    """``folder`` holds a text2room run: a finished one (:func:`run_id_of`) or an unfinished one (its staging
    folder)."""
    return (folder / STAGING).is_dir() or run_id_of(folder) is not None


def _describe_folder(out: Path) -> str:
    if (out / STAGING).is_dir():
        return "an unfinished run"
    if run_id_of(out) is not None:
        return "a finished run"
    if (out / "run.json").is_file():
        return "a run.json that text2room did not write"
    return "files that are not a text2room run"


def enclosing_run(path: Path) -> Path | None:
    """The text2room run folder (finished or not) that ``path`` lies inside, if any (``path`` itself not
    counted); a staging folder counts as inside its run."""
    path = Path(os.path.abspath(path))
    for parent in path.parents:
        if parent.name == STAGING or is_run_folder(parent):
            return parent.parent if parent.name == STAGING else parent
    return None


def refuse_run_output(path: Path, flag: str = "--out") -> None:
    """Refuse (Text2RoomError) a file to write that is one of a run's own outputs (``mesh.ply``, a frame,
    ...): a subcommand writes beside a run's outputs, never over them."""
    path = Path(os.path.abspath(path))
    folder, name = path.parent, path.name
    if folder.name in _RUN_SUBFOLDERS and is_run_folder(folder.parent):
        raise Text2RoomError(f"{flag} '{path}' is inside the {folder.name}/ folder of the run {folder.parent}: "
                             f"choose another file")
    if not is_run_folder(folder):
        return
    own = name in RUN_FILES or (folder / STAGING).name == name
    if not own and name.endswith(".ply") and path.is_file():
        from ..exports.formats import ply_run_id

        own = ply_run_id(path) is not None
    if own:
        raise Text2RoomError(f"{flag} '{path}' is an output of the run in {folder}: it is never overwritten; "
                             f"choose another file name (e.g. the default)")


def check_out_dir(out: Path, *, resume: bool = False, overwrite: bool = False) -> None:
    """The refusals of :func:`prepare_out_dir`, writing nothing: an empty or '.' path, a file, a folder inside
    another run, a non-empty folder without ``resume`` or ``overwrite``, a folder ``resume`` or ``overwrite``
    cannot use."""
    if str(out) in ("", "."):
        raise Text2RoomError("the output folder is empty or '.': name a new folder, e.g. --out outputs/room")
    if out.exists() and not out.is_dir():
        raise Text2RoomError(f"output folder '{out}' is a file: choose another --out")
    inside = enclosing_run(out)
    if inside is not None:
        raise Text2RoomError(f"output folder '{out}' is inside the text2room run {inside}: choose a folder "
                             f"outside it")
    entries = sorted(out.iterdir()) if out.is_dir() else []
    if not entries:
        return
    what = _describe_folder(out)
    if overwrite:
        if what not in ("an unfinished run", "a finished run"):
            raise Text2RoomError(f"output folder '{out}' holds {what}: --overwrite clears only a text2room "
                                 f"output folder; choose another --out")
    elif resume:
        if not (out / STAGING).is_dir():
            raise Text2RoomError(f"cannot resume in '{out}': it holds {what}, no unfinished run "
                                 f"(--overwrite to redo it, or another --out)")
    else:
        raise Text2RoomError(f"output folder '{out}' is not empty (it holds {what}): --resume continues an "
                             f"unfinished run, --overwrite replaces it, or choose another --out")


_LOCKS: dict[str, int] = {}


def lock_staging(staging: Path) -> None:
    """Take the exclusive lock of a staging folder (:data:`LOCK`) for this process, or refuse
    (Text2RoomError) if another process holds it. Released by :func:`unlock_staging` or the process's end."""
    import fcntl

    key = os.path.abspath(staging)
    if key in _LOCKS:
        raise Text2RoomError(f"another run is working in '{staging.parent}' (in this process): wait for it to end")
    fd = os.open(staging / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise Text2RoomError(f"another text2room process is working in '{staging.parent}': wait for it to end "
                             f"(then --resume), or choose another --out") from None
    _LOCKS[key] = fd


def unlock_staging(staging: Path) -> None:
    """Release the lock :func:`lock_staging` took (nothing if none)."""
    fd = _LOCKS.pop(os.path.abspath(staging), None)
    if fd is not None:
        os.close(fd)


def prepare_out_dir(out: Path, *, resume: bool = False, overwrite: bool = False) -> Path:
    """Make ``out`` ready for a run and return its staging folder (see :data:`STAGING`), locked for this
    process (:func:`lock_staging`; release it with :func:`unlock_staging`).

    An empty or missing folder is used as it is. A non-empty one is refused unless ``resume`` (it must hold
    an unfinished run: its checkpoint is used) or ``overwrite`` (it must hold a text2room run, finished or
    not: the files that run wrote are removed first, nothing else). A folder inside another run is refused
    (:func:`check_out_dir`)."""
    check_out_dir(out, resume=resume, overwrite=overwrite)
    staging = out / STAGING
    locked = False
    try:
        if staging.is_dir():
            lock_staging(staging)  # before anything in it is touched
            locked = True
        if overwrite and out.is_dir():
            clear_run(out)
        staging.mkdir(parents=True, exist_ok=True)
        probe = staging / ".write_test"
        probe.write_text("ok")
        probe.unlink()
        if not locked:
            lock_staging(staging)
            locked = True
    except OSError as err:
        if locked:
            unlock_staging(staging)
        raise Text2RoomError(f"output folder '{out}' cannot be written: {err.strerror or err}") from None
    except BaseException:
        if locked:
            unlock_staging(staging)
        raise
    return staging


def clear(folder: Path, keep: tuple[str, ...] = (LOCK,)) -> None:
    """Remove everything inside ``folder`` but the names in ``keep`` (links themselves, never what they point
    to). Only for a folder that is ours as a whole: the staging folder."""
    for e in folder.iterdir():
        if e.name in keep:
            continue
        shutil.rmtree(e) if e.is_dir() and not e.is_symlink() else e.unlink()


def clear_run(out: Path) -> list[Path]:
    """Remove what text2room wrote into the run folder ``out``, and nothing else: the staging folder's
    contents (its lock kept), :data:`RUN_FILES` and :data:`LATER_FILES`, the PLYs whose header carries the
    run id, and the frames and renders (by their names; the folders only when that leaves them empty).
    Returns the user's files left in place (e.g. a ``thesis.tex`` beside the run)."""
    from ..exports.formats import ply_run_id

    staging = out / STAGING
    if staging.is_dir():
        clear(staging)
    run_id = run_id_of(out)
    for e in sorted(out.iterdir()):
        if e.name == STAGING or e.is_symlink() or not e.exists():
            if e.is_symlink() and e.name in RUN_FILES + LATER_FILES:
                e.unlink()
            continue
        if e.is_dir() and e.name in _RUN_SUBFOLDERS:
            pattern = _RUN_SUBFOLDERS[e.name]
            for f in e.iterdir():
                if pattern.fullmatch(f.name) and (f.is_file() or f.is_symlink()):
                    f.unlink()
            if not any(e.iterdir()):
                e.rmdir()
        elif e.is_file() and e.name in RUN_FILES + LATER_FILES:
            e.unlink()
        elif e.is_file() and e.suffix == ".ply" and run_id is not None and ply_run_id(e) == run_id:
            e.unlink()
    left = [e for e in sorted(out.iterdir()) if e.name != STAGING]
    if left:
        log.info("--overwrite kept %d file(s) of yours in %s: %s", len(left), out,
                 ", ".join(e.name for e in left[:5]) + (", ..." if len(left) > 5 else ""))
    return left


def publish(staging: Path, out: Path) -> None:
    """Move the finished outputs from ``staging`` into ``out`` (``run.json`` last, so that a folder with a
    ``run.json`` holds a complete run), then remove ``staging``. A folder already in ``out`` (``frames/``,
    left by a publish that died, or the user's) is merged into: only the names the run writes are replaced."""
    names = sorted(p.name for p in staging.iterdir() if p.name != CHECKPOINT and not p.name.startswith("."))
    names.sort(key=lambda n: n == "run.json")
    for name in names:
        _move(staging / name, out / name)
    shutil.rmtree(staging)


def _move(src: Path, target: Path) -> None:
    if src.is_dir() and target.is_dir() and not target.is_symlink():
        for child in sorted(src.iterdir()):
            _move(child, target / child.name)
        src.rmdir()
    else:
        os.replace(src, target)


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
                          if state.planes is not None else {})})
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
    why = _check_state(mesh, weights, next_frame, records, data, n_frames, frames_dir)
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
    for k, v in data["timings"].items():
        state.timings[k] = list(v)
    for k, v in data.get("stats", {}).items():
        state.stats[k] = list(v)
    return state


def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def _check_state(mesh: Mesh, weights, next_frame, records: list, data: dict, n_frames: int | None,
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
