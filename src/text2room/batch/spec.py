"""The spec of a batch: one scene a line, parsed, resolved and checked as a whole before anything starts.

See :mod:`text2room.batch` for the format.
"""

from __future__ import annotations

import hashlib
import json
import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

from ..api import resolve_run
from ..config import Text2RoomConfig, layered, update
from ..config.layers import absolute_path, trajectory_path
from ..errors import Text2RoomError, first_line, parse_json, read_user_text
from ..run.checkpoint import run_fingerprint

FIELDS = ("prompt", "seed", "trajectory", "config", "backend", "name")
"""The fields of a JSON spec line."""
BACKENDS = ("synthetic", "diffusers")
TABLES = ("batch.csv", "batch.json")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")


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


def _type_name(value) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false", type(None): "null"}.get(
        type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__)


def _parse_line(no: int, text: str, jsonl: bool, folder: Path, base: Text2RoomConfig,
                backend: str | None) -> Scene:
    if not jsonl:
        fields = {"prompt": text}
    else:
        fields = parse_json(text, lines=False)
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
    if "config" in fields:  # the line's config over the batch's; relative paths in it are the spec folder's
        c = fields["config"]
        if not isinstance(c, (str, dict)):
            raise Text2RoomError(f"\"config\" must be an object of settings or the path of a JSON file, got "
                                 f"{_type_name(c)}")
        cfg = layered(absolute_path(c, folder) if isinstance(c, str) else c, base=base, relative_to=folder)
    if "seed" in fields:
        seed = fields["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= 2**32 - 1:
            raise Text2RoomError(f"\"seed\" must be an integer in 0..{2**32 - 1}, got {json.dumps(seed)}")
        cfg = update(cfg, {"seed": seed})
    backend = fields.get("backend", cfg.backend if backend is None else backend)
    if backend not in BACKENDS:
        raise Text2RoomError(f"\"backend\" must be one of {', '.join(BACKENDS)}, got {json.dumps(backend)}")
    trajectory = fields.get("trajectory")
    if isinstance(trajectory, str):
        trajectory = trajectory_path(trajectory, folder)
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
              backend: str | None = None) -> list[Scene]:
    """Parse and resolve every line of ``spec``; raise one :class:`Text2RoomError` naming the first bad line
    (``SPEC:LINE: ...``) and how many others are bad. ``config``: the settings under every line (a line's own
    ``config`` goes over them); ``fast``: the ``--fast`` settings over ``config``; ``backend``: for lines
    that name none (None: the config's, ``backend`` of ``config`` or of the line's own config)."""
    path = Path(spec)
    text = read_user_text(path, "spec file")
    if backend is not None and backend not in BACKENDS:
        raise Text2RoomError(f"unknown backend '{backend}' (choose {' or '.join(BACKENDS)})")
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = [(i + 1, ln.strip()) for i, ln in enumerate(text.replace("\r\n", "\n").split("\n"))]
    lines = [(no, ln) for no, ln in lines if ln and not ln.startswith("#")]
    if not lines:
        raise Text2RoomError(f"spec {path} has no scenes: write one prompt a line, or JSON lines with a \"prompt\"")
    suffix = path.suffix.lower()
    jsonl = suffix in (".jsonl", ".ndjson") or (suffix != ".txt" and lines[0][1].startswith("{"))
    base = layered(base=config, fast=fast)
    folder = path.absolute().parent
    scenes, errors = [], []
    for no, ln in lines:
        try:
            scenes.append(_parse_line(no, ln, jsonl, folder, base, backend))
        except Text2RoomError as err:
            errors.append((no, first_line(err)))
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

