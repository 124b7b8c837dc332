"""Making and editing a config tree: the defaults, ``--fast``, partial overrides (``--config`` files, ``--set``
assignments) checked as they are applied, and dotted keys."""

from __future__ import annotations

import dataclasses
import json
import typing
from pathlib import Path
from typing import Any, TypeVar

from ..errors import ConfigError, parse_json, read_user_text
from .fields import _allowed, check_value
from .sections import Text2RoomConfig

if typing.TYPE_CHECKING:
    from _typeshed import DataclassInstance

_Section = TypeVar("_Section", bound="DataclassInstance")


def default_config() -> Text2RoomConfig:
    return Text2RoomConfig()


def fast_config(cfg: Text2RoomConfig | None = None) -> Text2RoomConfig:
    """`--fast`: fewer and smaller frames, for a quick try."""
    cfg = cfg or default_config()
    return dataclasses.replace(
        cfg,
        camera=dataclasses.replace(cfg.camera, width=128, height=128),
        trajectory=dataclasses.replace(cfg.trajectory, n_images=cfg.trajectory.n_images or 4),
        completion=dataclasses.replace(cfg.completion, samples_per_cell=6, max_poses=20, score_resolution=64,
                                       min_unobserved_pixels=20),
        postprocess=dataclasses.replace(cfg.postprocess, poisson_depth=7, poisson_voxel_cells=1.0),
        output=dataclasses.replace(cfg.output, transforms_views=8, glb_faces=min(cfg.output.glb_faces, 20_000),
                                   texture_size=min(cfg.output.texture_size, 512)),
    )


def to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def update(cfg: _Section, overrides: dict[str, Any], _path: str = "") -> _Section:
    """Return ``cfg`` with a (nested, partial) dict of overrides applied. Unknown keys, wrong types and values
    out of range raise :class:`~text2room.errors.ConfigError` naming the dotted key."""
    if not isinstance(overrides, dict):
        raise ConfigError(f"config{' ' + _path if _path else ''}: expected an object, got {type(overrides).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    hints = typing.get_type_hints(type(cfg))
    changes = {}
    for key, value in overrides.items():
        where = f"{_path}.{key}" if _path else key
        if key not in fields:
            raise ConfigError(f"config: unknown setting '{where}' (known: {', '.join(sorted(fields))})")
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current):
            changes[key] = update(typing.cast("DataclassInstance", current), value, where)  # (an instance)
            continue
        base, _ = _allowed(hints[key])
        if float in base and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)  # JSON writes 1.0 as 1
        check_value(where, value, hints[key], fields[key])
        changes[key] = value
    return dataclasses.replace(cfg, **changes)


def set_keys(overrides: dict, _path: str = "") -> list[str]:
    """The dotted keys a (nested, partial) override dict sets, e.g. ``['camera.width']``."""
    keys = []
    for key, value in overrides.items():
        where = f"{_path}.{key}" if _path else key
        keys += set_keys(value, where) if isinstance(value, dict) else [where]
    return keys


def get_key(cfg, dotted: str):
    """The value at a dotted key, e.g. ``get_key(cfg, 'camera.width')``."""
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg


def nested(dotted: str, value) -> dict:
    """A dotted key as an override dict for :func:`update`: ``nested('camera.width', 256)`` is
    ``{'camera': {'width': 256}}``."""
    for part in reversed(dotted.split(".")):
        value = {part: value}
    return value


def parse_assignment(text: str) -> tuple[str, Any]:
    """``'fusion.method=mesh'`` -> ``('fusion.method', 'mesh')`` (``--set``). The value is read as JSON when it
    parses (numbers, true/false, null, "quoted strings", lists, objects), else it is the raw string."""
    key, eq, raw = text.partition("=")
    key = key.strip()
    if not eq or not all(part.isidentifier() for part in key.split(".")):
        raise ConfigError(f"config: expected SECTION.KEY=VALUE (e.g. fusion.method=mesh), got {text!r}")
    try:
        return key, json.loads(raw)
    except json.JSONDecodeError:
        return key, raw


def read_config_file(path: str | Path) -> dict:
    """The JSON object of a ``--config`` file (a one-line ConfigError if it cannot be read)."""
    path = Path(path)
    text = read_user_text(path, "config file", ConfigError)
    data = parse_json(text, f"config file {path} is ", ConfigError)
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a JSON object, got {type(data).__name__}")
    return data
