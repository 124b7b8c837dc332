"""A run's config in layers, each over the one before, as ``text2room generate``, ``text2room batch`` and
:func:`text2room.generate` build it (:func:`layered`):

1. the base: :func:`~text2room.config.default_config` (the one source of defaults) or a tree of your own;
2. a ``--config`` file (or its JSON object, e.g. a batch line's ``"config"``);
3. ``--fast`` (:func:`~text2room.config.fast_config`);
4. flags: single settings a command line flag or an API argument sets (``--seed``, ``--resolution``, ...);
5. ``--set SECTION.KEY=VALUE`` assignments, in order: the most explicit, last.

A flag or ``--set`` that changes what an earlier explicit layer (the file, a flag) set is logged
(``--seed replaces seed = 3 from --config with 4``); a bad layer raises one-line
:class:`~text2room.errors.ConfigError` naming its dotted key.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .sections import Text2RoomConfig
from .tree import default_config, fast_config, get_key, nested, parse_assignment, read_config_file, set_keys, update

log = logging.getLogger("text2room")


def layered(file: str | os.PathLike | dict | None = None, overrides: Iterable[str] = (), *,
            base: Text2RoomConfig | None = None, fast: bool = False,
            flags: Mapping[str, tuple[Any, str]] | None = None,
            relative_to: str | os.PathLike | None = None) -> Text2RoomConfig:
    """The config tree ``base`` (None: the defaults) < ``file`` < ``fast`` < ``flags`` < ``overrides``.

    ``file``: the path of a JSON settings file (``--config``), or such a (partial) object already parsed.
    ``fast``: the ``--fast`` settings over it. ``flags``: dotted key -> (value, who sets it, e.g. ``"--seed"``),
    applied in order (a key may name a whole section with a dict of some of its settings). ``overrides``:
    ``SECTION.KEY=VALUE`` texts (``--set``; VALUE is JSON when it parses, else text). ``relative_to``: a
    folder; the relative file paths in the file's settings and in ``overrides`` (``models.start_image``, a
    trajectory file) are made absolute against it, as a batch does for Ray workers that run elsewhere (the
    path of ``file`` itself is read as given). Raises one-line :class:`~text2room.errors.ConfigError`
    (``--set: ...`` for an override)."""
    cfg = default_config() if base is None else base
    user: dict = {}
    if file is not None:
        user = file if isinstance(file, dict) else read_config_file(Path(file))
        if relative_to is not None:
            user = absolute_paths(user, Path(relative_to))
        cfg = update(cfg, user)
    flags = dict(flags or {})
    from_file, filed = set(set_keys(user)), cfg
    if fast:
        faster = fast_config(cfg)
        for key in sorted(from_file):
            if key not in flags and get_key(faster, key) != get_key(cfg, key):
                log.info("--fast replaces %s = %r from --config with %r", key, get_key(cfg, key), get_key(faster, key))
        cfg = faster
    for key, (value, flag) in flags.items():
        if key in from_file and get_key(filed, key) != value:
            log.info("%s replaces %s = %r from --config with %r", flag, key, get_key(filed, key), value)
        cfg = update(cfg, nested(key, value))
    return apply_overrides(cfg, overrides, relative_to=relative_to, explicit=from_file | set(flags))


def load_config(path: str | os.PathLike, base: Text2RoomConfig | None = None) -> Text2RoomConfig:
    """The config of a JSON settings file (e.g. a run's ``config.json``) over ``base`` (None: the defaults)."""
    return layered(path, base=base)


def apply_overrides(cfg: Text2RoomConfig, overrides: Iterable[str], *, relative_to: str | os.PathLike | None = None,
                    explicit: Iterable[str] = ()) -> Text2RoomConfig:
    """``cfg`` with the ``--set SECTION.KEY=VALUE`` items applied in order (``relative_to``: as in
    :func:`layered`); a one-line ConfigError ``--set: ...`` naming the dotted key for an unknown key or a bad
    value. A key in ``explicit`` (set by ``--config`` or a flag) whose value this changes is logged."""
    before = cfg
    keys: set[str] = set()
    for item in overrides:
        try:
            key, value = parse_assignment(item)
            changes = nested(key, value)
            if relative_to is not None:
                changes = absolute_paths(changes, Path(relative_to))
            cfg = update(cfg, changes)
        except ConfigError as err:
            raise ConfigError("--set" + str(err).removeprefix("config")) from None
        keys.update(set_keys(changes))
    for key in sorted(keys & set(explicit)):
        if get_key(before, key) != get_key(cfg, key):
            log.info("--set replaces %s = %r with %r", key, get_key(before, key), get_key(cfg, key))
    return cfg


def absolute_paths(overrides: dict, folder: Path) -> dict:
    """A copy of a (partial) settings dict whose relative file paths (``models.start_image``, a trajectory
    file in ``trajectory.trajectory``) are made absolute against ``folder``; anything but a dict is returned
    as it is (:func:`~text2room.config.update` refuses it)."""
    out = json.loads(json.dumps(overrides)) if isinstance(overrides, dict) else overrides
    if not isinstance(out, dict):
        return out
    models = out.get("models")
    if isinstance(models, dict) and isinstance(models.get("start_image"), str) and models["start_image"]:
        models["start_image"] = str(absolute_path(models["start_image"], folder))
    trajectory = out.get("trajectory")
    if isinstance(trajectory, dict) and isinstance(trajectory.get("trajectory"), str):
        trajectory["trajectory"] = trajectory_path(trajectory["trajectory"], folder)
    return out


def absolute_path(path: str | os.PathLike, folder: Path) -> Path:
    """``path`` (``~`` expanded) if it is absolute, else ``folder / path`` made absolute."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else (folder / p).absolute()


def trajectory_path(spec: str, folder: Path) -> str:
    """A trajectory file's path made absolute against ``folder``; a preset name or 'auto' as it is."""
    from ..trajectories import list_presets

    if spec == "auto" or spec in list_presets():
        return spec
    return str(absolute_path(spec, folder))
