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
