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


def read_user_text(path, what: str, error: type[Text2RoomError] = Text2RoomError) -> str:
    """The UTF-8 text of a file the user named (``what``: e.g. "config file"), or ``error`` with one line that
    says why it cannot be read: not found, a folder, not UTF-8, or what the OS said."""
    from pathlib import Path

    path = Path(path)
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise error(f"{what} {path} is a folder, not a file") from None
    except UnicodeDecodeError:
        raise error(f"{what} {path} is not UTF-8 text") from None
    except OSError as err:
        raise error(f"{what} {path} cannot be read: {err.strerror or err}") from None


def error_line(err: BaseException) -> str:
    """An exception in one line: ``TypeName: first line of its message`` (just ``TypeName`` without one)."""
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}".strip().rstrip(":")
