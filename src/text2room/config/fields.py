"""Config fields with their valid ranges (:func:`setting`), and the check of a whole tree against them
(:func:`check_config`): a bad value is one line naming its dotted key, its value and the range."""

from __future__ import annotations

import dataclasses
import importlib
import math
import types
import typing
from collections.abc import Callable
from dataclasses import field
from typing import Literal, TypeVar

from ..errors import ConfigError

if typing.TYPE_CHECKING:
    from _typeshed import DataclassInstance

_T = TypeVar("_T")


REGISTRIES_MODULE = "text2room.registries"
"""The module whose ``REGISTRIES`` maps a registry's name to the registry (:mod:`text2room.registries`)."""


def registered(name: str, *extra: str):
    """Choices that a plug-in registry holds: the keys of ``REGISTRIES[name]`` of :data:`REGISTRIES_MODULE` (and
    ``extra``), read when a value is checked, so that names registered later are valid too. (The module is
    imported by name then: the config's one arrow up a floor.)"""
    def names() -> tuple:
        return (*importlib.import_module(REGISTRIES_MODULE).REGISTRIES[name], *extra)

    return names


def setting(default: _T, lo=None, hi=None, *, choices=None, odd: bool = False) -> _T:
    """A config field with its valid range: numbers in ``lo..hi`` (inclusive; ``odd``: odd integers only),
    strings in ``choices`` (a tuple, or a function that returns them, e.g. :func:`registered`; None: the
    values of the field's ``Literal[...]`` type, if it has one). :func:`check_config` enforces it; ``None``
    is valid only if it is the default."""
    return field(default=default, metadata={"range": (lo, hi), "choices": choices, "odd": odd})


def check_config(cfg: DataclassInstance) -> None:
    """Check every setting of the tree (a :class:`~text2room.config.Text2RoomConfig`, or any section) against
    its type and declared range (:func:`setting`), then each section's ``check_settings()`` if it has one (checks
    across its settings), before any work starts; raise
    :class:`~text2room.errors.ConfigError` with one line naming the first bad one::

        config: postprocess.poisson_depth = 40, must be an integer in 5..12
    """
    _check_tree(cfg, "")


def _check_tree(cfg, path: str) -> None:
    hints = typing.get_type_hints(type(cfg))
    for f in dataclasses.fields(cfg):
        value, where = getattr(cfg, f.name), f"{path}{f.name}"
        if dataclasses.is_dataclass(hints[f.name]):
            if not dataclasses.is_dataclass(value):
                raise ConfigError(f"config: {where} must be an object, got {value!r}")
            _check_tree(value, where + ".")
        else:
            check_value(where, value, hints[f.name], f)
    if callable(getattr(cfg, "check_settings", None)):  # a section's checks across its settings
        cfg.check_settings()


def _members(hint) -> tuple:
    """The members of a type hint: the types of a union (``int | None``), else the hint itself."""
    union = isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union
    return typing.get_args(hint) if union else (hint,)


def _allowed(hint) -> tuple[set, bool]:
    """The base types a type hint allows (a ``Literal``'s: the types of its values), and whether it allows None."""
    args = _members(hint)
    base = set()
    for a in args:
        if typing.get_origin(a) is Literal:
            base |= {type(v) for v in typing.get_args(a)}
        elif a is not type(None):
            base.add(typing.get_origin(a) or a)
    return base, type(None) in args


def choices_of(hint, f: dataclasses.Field) -> tuple | None:
    """The values a field allows by name, if it is a choice: its ``setting(choices=...)`` (a function's
    result: the names registered now), else the values of its ``Literal[...]`` type; None if neither."""
    choices: tuple | Callable[[], tuple] | None = f.metadata.get("choices") if f.metadata else None
    if callable(choices):
        return tuple(choices())
    if choices is not None:
        return tuple(choices)
    literal = [v for a in _members(hint) if typing.get_origin(a) is Literal for v in typing.get_args(a)]
    return tuple(literal) or None


def _describe(hint, f) -> str:
    lo, hi = f.metadata.get("range", (None, None)) if f.metadata else (None, None)
    choices = choices_of(hint, f)
    base, nullable = _allowed(hint)
    if choices:
        text = "one of " + ", ".join(map(str, choices))
    elif int in base and float not in base:
        text = (("an odd integer" if f.metadata.get("odd") else "an integer")
                + (f" in {lo}..{hi}" if lo is not None else ""))
    elif float in base:
        text = "a number" + (f" in {lo:g}..{hi:g}" if lo is not None else "")
    elif base == {bool}:
        text = "true or false"
    elif base == {str, list}:
        text = "a preset name, a file path or a list of trajectory entries"
    else:
        text = " or ".join(sorted(t.__name__ for t in base))
    return text + (" or null" if nullable else "")


def check_value(where: str, value, hint, f: dataclasses.Field) -> None:
    """Raise ConfigError unless ``value`` fits the field ``f`` (type hint ``hint``) at dotted key ``where``."""
    base, nullable = _allowed(hint)
    bad = ConfigError(f"config: {where} = {value!r}, must be {_describe(hint, f)}")
    if value is None:
        if nullable:
            return
        raise bad
    if isinstance(value, bool):
        if bool not in base:
            raise bad
        return
    if isinstance(value, (int, float)) and (int in base or float in base):
        if float not in base and not isinstance(value, int):
            raise bad
        if not math.isfinite(value):
            raise bad
        lo, hi = f.metadata.get("range", (None, None)) if f.metadata else (None, None)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise bad
        if f.metadata.get("odd") and value % 2 != 1:
            raise bad
        return
    if not isinstance(value, tuple(base)):
        raise bad
    choices = choices_of(hint, f)
    if choices and value not in choices:
        raise bad

