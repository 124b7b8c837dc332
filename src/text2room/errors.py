"""The errors text2room raises on purpose, and what the CLI and a batch make of any exception. Anything else
that escapes is a bug.

Every one derives from :class:`Text2RoomError`, whose message is one actionable line and whose ``exit_code``
the CLI exits with after printing it:

- :class:`Text2RoomError` (2): a user error (a bad prompt, setting, path or file).
- :class:`ArgumentError` (2): an argument of an API function of the wrong type, named in the message.
- :class:`ConfigError` (2): a setting out of its range or of the wrong type, named by its dotted key, or a
  name that no registry holds (an unknown backend, alignment or fusion method).
- ``trajectories.TrajectoryError`` (2): a trajectory file, entry or preset that is invalid.
- ``models.StartImageError`` (2): a start image that cannot be read.
- ``models.DeviceNotAvailableError`` (2): a compute device this machine does not have.
- ``models.ModelNotAvailableError`` (3): a model whose weights cannot be loaded.
- ``evaluate.MetricUnavailable`` (3): a metric's model or package is missing (``text2room eval`` records
  the metric as skipped).
- :class:`PortContractError` (4): a model adapter (yours or ours) broke the :mod:`text2room.models.ports` contract,
  e.g. returned the wrong shape.

They derive from ``ValueError`` so that code catching the built-in keeps working (the model and metric errors
from ``RuntimeError`` too, as they did before); the CLI, though, treats only these (and errors that carry an
``exit_code``) as expected: any other exception exits 1 as a bug.

:func:`exit_code_of` and :func:`one_line` map any exception to the CLI's exit code and its one-line message
(a batch writes the same line in a failed scene's row). The exit codes:

- 2: bad input, and a machine that refuses (an ``OSError`` naming a path, or a full disk, no permission:
  :data:`ENVIRONMENT_ERRNOS`);
- 3: a model (or a metric's model) that cannot be loaded;
- 4: a model adapter that breaks the port contract;
- 5: a batch that ran but where one or more scenes failed (``batch.SCENES_FAILED``);
- 130: interrupted (Ctrl-C; :data:`INTERRUPTED`);
- 1: anything else, a bug (:data:`BUG`).
"""

from __future__ import annotations

import errno


class Text2RoomError(ValueError):
    """A user error: bad prompt, settings, paths. Its message is one actionable line."""

    exit_code = 2


class ConfigError(Text2RoomError):
    """A setting of the config tree that is of the wrong type or out of its range."""


class PortContractError(Text2RoomError):
    """An ``Inpainter`` or ``DepthEstimator`` returned something the port contract does not allow."""

    exit_code = 4


MAX_USER_FILE_BYTES = 64 << 20
"""The largest file the user names (config, trajectory, spec) that is read: bigger is not a settings file."""


def read_user_text(path, what: str, error: type[Text2RoomError] = Text2RoomError,
                   max_bytes: int = MAX_USER_FILE_BYTES) -> str:
    """The UTF-8 text of a file the user named (``what``: e.g. "config file"), or ``error`` with one line that
    says why it cannot be read: not found, a folder, not a regular file (a FIFO, a device), over ``max_bytes``,
    not UTF-8, or what the OS said."""
    import os
    import stat
    from pathlib import Path

    path = Path(path)
    try:
        st = os.stat(path)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{what} {path} is not a regular file (a device, FIFO or socket)")
        if st.st_size > max_bytes:
            raise error(f"{what} {path} is {st.st_size / 1e6:.1f} MB, more than a {what} can be "
                        f"(at most {max_bytes / 1e6:.0f} MB)")
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
        if len(data) > max_bytes:  # (it grew while being read)
            raise error(f"{what} {path} is more than {max_bytes / 1e6:.0f} MB")
        return data.decode("utf-8")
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


def parse_json(text: str, where: str = "", error: type[Text2RoomError] = Text2RoomError, *, lines: bool = True):
    """``json.loads(text)``, or ``error`` with one line ``{where}not valid JSON: {what} at line L, column C``
    (``lines`` False: ``at column C``, for a text of one line)."""
    import json

    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        at = f"line {err.lineno}, column {err.colno}" if lines else f"column {err.colno}"
        raise error(f"{where}not valid JSON: {err.msg} at {at}") from None


class ArgumentError(Text2RoomError, TypeError):
    """An argument of a Python API function (e.g. :func:`text2room.generate`) of the wrong type; the message
    names the argument. A ``TypeError`` too, as Python's own argument errors are."""


BUG = 1
"""The exit code of an exception that was not raised on purpose."""
INTERRUPTED = 130
"""The exit code after Ctrl-C (``KeyboardInterrupt``), as a shell's 128 + SIGINT."""
ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EACCES, errno.EPERM, errno.EROFS, errno.EDQUOT, errno.ENOENT})
"""``OSError`` numbers that mean the machine said no (a full disk, no permission, a missing path): exit 2."""


def _refused_by_machine(err: BaseException) -> bool:
    return isinstance(err, OSError) and bool(err.filename or err.errno in ENVIRONMENT_ERRNOS)


def exit_code_of(err: BaseException) -> int:
    """The exit code for ``err``: its ``exit_code`` if it carries one (the errors above), 2 for an ``OSError``
    the machine raised (a missing path, a full disk, no permission), :data:`INTERRUPTED` for Ctrl-C, else
    :data:`BUG`."""
    code = getattr(err, "exit_code", None)
    if code is not None:
        return code
    if _refused_by_machine(err):
        return 2
    if isinstance(err, KeyboardInterrupt):
        return INTERRUPTED
    return BUG


def is_bug(err: BaseException) -> bool:
    """Whether ``err`` was not raised on purpose (nor by the machine): the CLI shows a hint (and, with
    ``--verbose``, the traceback)."""
    return getattr(err, "exit_code", None) is None and not _refused_by_machine(err) and not isinstance(
        err, KeyboardInterrupt)


def first_line(err: BaseException | str) -> str:
    """The first line of ``err``'s message (its type's name if it has none)."""
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def one_line(err: BaseException) -> str:
    """``err`` as one line for a user: an expected error's first line; for an ``OSError`` the machine raised,
    what the OS said and the path (``No space left on device: out/mesh.ply``); for Ctrl-C ``interrupted``;
    for a bug ``internal error: TypeName: first line``."""
    if getattr(err, "exit_code", None) is not None:
        return first_line(err)
    if _refused_by_machine(err):
        assert isinstance(err, OSError)
        return first_line(f"{err.strerror or err}" + (f": {err.filename}" if err.filename else ""))
    if isinstance(err, KeyboardInterrupt):
        return "interrupted"
    return f"internal error: {type(err).__name__}: {first_line(err)}"
