"""Import open3d, preloading libusb from the ``libusb-package`` wheel where the system lacks it.

open3d 0.20's Linux wheels link ``libusb-1.0.so.0`` (for its sensor drivers); minimal images do not ship it.
"""

from __future__ import annotations

import ctypes


def _load():
    try:
        import open3d as o3d  # noqa: F401
    except (OSError, ImportError) as err:
        if "libusb" not in str(err):
            raise
        try:
            import libusb_package
        except ImportError as exc:  # pragma: no cover - depends on the machine
            raise ImportError(
                "open3d needs libusb-1.0: `apt-get install libusb-1.0-0` or `pip install libusb-package`"
            ) from exc
        ctypes.CDLL(str(libusb_package.get_library_path()), mode=ctypes.RTLD_GLOBAL)
        import open3d as o3d  # noqa: F401
    return o3d


o3d = _load()


def tensor(array):
    """``o3d.core.Tensor(array)``: a copy of the numpy ``array``, with its dtype, on the CPU. (open3d's stubs
    declare ``dtype`` and ``device`` required; they are optional.)"""
    return o3d.core.Tensor(array)  # pyright: ignore[reportCallIssue]
