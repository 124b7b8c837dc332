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

Modules: :mod:`.spec` (the spec file), :mod:`.scene` (a scene's folder, one scene run), :mod:`.tables` (the
rows, ``batch.csv`` and ``batch.json``) and :mod:`.run` (the batch, here or on Ray); every name is importable
from here.
"""

from ..config import absolute_paths
from .run import SCENES_FAILED, BatchResult, run_batch
from .scene import BATCH_DIR, describe_error, plan, read_attempts, record_attempt, run_scene, scene_state
from .spec import BACKENDS, FIELDS, TABLES, Scene, default_name, read_spec
from .tables import COLUMNS, flat_metrics, write_tables

__all__ = [
    "BACKENDS", "BATCH_DIR", "COLUMNS", "FIELDS", "SCENES_FAILED", "TABLES", "BatchResult", "Scene", "absolute_paths",
    "default_name", "describe_error", "flat_metrics", "plan", "read_attempts", "read_spec", "record_attempt",
    "run_batch", "run_scene", "scene_state", "write_tables",
]
