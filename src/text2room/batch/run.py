"""The batch: every scene of a spec one after another in this process, or as Ray tasks on a cluster."""

from __future__ import annotations

import logging
import math
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import Text2RoomConfig
from ..errors import Text2RoomError, first_line
from .scene import BATCH_DIR, _ray_task, plan, read_attempts, run_scene
from .spec import Scene, read_spec
from .tables import _base_row, _skipped_row, write_tables

log = logging.getLogger("text2room")

SCENES_FAILED = 5
"""Exit code of ``text2room batch`` when the batch ran but one or more scenes failed."""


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
        raise Text2RoomError(f"cannot start or reach {where}: {first_line(err)}") from None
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
        raise Text2RoomError(f"each scene asks for {need_gpus:g} GPU{'s' * (need_gpus != 1)} but the Ray cluster "
                             f"{has}: --gpus-per-scene 0 runs the scenes without one (or --ray local)")
    if need_cpus > most_cpus:
        raise Text2RoomError(f"each scene asks for {need_cpus:g} CPUs but the largest node of the Ray cluster has "
                             f"{most_cpus:g}: lower --cpus-per-scene")


def run_batch(spec: str | Path, out: str | Path, *, ray: str = "auto", gpus_per_scene: float | None = None,
              cpus_per_scene: float = 1.0, max_retries: int = 2, evaluate: bool = False, eval_views: int = 60,
              config: Text2RoomConfig | None = None, fast: bool = False, backend: str | None = None,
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
        meta: dict[str, Any] = {"spec": str(Path(spec).absolute()), "out": str(out), "mode": mode,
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
            assert ray_mod is not None  # (started_ray: _connect started it)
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
