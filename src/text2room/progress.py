"""Progress bars of the pipeline's stages (and the fly-through video)."""

from __future__ import annotations


def progress_bar(iterable=None, **kwargs):
    """tqdm, redrawn at most every 30 s when stderr is not a terminal (a log file gets a line now and then,
    not one per frame)."""
    import sys

    from tqdm.auto import tqdm

    interactive = hasattr(sys.stderr, "isatty") and sys.stderr.isatty()
    return tqdm(iterable, mininterval=0.1 if interactive else 30.0, **kwargs)
