"""What the package's numba kernels share: the lock around their parallel calls, the compile-once accessor each
kernel file builds its ``kernels()`` with, and the threading layer. The kernels themselves live beside the stage
they serve (the files named ``*_kernels.py``): plain loops over arrays, most of them serial; a parallel kernel
writes each output element from one loop iteration only, so results do not depend on thread timing.

Conventions as in :mod:`text2room.camera`: camera frame OpenCV (x right, y down, z forward), z-depth in metres,
pixel (i, j) has its centre at (u, v) = (j + 0.5, i + 0.5).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from types import ModuleType, SimpleNamespace

PARALLEL_LOCK = threading.Lock()
"""Held around every call of a parallel kernel: numba's own thread pool (the ``workqueue`` layer chosen below)
must not be entered from two threads at once, and a program may run rooms in threads."""
EDGE_EPS = 1e-9  # barycentric slack, so that a pixel centre on a shared edge hits at least one of its faces


def _numba() -> ModuleType:
    import numba

    # numba's own thread pool: no TBB/OpenMP version to match (numba.config's settings are made at import:
    # unknown to pyright)
    if numba.config.THREADING_LAYER == "default":  # pyright: ignore[reportPrivateImportUsage, reportAttributeAccessIssue]
        numba.config.THREADING_LAYER = "workqueue"  # pyright: ignore[reportPrivateImportUsage, reportAttributeAccessIssue]
    return numba


def compile_once(build: Callable[[ModuleType], SimpleNamespace]) -> Callable[[], SimpleNamespace]:
    """A ``kernels()`` accessor: the first call runs ``build(numba)`` (which defines and returns the jitted
    functions: compiled, or loaded from numba's disk cache where the package folder is writable); later calls
    return the same namespace. One thread builds; the others wait for it."""
    built: list[SimpleNamespace] = []

    def kernels() -> SimpleNamespace:
        if built:
            return built[0]
        with PARALLEL_LOCK:
            if not built:
                built.append(build(_numba()))
        return built[0]

    kernels.__doc__ = f"The kernels of :mod:`{build.__module__}`, built once per process."
    return kernels
