"""Shared pieces of the real-model adapters: errors, device and dtype choice, guarded loading, memory release;
also the cache-first loading of the evaluation's CLIP and Inception models (:func:`load_cached_first`).

Nothing here imports torch, diffusers or transformers at module level: :func:`require` does it on demand and
turns a missing package into an :class:`ImportError` that names the extra to install.
"""

from __future__ import annotations

import gc
import importlib
import logging
import os
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..errors import Text2RoomError, error_line

logger = logging.getLogger("text2room")

EXTRA_HINT = 'pip install "text2room[models]"'


class ModelNotAvailableError(Text2RoomError, RuntimeError):
    """A model's weights could not be loaded (not downloaded, offline, wrong id or folder).

    ``str(err)`` is one line that names the model and says how to fetch it or point the CLI at a local folder.
    The CLI prints it and exits with :attr:`exit_code`.
    """

    exit_code = 3

    def __init__(self, model_id: str, flag: str | None = None, reason: str | None = None, message: str | None = None):
        self.model_id = str(model_id)
        self.flag = flag
        self.reason = reason
        super().__init__(message or _missing_message(self.model_id, flag, reason))


class DeviceNotAvailableError(Text2RoomError, RuntimeError):
    """The requested compute device does not exist on this machine (one-line message)."""

    exit_code = 2


class StartImageError(Text2RoomError):
    """A user-supplied start image could not be read (one-line message)."""

    exit_code = 2


def one_line(text: Any, limit: int = 240) -> str:
    """The first non-empty line of ``text``, shortened to ``limit`` characters."""
    for line in str(text).splitlines():
        line = line.strip()
        if line:
            return line if len(line) <= limit else line[: limit - 3] + "..."
    return ""


def hub_offline() -> bool:
    """Whether Hugging Face Hub offline mode is on (``HF_HUB_OFFLINE=1``), as the hub library sees it."""
    try:
        from huggingface_hub import constants

        return bool(constants.HF_HUB_OFFLINE)
    except Exception:  # pragma: no cover - hub library missing
        return os.environ.get("HF_HUB_OFFLINE", "").strip().upper() in {"1", "ON", "YES", "TRUE"}


def looks_like_path(model: str) -> bool:
    """True if ``model`` is meant as a local folder rather than a Hub id ``owner/name``."""
    s = str(model)
    if os.path.isabs(s) or s.startswith((".", "~")) or "\\" in s or s.endswith(("/", os.sep)):
        return True
    return s.count("/") > 1 or Path(s).exists()


def _missing_message(model_id: str, flag: str | None, reason: str | None) -> str:
    where = f"point {flag} at a local folder" if flag else "give a local folder instead"
    why = f": {one_line(reason).rstrip('.')}" if reason else ""
    if looks_like_path(model_id):
        return (
            f"model folder '{model_id}' could not be loaded{why}; {where} saved with save_pretrained, "
            f"or give a Hugging Face id and fetch it first with `hf download <id>`"
        )
    offline = " [HF_HUB_OFFLINE=1 is set, so nothing is downloaded]" if hub_offline() else ""
    return (
        f"model '{model_id}' is not available{why}{offline}; fetch it with `hf download {model_id}`, "
        f"or {where} that holds its files"
    )


def require(module: str):
    """Import ``module`` (torch, diffusers, transformers, ...), naming the extra to install if it is missing."""
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ImportError(
            f"the diffusers backend needs the '{module.split('.')[0]}' package ({one_line(err)}); "
            f"install the model extras: {EXTRA_HINT}"
        ) from err


def _loading_errors() -> tuple[type[BaseException], ...]:
    errors: list[type[BaseException]] = [OSError, ValueError]
    try:
        from huggingface_hub import errors as hub_errors

        for name in ("HfHubHTTPError", "EntryNotFoundError", "RevisionResolutionError", "OfflineModeIsEnabled"):
            cls = getattr(hub_errors, name, None)
            if isinstance(cls, type):
                errors.append(cls)
    except ImportError:  # pragma: no cover
        pass
    for mod, name in (("requests", "RequestException"), ("httpx", "HTTPError")):
        try:
            errors.append(getattr(importlib.import_module(mod), name))
        except (ImportError, AttributeError):
            pass
    return tuple(errors)


def load_guarded(loader: Callable[[], Any], model_id: str, flag: str | None = None) -> Any:
    """Run ``loader()`` (a ``from_pretrained`` call); turn any missing-weights failure into ModelNotAvailableError."""
    model_id = str(model_id)
    if looks_like_path(model_id):
        p = Path(model_id).expanduser()
        if not p.exists():
            raise ModelNotAvailableError(model_id, flag, "no such folder")
        if not p.is_dir():
            raise ModelNotAvailableError(model_id, flag, "not a folder")
    try:
        with warnings.catch_warnings():  # deprecation chatter of the loaders is not the user's business
            warnings.simplefilter("ignore", FutureWarning)
            warnings.filterwarnings("ignore", message=".*local_dir_use_symlinks.*")
            return loader()
    except ModelNotAvailableError:
        raise
    except _loading_errors() as err:
        reason = one_line(err) or type(err).__name__
        name = type(err).__name__
        if "Gated" in name:
            reason = f"gated repository: accept its license on huggingface.co and run `hf auth login`; {reason}"
        raise ModelNotAvailableError(model_id, flag, reason) from err


def hub_unreachable() -> str | None:
    """Why the Hugging Face hub cannot be reached (its host name does not resolve), or None if it may be.

    Checked before a download so that an offline machine fails at once instead of after minutes of retries.
    Behind a proxy nothing is checked.
    """
    import socket
    from urllib.parse import urlparse

    if os.environ.get("HF_HUB_OFFLINE", "").lower() in ("1", "true", "yes"):
        return "HF_HUB_OFFLINE is set"
    if any(os.environ.get(k) for k in ("HTTPS_PROXY", "https_proxy", "ALL_PROXY", "all_proxy")):
        return None
    host = urlparse(os.environ.get("HF_ENDPOINT") or "https://huggingface.co").hostname or "huggingface.co"
    try:
        socket.getaddrinfo(host, 443)
    except OSError as err:
        return f"{host} is unreachable ({err.strerror or err})"
    return None


def load_cached_first(what: str, model_id: str, loaders: Sequence[Callable]) -> list:
    """``[load(model_id, local_files_only=...) for load in loaders]``: from a folder or the local cache first,
    then from the hub if it is reachable (:func:`hub_unreachable`).

    Any failure raises :class:`ModelNotAvailableError` with the one-line message
    ``cannot load <what> '<model_id>': <why>`` (``what``: e.g. "CLIP model").
    """

    def unavailable(why: str) -> ModelNotAvailableError:
        return ModelNotAvailableError(model_id, reason=why, message=f"cannot load {what} '{model_id}': {why}")

    path = Path(model_id).expanduser()
    if model_id.startswith(("/", "./", "../", "~", ".\\")) and not path.exists():
        raise unavailable("no such folder")
    try:
        return [load(model_id, local_files_only=True) for load in loaders]
    except Exception as err:  # noqa: BLE001 - any loading failure makes the model unavailable
        local_error = err
    offline = hub_unreachable()
    if path.exists() or offline:
        raise unavailable(error_line(local_error) if not offline else f"not in the local cache and {offline}") from None
    try:
        return [load(model_id, local_files_only=False) for load in loaders]
    except Exception as err:  # noqa: BLE001
        raise unavailable(error_line(err)) from None


def resolve_device(device: str = "auto") -> str:
    """'auto' picks cuda > mps > cpu; 'cuda' (or 'cuda:N'), 'mps' and 'cpu' are checked to exist."""
    torch = require("torch")
    name = (device or "auto").strip().lower()
    has_cuda = torch.cuda.is_available()
    mps = getattr(torch.backends, "mps", None)
    has_mps = bool(mps is not None and mps.is_available())
    if name == "auto":
        return "cuda" if has_cuda else ("mps" if has_mps else "cpu")
    if name == "cpu":
        return "cpu"
    if name == "cuda" or name.startswith("cuda:"):
        if not has_cuda:
            raise DeviceNotAvailableError(
                f"device '{device}' was requested but CUDA is not available here "
                f"(torch {torch.__version__}); use --device cpu or --device auto"
            )
        if ":" in name:
            idx = name.split(":", 1)[1]
            if not idx.isdigit() or int(idx) >= torch.cuda.device_count():
                raise DeviceNotAvailableError(
                    f"device '{device}' does not exist ({torch.cuda.device_count()} CUDA device(s) found)"
                )
        return name
    if name == "mps":
        if not has_mps:
            raise DeviceNotAvailableError(
                "device 'mps' was requested but Apple MPS is not available here; use --device cpu or --device auto"
            )
        return "mps"
    raise DeviceNotAvailableError(f"unknown device '{device}'; choose auto, cuda, mps or cpu")


def resolve_dtype(device: str, dtype=None):
    """fp16 on CUDA, fp32 elsewhere (unless ``dtype`` is given: a torch dtype or 'float16'/'float32'/'bfloat16')."""
    torch = require("torch")
    if dtype is not None:
        return getattr(torch, dtype) if isinstance(dtype, str) else dtype
    return torch.float16 if str(device).startswith("cuda") else torch.float32


def release_memory() -> None:
    """Collect garbage and empty the CUDA (or MPS) cache, if torch is loaded."""
    gc.collect()
    torch = __import__("sys").modules.get("torch")
    if torch is None:
        return
    try:
        if torch.cuda.is_available():
            torch.cuda.empty_cache()
        mps = getattr(torch, "mps", None)
        if mps is not None and getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
            mps.empty_cache()
    except Exception:  # pragma: no cover - best effort
        pass


class Releasable:
    """``release`` as an alias of ``close`` and use as a context manager, for the model adapters."""

    def close(self) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def release(self) -> None:
        self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
