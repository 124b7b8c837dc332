"""Fixtures of the synthetic rooms: a door, windows (with curtains) and paintings on the walls, each a
:class:`~.furniture._Parts` list of closed boxes drawn by ``fn(rng, style, k)`` in the local frame of
:mod:`.furniture` (metres: x along the wall, y up from the floor, z from the wall into the room).
"""

from __future__ import annotations

import numpy as np

from .furniture import _Parts


def _door(rng, st, k):
    w, h = rng.uniform(0.8, 0.92), 1.97
    p = _Parts()
    p.add((-w / 2 - 0.07, -w / 2, 0, h, 0, 0.04), "wood", st.white)
    p.add((w / 2, w / 2 + 0.07, 0, h, 0, 0.04), "wood", st.white)
    p.add((-w / 2, w / 2, h - 0.07, h, 0, 0.04), "wood", st.white)
    p.add((-w / 2, w / 2, 0, h - 0.07, 0, 0.025), "wood", st.main)
    for y0, y1 in ((0.2, 0.9), (1.05, 1.75)):
        p.add((-w / 2 + 0.1, w / 2 - 0.1, y0, y1, 0.025, 0.035), "wood", st.main * 0.92)
    p.add((w / 2 - 0.14, w / 2 - 0.03, 0.95, 0.98, 0.03, 0.09), "metal", st.metal)
    return p


def _window(rng, st, k, curtains=False):
    w = rng.uniform(0.9, 1.5)
    y0 = rng.uniform(0.85, 1.0)
    y1 = min(y0 + rng.uniform(0.9, 1.1), 1.9)
    f = 0.05
    frame = st.white
    p = _Parts()
    p.add((-w / 2, w / 2, y0, y1, 0, 0.01), "sky", np.array([0.45, 0.65, 0.92]))
    p.add((-w / 2 - f, -w / 2, y0, y1, 0, 0.05), "plain", frame)
    p.add((w / 2, w / 2 + f, y0, y1, 0, 0.05), "plain", frame)
    p.add((-w / 2 - f, w / 2 + f, y1, y1 + f, 0, 0.05), "plain", frame)
    p.add((-w / 2 - f - 0.03, w / 2 + f + 0.03, y0 - 0.04, y0, 0, 0.12), "plain", frame)
    p.add((-0.02, 0.02, y0, y1, 0.01, 0.04), "plain", frame)
    p.add((-w / 2, w / 2, 0.5 * (y0 + y1) - 0.02, 0.5 * (y0 + y1) + 0.02, 0.01, 0.04), "plain", frame)
    if curtains:
        for x0 in (-w / 2 - f - 0.32, w / 2 + f + 0.02):
            p.add((x0, x0 + 0.3, 0.05, min(y1 + 0.15, 1.97), 0.08, 0.14), "fabric", st.fabric)
    return p


def _painting(rng, st, k):
    w, h = rng.uniform(0.5, 1.0), rng.uniform(0.4, 0.7)
    yc = rng.uniform(1.4, 1.6)
    y0, y1 = yc - h / 2, min(yc + h / 2, 1.95)
    p = _Parts()
    p.add((-w / 2, w / 2, y0, y1, 0, 0.03), "wood", st.wood * 0.7)
    p.add((-w / 2 + 0.04, w / 2 - 0.04, y0 + 0.04, y1 - 0.04, 0.03, 0.035), "art", st.accent, st.fabric)
    return p
