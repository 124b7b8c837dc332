"""The rows of a batch — what each scene's ``run.json`` and ``metrics.json`` say — and its two tables,
``OUT/batch.csv`` and ``OUT/batch.json``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from ..exports.formats import atomic_path, write_json
from .spec import Scene

COLUMNS = ("name", "prompt", "seed", "backend", "status", "error", "attempts", "frames", "faces", "wall_s",
           "run_id")
_SKIP_METRICS = ("n_points", "n_vertices", "n_faces", ".n", ".width", ".height", ".seed", "n_views")


def _read_run_json(folder: Path) -> dict | None:
    try:
        data = json.loads((folder / "run.json").read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _run_info(folder: Path) -> dict:
    info = _read_run_json(folder) or {}
    faces = info.get("faces")
    return {"frames": info.get("frames"), "faces": faces.get("final") if isinstance(faces, dict) else None,
            "run_id": info.get("run_id")}


def flat_metrics(metrics: dict) -> dict:
    """The numbers of a ``metrics.json`` as flat ``a.b`` keys (skipped metrics and view settings left out)."""
    from ..evaluate.run import _flatten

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
    from ..evaluate import evaluate_run

    return flat_metrics(evaluate_run(folder, n_views=eval_views))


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
