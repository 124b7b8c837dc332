"""``text2room batch``: many rooms from one spec file, one after another in this process or as Ray tasks.

A *spec* is a text file with one prompt a line, or JSON lines (``.jsonl``, or a file whose first scene line
starts with ``{``) with the fields ``prompt`` (required), ``seed``, ``trajectory`` (a preset, ``auto``, a
trajectory JSON path or a list of entries), ``config`` (an object of settings, or the path of a JSON file),
``backend`` (``synthetic`` or ``diffusers``) and ``name``. Blank lines and lines starting with ``#`` are
skipped. Relative paths in a line are relative to the spec file's folder. The whole spec is checked (every
setting and trajectory resolved, every name unique) before anything starts or is written.

Each scene is written to ``OUT/<name>/`` (default name: the prompt's words and the seed, e.g.
``a-bedroom-with-a-bed-0``) by :func:`text2room.api.generate`, exactly as ``text2room generate`` writes it.
A scene whose folder holds a finished run with the scene's run id is skipped; one with an unfinished run of
the same spec resumes from its checkpoint; one with a run of another spec is refused up front unless
``overwrite`` (then redone); a folder that is not a text2room run is never touched.

``OUT/batch.csv`` and ``OUT/batch.json`` list every scene (rewritten atomically as scenes finish); Ray
tasks record each attempt (pid, host) in ``OUT/.text2room-batch/<name>.attempts``.
"""

from __future__ import annotations

import csv
import hashlib
import json
import logging
import math
import os
import re
import socket
import time
import unicodedata
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .api import CHECKPOINT, STAGING, generate, resolve_run, run_fingerprint
from .config import Text2RoomConfig, default_config, fast_config, read_config_file, update
from .errors import Text2RoomError, read_user_text
from .export import atomic_path, write_json
from .trajectories import list_presets

log = logging.getLogger("text2room")

FIELDS = ("prompt", "seed", "trajectory", "config", "backend", "name")
"""The fields of a JSON spec line."""
BACKENDS = ("synthetic", "diffusers")
BATCH_DIR = ".text2room-batch"
"""Inside ``OUT``: one ``<name>.attempts`` file per scene, a JSON line per attempt (pid, host, start time)."""
TABLES = ("batch.csv", "batch.json")
SCENES_FAILED = 5
"""Exit code of ``text2room batch`` when the batch ran but one or more scenes failed."""
COLUMNS = ("name", "prompt", "seed", "backend", "status", "error", "attempts", "frames", "faces", "wall_s",
           "run_id")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
_SKIP_METRICS = ("n_points", "n_vertices", "n_faces", ".n", ".width", ".height", ".seed", "n_views")


@dataclass
class Scene:
    """One line of the spec, resolved: ``config`` is what :func:`generate` will run (trajectory and backend
    written into it) and ``run_id`` the id its ``run.json`` will carry."""

    line: int
    name: str
    prompt: str
    backend: str
    config: Text2RoomConfig
    run_id: str
    action: str = "run"
    """What the batch does with it: run (a new folder), resume, overwrite, eval (finished; only its metrics
    are missing) or skip."""

    @property
    def seed(self) -> int:
        return self.config.seed


@dataclass
class BatchResult:
    rows: list
    """One dict per scene, in spec order (the rows of ``batch.json``)."""
    paths: dict
    """``csv`` and ``json``: the two tables."""
    mode: str
    """``local``, ``ray`` or ``none`` (every scene was skipped)."""
    wall_s: float

    @property
    def counts(self) -> dict:
        return {k: sum(r["status"] == k for r in self.rows) for k in ("done", "skipped", "failed")}

    @property
    def failed(self) -> int:
        return self.counts["failed"]


# --- the spec ---------------------------------------------------------------------------------------------

def default_name(prompt: str, seed: int) -> str:
    """The folder name of a scene without a ``name``: the prompt's words (ASCII, lower case, at most about 40
    characters) and the seed, e.g. ``a-bedroom-with-a-bed-0``."""
    text = unicodedata.normalize("NFKD", prompt).encode("ascii", "ignore").decode().lower()
    words = re.findall(r"[a-z0-9]+", text)
    slug = ""
    for w in words:
        if slug and len(slug) + 1 + len(w) > 40:
            break
        slug = f"{slug}-{w}" if slug else w[:40]
    if not slug:  # no ASCII letters or digits at all
        slug = "room-" + hashlib.sha256(prompt.encode()).hexdigest()[:8]
    return f"{slug}-{seed}"


def absolute_paths(overrides: dict, folder: Path) -> dict:
    """A copy of a (partial) settings dict whose relative file paths (``models.start_image``, a trajectory
    file in ``trajectory.trajectory``) are made absolute against ``folder``: a Ray worker runs elsewhere."""
    out = json.loads(json.dumps(overrides)) if isinstance(overrides, dict) else overrides
    if not isinstance(out, dict):
        return out
    models = out.get("models")
    if isinstance(models, dict) and isinstance(models.get("start_image"), str) and models["start_image"]:
        models["start_image"] = str(_against(models["start_image"], folder))
    trajectory = out.get("trajectory")
    if isinstance(trajectory, dict) and isinstance(trajectory.get("trajectory"), str):
        trajectory["trajectory"] = _trajectory_path(trajectory["trajectory"], folder)
    return out


def _against(path: str, folder: Path) -> Path:
    p = Path(path).expanduser()
    return p if p.is_absolute() else (folder / p).absolute()


def _trajectory_path(spec: str, folder: Path) -> str:
    if spec == "auto" or spec in list_presets():
        return spec
    return str(_against(spec, folder))


def _type_name(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false", type(None): "null"}.get(
        type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__)


def _parse_line(no: int, text: str, jsonl: bool, folder: Path, base: Text2RoomConfig, backend: str) -> Scene:
    if not jsonl:
        fields = {"prompt": text}
    else:
        try:
            fields = json.loads(text)
        except json.JSONDecodeError as err:
            raise Text2RoomError(f"not valid JSON: {err.msg} at column {err.colno}") from None
        if not isinstance(fields, dict):
            raise Text2RoomError(f"a line must be a JSON object with a \"prompt\", got {_type_name(fields)}")
    unknown = [k for k in fields if k not in FIELDS]
    if unknown:
        raise Text2RoomError(f"unknown field '{unknown[0]}' (fields: {', '.join(FIELDS)})")
    prompt = fields.get("prompt")
    if prompt is None:
        raise Text2RoomError("\"prompt\" is missing")
    if not isinstance(prompt, str) or not prompt.strip():
        raise Text2RoomError(f"\"prompt\" must be a non-empty string, got {json.dumps(prompt)}")
    cfg = base
    if "config" in fields:
        c = fields["config"]
        if isinstance(c, str):
            c = read_config_file(_against(c, folder))
        elif not isinstance(c, dict):
            raise Text2RoomError(f"\"config\" must be an object of settings or the path of a JSON file, got "
                                 f"{_type_name(c)}")
        cfg = update(cfg, absolute_paths(c, folder))
    if "seed" in fields:
        seed = fields["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= 2**32 - 1:
            raise Text2RoomError(f"\"seed\" must be an integer in 0..{2**32 - 1}, got {json.dumps(seed)}")
        cfg = update(cfg, {"seed": seed})
    backend = fields.get("backend", backend)
    if backend not in BACKENDS:
        raise Text2RoomError(f"\"backend\" must be one of {', '.join(BACKENDS)}, got {json.dumps(backend)}")
    trajectory = fields.get("trajectory")
    if isinstance(trajectory, str):
        trajectory = _trajectory_path(trajectory, folder)
    elif trajectory is not None and not isinstance(trajectory, list):
        raise Text2RoomError(f"\"trajectory\" must be a preset name, 'auto', a file path or a list of entries, "
                             f"got {_type_name(trajectory)}")
    prompt, cfg, _ = resolve_run(prompt, cfg, trajectory=trajectory, backend=backend)
    name = fields.get("name")
    if name is None:
        name = default_name(prompt, cfg.seed)
    elif not isinstance(name, str) or not _NAME.fullmatch(name) or name.lower() in TABLES:
        raise Text2RoomError(f"\"name\" must be a folder name of letters, digits, '.', '_' and '-' (at most 100, "
                             f"not starting with '.' or '-', not {' or '.join(TABLES)}), got {json.dumps(name)}")
    return Scene(no, name, prompt, backend, cfg, run_fingerprint(prompt, cfg))


def read_spec(spec: str | Path, *, config: Text2RoomConfig | None = None, fast: bool = False,
              backend: str = "synthetic") -> list[Scene]:
    """Parse and resolve every line of ``spec``; raise one :class:`Text2RoomError` naming the first bad line
    (``SPEC:LINE: ...``) and how many others are bad. ``config``: the settings under every line (a line's own
    ``config`` goes over them); ``fast``: the ``--fast`` settings over ``config``; ``backend``: for lines
    that name none."""
    path = Path(spec)
    text = read_user_text(path, "spec file")
    if backend not in BACKENDS:
        raise Text2RoomError(f"unknown backend '{backend}' (choose {' or '.join(BACKENDS)})")
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = [(i + 1, ln.strip()) for i, ln in enumerate(text.replace("\r\n", "\n").split("\n"))]
    lines = [(no, ln) for no, ln in lines if ln and not ln.startswith("#")]
    if not lines:
        raise Text2RoomError(f"spec {path} has no scenes: write one prompt a line, or JSON lines with a \"prompt\"")
    suffix = path.suffix.lower()
    jsonl = suffix in (".jsonl", ".ndjson") or (suffix != ".txt" and lines[0][1].startswith("{"))
    base = config or default_config()
    if fast:
        base = fast_config(base)
    folder = path.absolute().parent
    scenes, errors = [], []
    for no, ln in lines:
        try:
            scenes.append(_parse_line(no, ln, jsonl, folder, base, backend))
        except Text2RoomError as err:
            errors.append((no, _first_line(err)))
    first_line_of = {}  # by the name's case-folded form: one folder on a case-insensitive file system
    for s in scenes:
        key = s.name.casefold()
        if key in first_line_of:
            errors.append((s.line, f"scene name '{s.name}' is also line {first_line_of[key]}'s: give one of "
                                   f"them another \"name\" (or another seed)"))
        else:
            first_line_of[key] = s.line
    if errors:
        errors.sort()
        no, msg = errors[0]
        more = len({n for n, _ in errors}) - 1
        raise Text2RoomError(f"{path}:{no}: {msg}" + (f" (and {more} more bad line{'s' * (more > 1)})" if more else ""))
    return scenes


# --- what a scene's folder holds --------------------------------------------------------------------------

def _checkpoint_run_id(path: Path) -> str | None:
    import numpy as np

    try:
        with np.load(path) as arrays:
            return json.loads(arrays["state"].tobytes().decode()).get("fingerprint")
    except Exception:  # noqa: BLE001 - damaged: treated as another run's
        return None


def _read_run_json(folder: Path) -> dict | None:
    try:
        data = json.loads((folder / "run.json").read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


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


# --- one scene: the same function here and in a Ray task -------------------------------------------------

def _first_line(err) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def describe_error(err: BaseException) -> str:
    """One line for a scene's failure: the message of a user error, else what the CLI would call it."""
    from .cli import _ENVIRONMENT_ERRNOS

    if getattr(err, "exit_code", None) is not None:
        return _first_line(err)
    if isinstance(err, OSError) and (err.filename or err.errno in _ENVIRONMENT_ERRNOS):
        return f"{err.strerror or err}" + (f": {err.filename}" if err.filename else "")
    return f"internal error: {type(err).__name__}: {_first_line(err)}"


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


def _run_info(folder: Path) -> dict:
    info = _read_run_json(folder) or {}
    faces = info.get("faces")
    return {"frames": info.get("frames"), "faces": faces.get("final") if isinstance(faces, dict) else None,
            "run_id": info.get("run_id")}


def flat_metrics(metrics: dict) -> dict:
    """The numbers of a ``metrics.json`` as flat ``a.b`` keys (skipped metrics and view settings left out)."""
    from .evaluate.run import _flatten

    out = {}
    for name, v in _flatten(metrics):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or name.startswith("views."):
            continue
        if name.endswith(_SKIP_METRICS):
            continue
        out[name] = v
    return out


def _read_metrics(folder: Path) -> dict | None:
    """The numbers of ``folder/metrics.json``, or None where there is none (or it cannot be read)."""
    try:
        data = json.loads((folder / "metrics.json").read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return flat_metrics(data) if isinstance(data, dict) else None


def _metrics(folder: Path, eval_views: int) -> dict:
    found = _read_metrics(folder)
    if found is not None:
        return found
    from .evaluate import evaluate_run

    return flat_metrics(evaluate_run(folder, n_views=eval_views))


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


# --- the tables -------------------------------------------------------------------------------------------

def _base_row(s: Scene, out: Path) -> dict:
    return {"name": s.name, "prompt": s.prompt, "seed": s.seed, "backend": s.backend, "status": "pending",
            "error": "", "attempts": 0, "frames": None, "faces": None, "wall_s": None, "run_id": s.run_id,
            "folder": str(out / s.name)}


def _skipped_row(s: Scene, out: Path, evaluate: bool) -> dict:
    folder = out / s.name
    info = _read_run_json(folder) or {}
    total = (info.get("timings_s") or {}).get("total")
    row = {**_base_row(s, out), "status": "skipped", **_run_info(folder),
           "wall_s": round(total, 2) if isinstance(total, (int, float)) else None}
    if evaluate:
        row["metrics"] = _read_metrics(folder) or {}  # it has a metrics.json, else it would not be skipped
    return row


def write_tables(out: Path, rows: list[dict], meta: dict) -> dict:
    """``batch.json`` (``meta`` and the rows) and ``batch.csv`` (one line per scene; with ``--eval`` a
    column per metric), each replaced atomically."""
    metric_names = []
    for r in rows:
        for k in r.get("metrics") or {}:
            if k not in metric_names:
                metric_names.append(k)
    paths = {"json": write_json({**meta, "counts": {k: sum(r["status"] == k for r in rows)
                                                     for k in ("done", "skipped", "failed", "pending")},
                                 "scenes": rows}, out / "batch.json")}
    with atomic_path(out / "batch.csv") as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(list(COLUMNS) + metric_names)
            for r in rows:
                m = r.get("metrics") or {}
                w.writerow([("" if r.get(c) is None else r.get(c)) for c in COLUMNS]
                           + [("" if m.get(k) is None else m[k]) for k in metric_names])
    paths["csv"] = out / "batch.csv"
    return paths


# --- the batch --------------------------------------------------------------------------------------------

def _check_options(ray: str, gpus_per_scene, cpus_per_scene, max_retries, eval_views) -> None:
    if not isinstance(ray, str) or not ray.strip():
        raise Text2RoomError("--ray must be auto, local or the address of a Ray cluster (HOST:PORT or ray://HOST:PORT)")
    if gpus_per_scene is not None and not (0 <= gpus_per_scene < float("inf")):
        raise Text2RoomError(f"--gpus-per-scene must be 0 or more, got {gpus_per_scene:g}")
    if not (0 < cpus_per_scene < float("inf")):
        raise Text2RoomError(f"--cpus-per-scene must be more than 0, got {cpus_per_scene:g}")
    if isinstance(max_retries, bool) or not isinstance(max_retries, int) or not 0 <= max_retries <= 100:
        raise Text2RoomError(f"--max-retries must be an integer in 0..100, got {max_retries}")
    if isinstance(eval_views, bool) or not isinstance(eval_views, int) or eval_views < 1:
        raise Text2RoomError(f"--eval-views must be at least 1, got {eval_views}")


def _gpus(scene: Scene, gpus_per_scene) -> float:
    if gpus_per_scene is not None:
        return float(gpus_per_scene)
    return 1.0 if scene.backend == "diffusers" else 0.0


def _import_ray(mode: str):
    """The ``ray`` module, or None where it is not installed and ``mode`` is auto."""
    try:
        import ray
    except ImportError:
        if mode == "auto":
            return None
        raise Text2RoomError(f"--ray {mode} needs Ray: pip install \"text2room[ray]\" (or --ray local)") from None
    return ray


def _connect(ray, mode: str, n_cpus: float, show_logs: bool) -> bool:
    """Connect to the cluster ``mode`` names (auto: RAY_ADDRESS, else a new local instance with the CPUs the
    batch can use); return whether this call started Ray (and so must stop it)."""
    if ray.is_initialized():
        return False
    address = os.environ.get("RAY_ADDRESS") if mode == "auto" else mode
    if address:
        _check_reachable(address)
    common = {"logging_level": logging.WARNING, "log_to_driver": show_logs}
    try:
        if address:
            ray.init(address=address, **common)
        else:
            ray.init(address="local", num_cpus=max(1, min(os.cpu_count() or 1, math.ceil(n_cpus))),
                     object_store_memory=256 * 1024**2, include_dashboard=False, **common)
    except Exception as err:  # noqa: BLE001 - ConnectionError, RuntimeError, ValueError: one line
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        raise Text2RoomError(f"cannot start or reach {where}: {_first_line(err)}") from None
    return True


def _check_reachable(address: str, timeout: float = 10.0) -> None:
    """Refuse at once a HOST:PORT nobody listens on (Ray itself would retry for minutes)."""
    host, _, port = address.split("://", 1)[-1].rpartition(":")
    if not host or not port.isdigit():
        return  # 'auto', a bare host name: left to Ray
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as err:
        raise Text2RoomError(f"cannot reach the Ray cluster at {address}: {err.strerror or err} (is `ray start "
                             f"--head` running there? RAY_ADDRESS and --ray name its HOST:6379)") from None


def _check_resources(ray, need_gpus: float, need_cpus: float) -> None:
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    most_gpus = max((n.get("Resources", {}).get("GPU", 0.0) for n in nodes), default=0.0)
    most_cpus = max((n.get("Resources", {}).get("CPU", 0.0) for n in nodes), default=0.0)
    if need_gpus > most_gpus:
        has = "has no GPUs" if most_gpus == 0 else f"has at most {most_gpus:g} GPUs on a node"
        raise Text2RoomError(f"each scene asks for {need_gpus:g} GPU{'s' * (need_gpus != 1)} but the Ray cluster {has}: "
                             f"--gpus-per-scene 0 runs the scenes without one (or --ray local)")
    if need_cpus > most_cpus:
        raise Text2RoomError(f"each scene asks for {need_cpus:g} CPUs but the largest node of the Ray cluster has "
                             f"{most_cpus:g}: lower --cpus-per-scene")


def run_batch(spec: str | Path, out: str | Path, *, ray: str = "auto", gpus_per_scene: float | None = None,
              cpus_per_scene: float = 1.0, max_retries: int = 2, evaluate: bool = False, eval_views: int = 60,
              config: Text2RoomConfig | None = None, fast: bool = False, backend: str = "synthetic",
              overwrite: bool = False, progress: bool = True, show_logs: bool = False) -> BatchResult:
    """Generate every scene of ``spec`` into ``out`` (see the module's docstring).

    ``ray``: ``local`` (one after another in this process), ``auto`` (Ray if it is installed: the cluster at
    ``RAY_ADDRESS``, else a new local instance; an already initialised Ray is used as it is) or a cluster
    address. ``gpus_per_scene``: GPUs each Ray task asks for (None: 1 on the diffusers backend, 0 on the
    synthetic one). ``max_retries``: how often Ray reruns a task whose worker died (a scene's own error is not
    retried). ``evaluate``: also run :func:`text2room.evaluate.evaluate_run` on each scene (``eval_views``
    views) and put its numbers in the tables. Raises :class:`Text2RoomError` before anything is written for a
    bad spec, option or output folder; a failing scene is a row with status ``failed``.
    """
    started = time.perf_counter()
    ray_mode = ray.strip() if isinstance(ray, str) else ray
    _check_options(ray_mode, gpus_per_scene, cpus_per_scene, max_retries, eval_views)
    if str(out) in ("", "."):
        raise Text2RoomError("the output folder is empty or '.': name a new folder, e.g. --out outputs/rooms")
    out = Path(out).absolute()
    scenes = read_spec(spec, config=config, fast=fast, backend=backend)
    plan(scenes, out, overwrite=overwrite, evaluate=evaluate)
    to_run = [s for s in scenes if s.action != "skip"]
    mode = "none"
    ray_mod, started_ray = None, False
    if to_run:
        mode = "local"
        if ray_mode != "local":
            ray_mod = _import_ray(ray_mode)
            if ray_mod is None:
                log.info("Ray is not installed (pip install \"text2room[ray]\"): running the %d scene%s one after "
                         "another here", len(to_run), "s" * (len(to_run) > 1))
            else:
                mode = "ray"
    try:
        if mode == "ray":
            started_ray = _connect(ray_mod, ray_mode, len(to_run) * cpus_per_scene, show_logs)
            _check_resources(ray_mod, max(_gpus(s, gpus_per_scene) for s in to_run), cpus_per_scene)
        # everything is checked: from here on the batch writes
        batch_dir = out / BATCH_DIR
        batch_dir.mkdir(parents=True, exist_ok=True)
        for s in to_run:
            (batch_dir / f"{s.name}.attempts").unlink(missing_ok=True)
        rows = {s.name: (_skipped_row(s, out, evaluate) if s.action == "skip" else _base_row(s, out)) for s in scenes}
        meta = {"spec": str(Path(spec).absolute()), "out": str(out), "mode": mode,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        order = [s.name for s in scenes]
        paths = write_tables(out, [rows[n] for n in order], meta)

        from tqdm import tqdm
        from tqdm.contrib.logging import logging_redirect_tqdm

        with logging_redirect_tqdm(), tqdm(total=len(scenes), unit="scene", desc="text2room batch",
                                           disable=not progress, dynamic_ncols=True) as bar:
            bar.update(len(scenes) - len(to_run))

            def finished(s: Scene, row: dict) -> None:
                rows[s.name].update(row)
                r = rows[s.name]
                if r["status"] == "failed":
                    log.info("scene %s failed: %s", s.name, r["error"])
                else:
                    log.info("scene %s %s in %.1f s: %s frames, %s faces", s.name, r["status"], r["wall_s"] or 0,
                             r["frames"], f"{r['faces']:,}" if isinstance(r["faces"], int) else r["faces"])
                write_tables(out, [rows[n] for n in order], meta)
                bar.update(1)
                bar.set_postfix(failed=sum(x["status"] == "failed" for x in rows.values()))

            if mode == "local":
                for s in to_run:
                    finished(s, run_scene(s, out, evaluate=evaluate, eval_views=eval_views, batch_dir=batch_dir,
                                          show_logs=show_logs))
            elif mode == "ray":
                _run_on_ray(ray_mod, to_run, out, batch_dir, finished, gpus_per_scene=gpus_per_scene,
                            cpus_per_scene=cpus_per_scene, max_retries=max_retries, evaluate=evaluate,
                            eval_views=eval_views, show_logs=show_logs)
        meta["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        meta["wall_s"] = round(time.perf_counter() - started, 2)
        final = [rows[n] for n in order]
        paths = write_tables(out, final, meta)
    finally:
        if started_ray:
            ray_mod.shutdown()
    return BatchResult(final, paths, mode, time.perf_counter() - started)


def _run_on_ray(ray, scenes: list[Scene], out: Path, batch_dir: Path, finished, *, gpus_per_scene, cpus_per_scene,
                max_retries, evaluate, eval_views, show_logs) -> None:
    """One task per scene; ``finished(scene, row)`` as each ends. A task's worker that dies (killed, out of
    memory, node lost) is rerun up to ``max_retries`` times, resuming from the scene's checkpoint; the
    scene's own errors come back as rows and are not retried."""
    task = ray.remote(_ray_task)
    refs = {}
    for s in scenes:
        opts = {"num_cpus": cpus_per_scene, "num_gpus": _gpus(s, gpus_per_scene), "max_retries": max_retries,
                "retry_exceptions": False, "name": f"text2room:{s.name}"}
        refs[task.options(**opts).remote(s, str(out), evaluate, eval_views, str(batch_dir), show_logs)] = s
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                s = refs[ref]
                try:
                    row = ray.get(ref)
                except ray.exceptions.RayError as err:
                    n = len(read_attempts(batch_dir, s.name))
                    row = {"status": "failed", "attempts": n,
                           "error": f"its worker died {n} time{'s' * (n != 1)} ({type(err).__name__}); the "
                                    f"checkpoint is kept: run the batch again to resume it"}
                finished(s, row)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
