"""text2room.errors: every exception -> the CLI's exit code and one line; the CLI and batch say the same; batch
does not import the CLI."""

import errno
import subprocess
import sys

import pytest

from text2room.batch import describe_error
from text2room.cli import main
from text2room.errors import (
    BUG,
    INTERRUPTED,
    ArgumentError,
    ConfigError,
    PortContractError,
    Text2RoomError,
    exit_code_of,
    first_line,
    is_bug,
    one_line,
)
from text2room.evaluate import MetricUnavailable
from text2room.models import DeviceNotAvailableError, ModelNotAvailableError, StartImageError
from text2room.trajectories import TrajectoryError

MESSAGE = "the first line, what to do\nmore detail that the user need not see"


@pytest.mark.parametrize("cls,code", [
    (Text2RoomError, 2), (ConfigError, 2), (ArgumentError, 2), (TrajectoryError, 2), (StartImageError, 2),
    (DeviceNotAvailableError, 2), (lambda m: ModelNotAvailableError("org/model", message=m), 3),
    (MetricUnavailable, 3), (PortContractError, 4),
])
def test_each_error_class_has_its_exit_code_and_a_one_line_message(cls, code):
    err = cls(MESSAGE)
    assert exit_code_of(err) == code and not is_bug(err)
    line = one_line(err)  # (the model and metric errors fold their message into one line themselves)
    assert line.startswith("the first line, what to do") and "\n" not in line


def test_an_error_of_the_machine_is_exit_2_with_what_the_os_said_and_the_path():
    full = OSError(errno.ENOSPC, "No space left on device")
    assert exit_code_of(full) == 2 and not is_bug(full)
    assert one_line(full) == "No space left on device"
    missing = FileNotFoundError(errno.ENOENT, "No such file or directory", "/runs/a/mesh.ply")
    assert exit_code_of(missing) == 2 and one_line(missing) == "No such file or directory: /runs/a/mesh.ply"
    denied = PermissionError(errno.EACCES, "Permission denied", "out")
    assert exit_code_of(denied) == 2 and one_line(denied) == "Permission denied: out"


@pytest.mark.parametrize("err", [ValueError("boom\nat line 3"), KeyError("k"), OSError(errno.EIO, "I/O error"),
                                 ZeroDivisionError()])
def test_anything_else_is_a_bug_exit_1_named_by_its_type(err):
    assert exit_code_of(err) == BUG == 1 and is_bug(err)
    line = one_line(err)
    assert line.startswith(f"internal error: {type(err).__name__}: ") and "\n" not in line


def test_ctrl_c_is_130_and_not_a_bug():
    assert exit_code_of(KeyboardInterrupt()) == INTERRUPTED == 130 and not is_bug(KeyboardInterrupt())
    assert one_line(KeyboardInterrupt()) == "interrupted"


def test_first_line_of_an_empty_message_is_the_type_name():
    assert first_line(ValueError("  ")) == "ValueError" and first_line(Text2RoomError("a\nb")) == "a"


@pytest.mark.parametrize("err", [ConfigError(MESSAGE), PermissionError(errno.EACCES, "Permission denied", "o"),
                                 RuntimeError("boom\nmore")])
def test_a_failed_scene_says_what_the_cli_would(err, monkeypatch, capsys):
    import text2room.cli

    def raise_it(args):
        raise err

    monkeypatch.setattr(text2room.cli, "cmd_presets", raise_it)
    code = main(["presets"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == exit_code_of(err)
    assert lines[0] == "text2room: " + ("" if code == 1 else "error: ") + describe_error(err)
    assert len(lines) == (2 if code == 1 else 1)  # a bug: and the hint to rerun with --verbose


def test_batch_does_not_import_the_cli():
    """Not on import, nor when it words a scene's failure (it once took the CLI's private helpers for that)."""
    code = ("import errno, sys, text2room.batch as b; "
            "print(b.describe_error(OSError(errno.ENOSPC, 'full')), b.describe_error(ValueError('x')), sep='|'); "
            "print('text2room.cli' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines() == ["full|internal error: ValueError: x", "False"]
