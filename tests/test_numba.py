"""text2room._numba: the compile-once accessor the kernel files build their ``kernels()`` with."""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace


def test_compile_once_builds_once_for_many_threads_and_hands_numba_in():
    from text2room._numba import compile_once

    calls = []

    def build(numba):
        calls.append(numba.__name__)
        time.sleep(0.05)  # (the other threads arrive while the first builds)
        return SimpleNamespace(answer=len(calls))

    kernels = compile_once(build)
    got = [None] * 8

    def work(k):
        got[k] = kernels()

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    assert calls == ["numba"]
    assert all(g is got[0] for g in got) and got[0].answer == 1
    assert kernels() is got[0]
    assert build.__module__ in (kernels.__doc__ or "")


def test_no_kernel_closes_over_another_so_the_disk_cache_is_hit_in_the_next_process():
    """numba's cache key hashes a kernel's closure cells, and a jitted function pickles differently in every
    process: a kernel that closes over another kernel is compiled again by every process (seconds per run) and
    grows its cache index each time. Helpers are module globals instead. Every ``*_kernels`` module of the package
    with a ``kernels()`` accessor is checked."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import text2room

    names = [m.name for m in pkgutil.walk_packages(text2room.__path__, "text2room.") if m.name.endswith("_kernels")]
    accessors = {n: getattr(importlib.import_module(n), "kernels", None) for n in names}
    accessors = {n: k for n, k in accessors.items() if callable(k)}
    assert "text2room.method._render_kernels" in accessors and len(accessors) >= 7, sorted(accessors)
    for name, kernels in accessors.items():
        ns = kernels()
        for kernel_name, kernel in vars(ns).items():
            assert isinstance(kernel, CPUDispatcher), (name, kernel_name)
            cells = [c.cell_contents for c in (kernel.py_func.__closure__ or ())]
            assert not [c for c in cells if isinstance(c, CPUDispatcher)], (name, kernel_name)


def test_the_render_kernels_load_from_the_disk_cache_in_a_second_process():
    import subprocess
    import sys

    code = ("import numpy as np\n"
            "from text2room.method._render_kernels import kernels\n"
            "k = kernels(); V = np.zeros((4, 3), np.float32); R, t = np.eye(3), np.zeros(3)\n"
            "k.to_camera(V, R, t)\n"
            "k.frustum_cull(V, R, t, np.zeros((1, 3), np.int64), np.ones(1, bool), np.zeros((4, 3)), 0.1,\n"
            "               np.zeros((4, 3)), np.zeros(4, bool))\n"
            "print(k.to_camera.stats.cache_misses.total(), k.frustum_cull.stats.cache_misses.total())\n")
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True) for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), [r.stderr for r in runs]
    assert runs[1].stdout.split() == ["0", "0"], runs[1].stdout  # the second process compiled nothing
