"""Small registries: plain dicts from a name (a config value) to what it stands for.

``method.depth.alignment.ALIGNMENT_METHODS``, ``method.fusion.FUSION_METHODS``, ``method.structure.PLANE_SOURCES``
and ``run.backends.BACKENDS`` are such dicts, each with a ``register_*`` function; the config accepts the names
registered when it is checked (through :mod:`text2room.registries`, by name: the one import that
points up a floor).
"""

from __future__ import annotations

from .errors import ConfigError


def register(registry: dict, name: str, entry, what: str) -> None:
    """Put ``entry`` into ``registry`` under ``name`` (a name registered again is replaced)."""
    if not isinstance(name, str) or not name or name != name.strip():
        raise ConfigError(f"a {what} name must be a non-empty string without surrounding spaces, got {name!r}")
    registry[name] = entry


def lookup(registry: dict, name: str, what: str):
    """``registry[name]``, or a one-line ConfigError: ``unknown <what> 'x' (choose a, b or c)``."""
    try:
        return registry[name]
    except (KeyError, TypeError):
        *rest, last = list(registry) or ["nothing"]
        choices = f"{', '.join(rest)} or {last}" if rest else last
        raise ConfigError(f"unknown {what} '{name}' (choose {choices})") from None
