"""A run's output folder: the staging folder a run writes into until it is finished, its lock, the refusals
(a folder that is not empty, not ours, or inside another run), ``--overwrite``'s clearing of what a run wrote
(and nothing else) and the publishing of the finished set, ``run.json`` last.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
from pathlib import Path

from ..errors import Text2RoomError

log = logging.getLogger("text2room")

STAGING = ".text2room-partial"
"""The folder inside ``out_dir`` where a run writes until it is finished (checkpoint, frames, outputs); the
finished set is then moved into ``out_dir``, ``run.json`` last."""
CHECKPOINT = "checkpoint.npz"
"""The checkpoint file in the staging folder (:mod:`text2room.run.checkpoint`); never published."""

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
