"""One scene of a batch: what its folder holds, and running it (the same function here and in a Ray task).

A scene's failure is its row's (status ``failed``, a one-line error), never the batch's.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import time
from contextlib import contextmanager
from pathlib import Path

from ..api import generate
from ..errors import Text2RoomError, one_line
from ..run.folder import CHECKPOINT, STAGING
from .spec import Scene
from .tables import _metrics, _read_metrics, _read_run_json, _run_info

BATCH_DIR = ".text2room-batch"
"""Inside ``OUT``: one ``<name>.attempts`` file per scene, a JSON line per attempt (pid, host, start time)."""


def _checkpoint_run_id(path: Path) -> str | None:
    import numpy as np

    try:
        with np.load(path) as arrays:
            return json.loads(arrays["state"].tobytes().decode()).get("fingerprint")
    except Exception:  # noqa: BLE001 - damaged: treated as another run's
        return None


def scene_state(folder: Path, run_id: str) -> str:
    """``new`` (missing or empty), ``finished`` / ``unfinished`` (a run of this run id; unfinished also when
    it died before its first checkpoint), ``other-finished`` / ``other-unfinished`` (a run of another spec,
    or a damaged one), ``foreign`` (files that are not a text2room run) or ``file``."""
    if not folder.exists() and not folder.is_symlink():
        return "new"
    if not folder.is_dir():
        return "file"
    if (folder / STAGING).is_dir():
        checkpoint = folder / STAGING / CHECKPOINT
        if not checkpoint.exists():
            return "unfinished"
        return "unfinished" if _checkpoint_run_id(checkpoint) == run_id else "other-unfinished"
    if (folder / "run.json").is_file():
        info = _read_run_json(folder)
        return "finished" if info is not None and info.get("run_id") == run_id else "other-finished"
    return "foreign" if any(folder.iterdir()) else "new"


def plan(scenes: list[Scene], out: Path, *, overwrite: bool = False, evaluate: bool = False) -> None:
    """Set each scene's ``action`` from what its folder holds; raise one :class:`Text2RoomError` (before
    anything is written) for folders the batch must not touch."""
    if out.exists() and not out.is_dir():
        raise Text2RoomError(f"--out '{out}' is a file: name a folder for the scenes")
    problems = []
    for s in scenes:
        folder = out / s.name
        state = scene_state(folder, s.run_id)
        if state == "finished":
            s.action = "eval" if evaluate and _read_metrics(folder) is None else "skip"
        elif state == "unfinished":
            s.action = "resume"
        elif state == "new":
            s.action = "run"
        elif state.startswith("other-") and overwrite:
            s.action = "overwrite"
        elif state.startswith("other-"):
            what = "a finished" if state == "other-finished" else "an unfinished"
            problems.append(f"scene '{s.name}' (line {s.line}): {folder} holds {what} run of another prompt or "
                            f"settings: --overwrite redoes it, or give the line another \"name\"")
        else:
            what = "is a file" if state == "file" else "holds files that are not a text2room run"
            problems.append(f"scene '{s.name}' (line {s.line}): {folder} {what}: give the line another "
                            f"\"name\", or choose another --out")
    if problems:
        more = len(problems) - 1
        raise Text2RoomError(problems[0] + (f" (and {more} more scene{'s' * (more > 1)})" if more else ""))


def describe_error(err: BaseException) -> str:
    """One line for a scene's failure, the line the CLI would print (:func:`text2room.errors.one_line`)."""
    return one_line(err)


def record_attempt(batch_dir: str | Path, name: str, **extra) -> int:
    """Append this process's pid and host (and ``extra``) to ``<batch_dir>/<name>.attempts``; return the
    attempt number."""
    path = Path(batch_dir) / f"{name}.attempts"
    record = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time(), **extra}
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record) + "\n")
    return len(read_attempts(batch_dir, name))


def read_attempts(batch_dir: str | Path, name: str) -> list[dict]:
    try:
        text = (Path(batch_dir) / f"{name}.attempts").read_text(encoding="utf-8")
    except OSError:
        return []
    return [json.loads(ln) for ln in text.splitlines() if ln.strip()]


@contextmanager
def _scene_logs(show: bool):
    """Keep generate's own INFO lines (frame count, memory estimate) out of the batch's output."""
    logger = logging.getLogger("text2room")
    level = logger.level
    if not show:
        logger.setLevel(max(logging.WARNING, level))
    try:
        yield
    finally:
        logger.setLevel(level)


def run_scene(scene: Scene, out: str | Path, *, evaluate: bool = False, eval_views: int = 60,
              batch_dir: str | Path | None = None, show_logs: bool = False) -> dict:
    """Run one scene into ``out/<name>`` and return its row. A scene's failure is returned (status
    ``failed`` with a one-line error), never raised. What to do is decided again from the folder, so that a
    retried Ray task resumes from the checkpoint its first attempt left."""
    t0 = time.perf_counter()
    folder = Path(out) / scene.name
    row = {"status": "done", "error": "", "attempts": 1}
    try:
        with _scene_logs(show_logs):
            state = scene_state(folder, scene.run_id)
            if batch_dir is not None:  # what this attempt found: a retry finds its predecessor's checkpoint
                row["attempts"] = record_attempt(batch_dir, scene.name, found=state,
                                                 checkpoint=(folder / STAGING / CHECKPOINT).is_file())
            if state == "finished":  # only its metrics were missing, or an earlier attempt got this far
                row["status"] = "skipped" if scene.action in ("skip", "eval") else "done"
            else:
                generate(scene.prompt, folder, config=scene.config, backend=scene.backend,
                         resume=state == "unfinished",
                         overwrite=state.startswith("other-") and scene.action == "overwrite", progress=False)
            row.update(_run_info(folder))
            if evaluate:
                row["metrics"] = _metrics(folder, eval_views)
    except Exception as err:  # noqa: BLE001 - a scene's failure is its row's, the batch goes on
        row.update(status="failed", error=describe_error(err))
    row["wall_s"] = round(time.perf_counter() - t0, 2)
    return row


def _ray_task(scene: Scene, out: str, evaluate: bool, eval_views: int, batch_dir: str, show_logs: bool) -> dict:
    """The body of the Ray task of one scene (a module-level function: workers import it by name)."""
    if show_logs:
        logging.basicConfig(level=logging.INFO, format="text2room: %(message)s")
    return run_scene(scene, out, evaluate=evaluate, eval_views=eval_views, batch_dir=batch_dir,
                     show_logs=show_logs)
