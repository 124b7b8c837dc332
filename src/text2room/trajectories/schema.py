"""Trajectory entries: the fields of a trajectory file, their validation, loading and saving (the format is
described in :mod:`text2room.trajectories`)."""

from __future__ import annotations

import copy
import inspect
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import Text2RoomError, parse_json, read_user_text
from . import original
from .functions import OWN_FUNCTIONS, TRAJECTORY_FUNCTIONS, _is_number, function_parameters

DEFAULT_N_IMAGES = 10
MAX_N_IMAGES = 1000
"""The most frames of one entry (as the config's ``trajectory.n_images``)."""
MAX_ENTRIES = 1000
"""The most entries of a trajectory (as the config's ``trajectory.max_trajectories``)."""
MAX_FILE_BYTES = 4 << 20
"""The largest trajectory file read (a thousand entries take well under 1 MB)."""
MAX_ARG = 1e4
"""The largest magnitude of a number in ``fn_args`` and ``adaptive`` (metres or degrees)."""


class TrajectoryError(Text2RoomError):
    """A trajectory file, entry or preset is invalid. The message is one line naming the entry and field."""


@dataclass
class AdaptiveArg:
    """One adaptive argument: the pipeline may re-generate a pose with ``arg += delta``, clamped to
    ``[min, max]`` (None = unbounded)."""

    arg: str
    delta: float
    min: float | None = None
    max: float | None = None

    def step(self, value: float) -> float:
        """``value + delta`` clamped to ``[min, max]``."""
        v = value + self.delta
        if self.min is not None:
            v = max(v, self.min)
        if self.max is not None:
            v = min(v, self.max)
        return float(v)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"arg": self.arg, "delta": self.delta}
        if self.min is not None:
            d["min"] = self.min
        if self.max is not None:
            d["max"] = self.max
        return d


@dataclass
class TrajectoryEntry:
    """One trajectory of a trajectory file (see the module docstring for the fields)."""

    fn_name: str
    fn_args: dict[str, Any] = field(default_factory=dict)
    n_images: int = DEFAULT_N_IMAGES
    prompt: str | None = None
    negative_prompt: str | None = None
    surface_normal_threshold: float | None = None
    adaptive: list[AdaptiveArg] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "prompt": self.prompt,
            "negative_prompt": self.negative_prompt,
            "n_images": self.n_images,
            "surface_normal_threshold": self.surface_normal_threshold,
            "fn_name": self.fn_name,
            "fn_args": copy.deepcopy(self.fn_args),
            "adaptive": [a.to_dict() for a in self.adaptive],
        }

    def pose(self, i: int, n: int | None = None, **overrides) -> np.ndarray:
        """(4, 4) world-to-camera pose of frame ``i`` of ``n`` (default ``n_images``), with ``fn_args``
        updated by ``overrides``."""
        n = self.n_images if n is None else n
        return TRAJECTORY_FUNCTIONS[self.fn_name](i, n, **{**self.fn_args, **overrides})


_ENTRY_FIELDS = ("prompt", "negative_prompt", "n_images", "surface_normal_threshold", "fn_name", "fn_args",
                 "adaptive")


def _type_name(v: Any) -> str:
    return "null" if v is None else {dict: "object", list: "list", str: "string", bool: "boolean",
                                     int: "int", float: "number"}.get(type(v), type(v).__name__)


def _check_value(value: Any, annotation: Any) -> str | None:
    """None if ``value`` fits ``annotation`` (one of float, int, str, bool, dict, list), else the expected
    type's name."""
    if annotation is float:
        return None if _is_number(value) and math.isfinite(value) else "a number"
    if annotation is int:
        return None if isinstance(value, int) and not isinstance(value, bool) else "an int"
    if annotation is str:
        return None if isinstance(value, str) else "a string"
    if annotation is bool:
        return None if isinstance(value, bool) else "a boolean"
    if annotation is dict:
        return None if isinstance(value, dict) else "an object"
    if annotation is list:
        return None if isinstance(value, list) else "a list"
    return None


def _entry_error(where: str, index: int, fn_name: str | None, fld: str, message: str) -> TrajectoryError:
    who = f"entry {index}" + (f" ({fn_name})" if fn_name else "")
    return TrajectoryError(f"{where}{who}: field '{fld}': {message}")


def _parse_entry(raw: Any, index: int, where: str) -> TrajectoryEntry:
    if isinstance(raw, TrajectoryEntry):
        raw = raw.to_dict()
    if not isinstance(raw, dict):
        raise TrajectoryError(f"{where}entry {index}: must be an object, got {_type_name(raw)}")
    fn_name = raw.get("fn_name")
    name = fn_name if isinstance(fn_name, str) and fn_name in TRAJECTORY_FUNCTIONS else None

    def err(fld: str, message: str) -> TrajectoryError:
        return _entry_error(where, index, name, fld, message)

    unknown = [k for k in raw if k not in _ENTRY_FIELDS]
    if unknown:
        raise err(unknown[0], f"unknown field (known: {', '.join(_ENTRY_FIELDS)})")
    known = f"{', '.join(OWN_FUNCTIONS)}; the original Text2Room's as original.<name>"
    if "fn_name" not in raw:
        raise err("fn_name", f"missing (one of: {known})")
    if not isinstance(fn_name, str):
        raise err("fn_name", f"must be a string, got {_type_name(fn_name)}")
    if fn_name not in TRAJECTORY_FUNCTIONS:
        raise err("fn_name", f"unknown function '{fn_name}' (known: {known})")

    for key in ("prompt", "negative_prompt"):
        if raw.get(key) is not None and not isinstance(raw[key], str):
            raise err(key, f"must be a string or null, got {_type_name(raw[key])}")

    n_images = raw.get("n_images", DEFAULT_N_IMAGES)
    if n_images is None:
        n_images = DEFAULT_N_IMAGES
    if isinstance(n_images, bool) or not isinstance(n_images, int) or not 1 <= n_images <= MAX_N_IMAGES:
        raise err("n_images", f"must be a positive int, at most {MAX_N_IMAGES}, got {n_images!r}")

    snt = raw.get("surface_normal_threshold")
    if snt is not None and (not _is_number(snt) or not -1 <= snt <= 1):
        raise err("surface_normal_threshold", f"must be a number in -1..1 or null (-1 disables the filter), "
                                              f"got {snt!r}")

    fn_args = raw.get("fn_args", {})
    if fn_args is None:
        fn_args = {}
    if not isinstance(fn_args, dict):
        raise err("fn_args", f"must be an object, got {_type_name(fn_args)}")
    params = _parameters(fn_name)
    for key, value in fn_args.items():
        if key not in params:
            raise err(f"fn_args.{key}", f"{fn_name} takes no argument '{key}' (arguments: {', '.join(params)})")
        expected = _check_value(value, params[key].annotation)
        if expected:
            raise err(f"fn_args.{key}", f"must be {expected}, got {value!r}")
        if _is_number(value) and not abs(value) <= MAX_ARG:
            raise err(f"fn_args.{key}", f"must be in -{MAX_ARG:g}..{MAX_ARG:g} (metres or degrees), got {value!r}")
    missing = [k for k, p in params.items() if p.default is inspect.Parameter.empty and k not in fn_args]
    if missing:
        raise err(f"fn_args.{missing[0]}", f"missing required argument of {fn_name}")

    adaptive_raw = raw.get("adaptive", [])
    if adaptive_raw is None:
        adaptive_raw = []
    if not isinstance(adaptive_raw, list):
        raise err("adaptive", f"must be a list of {{arg, delta, min, max}}, got {_type_name(adaptive_raw)}")
    adaptive = []
    for k, item in enumerate(adaptive_raw):
        fld = f"adaptive[{k}]"
        if isinstance(item, AdaptiveArg):
            item = item.to_dict()
        if not isinstance(item, dict):
            raise err(fld, f"must be an object {{arg, delta, min, max}}, got {_type_name(item)}")
        bad = [key for key in item if key not in ("arg", "delta", "min", "max")]
        if bad:
            raise err(f"{fld}.{bad[0]}", "unknown key (known: arg, delta, min, max)")
        for key in ("arg", "delta"):
            if key not in item:
                raise err(f"{fld}.{key}", "missing")
        arg = item["arg"]
        if not isinstance(arg, str) or arg not in params:
            raise err(f"{fld}.arg", f"{fn_name} takes no argument {arg!r} (arguments: {', '.join(params)})")
        if params[arg].annotation is not float:
            raise err(f"{fld}.arg", f"argument '{arg}' of {fn_name} is not a number")
        for key in ("delta", "min", "max"):
            v = item.get(key)
            if (key == "delta" or v is not None) and (not _is_number(v) or not abs(v) <= MAX_ARG):
                raise err(f"{fld}.{key}", f"must be a number in -{MAX_ARG:g}..{MAX_ARG:g}, got {v!r}")
        lo, hi = item.get("min"), item.get("max")
        if lo is not None and hi is not None and lo > hi:
            raise err(fld, f"min {lo} is larger than max {hi}")
        adaptive.append(AdaptiveArg(arg, item["delta"], lo, hi))

    entry = TrajectoryEntry(fn_name=fn_name, fn_args=copy.deepcopy(fn_args), n_images=n_images,
                            prompt=raw.get("prompt"), negative_prompt=raw.get("negative_prompt"),
                            surface_normal_threshold=snt, adaptive=adaptive)
    try:  # the arguments' values (e.g. interpolate's pose objects) are checked by evaluating the function
        for i in {0, n_images - 1}:
            pose = entry.pose(i)
            if not np.isfinite(pose).all():
                raise ValueError("the pose is not finite")
    except original.FrameCountError as e:
        raise err("n_images", f"{fn_name}: {e}") from None
    except (ValueError, TypeError, KeyError) as e:
        raise err("fn_args", f"{fn_name} fails with these arguments: {e}") from None
    return entry


_PARAMS: dict[tuple, dict] = {}


def _parameters(fn_name: str) -> dict:
    """``function_parameters(fn_name)``, computed once per function (it inspects the signature)."""
    key = (fn_name, TRAJECTORY_FUNCTIONS[fn_name])
    if key not in _PARAMS:
        _PARAMS[key] = function_parameters(fn_name)
    return _PARAMS[key]


def load_trajectory(path_or_list: str | Path | list) -> list[TrajectoryEntry]:
    """Parse and validate a trajectory: a JSON file path, or an already loaded list of entry dicts (or
    :class:`TrajectoryEntry`). Raises :class:`TrajectoryError` with a one-line message."""
    where = ""
    data = path_or_list
    if isinstance(path_or_list, (str, Path)):
        path = Path(path_or_list)
        where = f"{path}: "
        text = read_user_text(path, "trajectory file", TrajectoryError, MAX_FILE_BYTES)
        data = parse_json(text, f"{path}: ", TrajectoryError)
    if not isinstance(data, list):
        raise TrajectoryError(f"{where}a trajectory must be a JSON list of entries, got {_type_name(data)}")
    if not data:
        raise TrajectoryError(f"{where}a trajectory needs at least one entry")
    if len(data) > MAX_ENTRIES:
        raise TrajectoryError(f"{where}a trajectory has at most {MAX_ENTRIES} entries, this one {len(data)}")
    try:
        dialect = original.detect_dialect(data, TRAJECTORY_FUNCTIONS, where)
    except ValueError as e:
        raise TrajectoryError(str(e)) from None
    if dialect == "original":
        return _load_original(data, where)
    return [_parse_entry(raw, k, where) for k, raw in enumerate(data)]


def _load_original(data: list, where: str) -> list[TrajectoryEntry]:
    """Entries of a file in the original Text2Room's dialect (:mod:`.original`): the start entry, then the
    file's entries (errors name the file's entry numbers)."""
    for k, raw in enumerate(data):
        name = raw.get("fn_name") if isinstance(raw, dict) else None
        if isinstance(name, str) and name not in original.ORIGINAL_FUNCTIONS:
            raise TrajectoryError(f"{where}entry {k}: field 'fn_name': unknown function '{name}' of the original "
                                  f"Text2Room's format (known: {', '.join(original.ORIGINAL_FUNCTIONS)})")
    entries = [_parse_entry(raw, k, where) for k, raw in enumerate(original.convert_entries(data))]
    return [_parse_entry(original.start_entry(data), 0, where)] + entries


def dumps_trajectory(entries: list[TrajectoryEntry]) -> str:
    """JSON text of a trajectory, one entry per line."""
    lines = [json.dumps(e.to_dict() if isinstance(e, TrajectoryEntry) else e) for e in entries]
    return "[\n" + ",\n".join("  " + line for line in lines) + "\n]\n"


def save_trajectory(entries: list[TrajectoryEntry], path: str | Path) -> None:
    """Write ``entries`` as a trajectory JSON file (lossless: :func:`load_trajectory` gives them back)."""
    entries = load_trajectory(list(entries))  # validate before writing
    Path(path).write_text(dumps_trajectory(entries))
