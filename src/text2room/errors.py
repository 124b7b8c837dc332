"""The errors text2room raises on purpose. Anything else that escapes is a bug.

- :class:`Text2RoomError`: a user error (a bad prompt, setting, path or file). Its message is one actionable
  line; the CLI prints it and exits with ``exit_code`` (2).
- :class:`ConfigError`: a setting out of its range or of the wrong type, named by its dotted key.
- :class:`PortContractError`: a model adapter (yours or ours) broke the :mod:`text2room.ports` contract,
  e.g. returned the wrong shape; exit code 4.

They derive from ``ValueError`` so that code catching the built-in keeps working; the CLI, though, treats
only these (and errors that carry an ``exit_code``) as expected: any other exception exits 1 as a bug.
"""

from __future__ import annotations


class Text2RoomError(ValueError):
    """A user error: bad prompt, settings, paths. Its message is one actionable line."""

    exit_code = 2


class ConfigError(Text2RoomError):
    """A setting of the config tree that is of the wrong type or out of its range."""


class PortContractError(Text2RoomError):
    """An ``Inpainter`` or ``DepthEstimator`` returned something the port contract does not allow."""

    exit_code = 4
