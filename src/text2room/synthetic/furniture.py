"""Furniture of the synthetic rooms, each piece a list of closed boxes (:class:`_Parts`).

A builder ``fn(rng, style, k) -> _Parts`` draws one piece at scale ``k`` (1 = full size; smaller when it
does not fit) in its local frame, metres: x in [-w/2, w/2] along the wall, y up from the floor (0), z from
the wall (0) into the room. :data:`_BUILDERS` holds one per kind of :data:`~.prompt.FURNITURE_KINDS`; the
fixtures that hang on the walls are in :mod:`.fixtures`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .palette import _jitter, _Style
from .prompt import FURNITURE_KINDS


@dataclass
class _Part:
    """One closed box of a piece: corners ``lo``, ``hi`` (3,) in the local frame, material, colours."""

    lo: np.ndarray
    hi: np.ndarray
    mat: str
    c1: np.ndarray
    c2: np.ndarray | None = None


class _Parts(list):
    """The boxes of one piece; :meth:`add` and :meth:`legs` return the list, so calls chain."""

    def add(self, extents, mat, c1, c2=None):
        """Append the box ``extents`` = (x0, x1, y0, y1, z0, z1) (metres, local frame) of material ``mat``,
        colours ``c1``, ``c2`` (RGB, clipped to [0, 1]; ``c2`` None: ``c1``)."""
        x0, x1, y0, y1, z0, z1 = extents
        self.append(_Part(np.array([x0, y0, z0], float), np.array([x1, y1, z1], float), mat,
                          np.clip(np.asarray(c1, float), 0, 1),
                          None if c2 is None else np.clip(np.asarray(c2, float), 0, 1)))
        return self

    def legs(self, w, d, h, t, mat, col, *, inset=0.02, z0=0.0):
        """Four legs ``t`` metres square and ``h`` tall under a ``w`` x ``d`` top, ``inset`` in from its
        corners, the top's back edge at z = ``z0``."""
        for x in (-w / 2 + inset, w / 2 - inset - t):
            for z in (z0 + inset, z0 + d - inset - t):
                self.add((x, x + t, 0, h, z, z + t), mat, col)
        return self


def _bed(rng, st: _Style, k: float) -> _Parts:
    w = rng.uniform(1.4, 1.8) if rng.random() < 0.75 else rng.uniform(0.9, 1.1)
    w *= k
    d = rng.uniform(1.95, 2.1)
    p = _Parts()
    p.legs(w, d, 0.12, 0.06, "wood", st.wood)
    p.add((-w / 2, w / 2, 0.12, 0.34, 0, d), "wood", st.wood)
    p.add((-w / 2 + 0.03, w / 2 - 0.03, 0.34, 0.56, 0.06, d - 0.03), "fabric", st.white * 0.97)
    p.add((-w / 2 - 0.02, w / 2 + 0.02, 0.44, 0.6, 0.7, d + 0.02), "fabric", st.main)
    p.add((-w / 2, w / 2, 0.0, rng.uniform(0.95, 1.2), 0, 0.07), "wood", st.wood * 0.9)
    n = 2 if w > 1.2 else 1
    pw = (w - 0.2 - 0.1 * (n - 1)) / n
    for i in range(n):
        x0 = -w / 2 + 0.1 + i * (pw + 0.1)
        p.add((x0, x0 + pw, 0.56, 0.68, 0.12, 0.48), "fabric", st.white)
    return p


def _crib(rng, st, k):
    w, d, h = 1.25 * k, 0.7, 0.95
    p = _Parts()
    p.legs(w, d, h, 0.05, "wood", st.main, inset=0.0)
    p.add((-w / 2, w / 2, 0.3, 0.36, 0, d), "wood", st.main)
    p.add((-w / 2 + 0.05, w / 2 - 0.05, 0.36, 0.48, 0.05, d - 0.05), "fabric", st.fabric)
    for z0 in (0.0, d - 0.04):
        p.add((-w / 2, w / 2, h - 0.05, h, z0, z0 + 0.04), "wood", st.main)
        for x in np.arange(-w / 2 + 0.1, w / 2 - 0.08, 0.1):
            p.add((x, x + 0.025, 0.36, h - 0.05, z0 + 0.008, z0 + 0.032), "wood", st.main)
    for x0 in (-w / 2, w / 2 - 0.04):
        p.add((x0, x0 + 0.04, h - 0.05, h, 0, d), "wood", st.main)
        for z in np.arange(0.1, d - 0.08, 0.1):
            p.add((x0 + 0.008, x0 + 0.032, 0.36, h - 0.05, z, z + 0.025), "wood", st.main)
    return p


def _wardrobe(rng, st, k):
    w, d, h = rng.uniform(1.0, 2.0) * k, rng.uniform(0.55, 0.65), rng.uniform(1.9, 2.2)
    p = _Parts()
    p.add((-w / 2 + 0.03, w / 2 - 0.03, 0, 0.08, 0, d - 0.05), "dark_plain", st.dark)
    p.add((-w / 2, w / 2, 0.08, h, 0, d), "wood", st.main)
    n = max(2, int(round(w / 0.55)))
    dw = (w - 0.02 * (n + 1)) / n
    for i in range(n):
        x0 = -w / 2 + 0.02 + i * (dw + 0.02)
        p.add((x0, x0 + dw, 0.1, h - 0.02, d, d + 0.02), "wood", st.main * 1.05)
        hx = x0 + dw - 0.06 if i % 2 == 0 else x0 + 0.04
        p.add((hx, hx + 0.02, 0.95, 1.25, d + 0.02, d + 0.05), "metal", st.metal)
    return p


def _sofa(rng, st, k, width=None):
    w = (width if width is not None else rng.uniform(1.8, 2.4)) * k
    d = rng.uniform(0.85, 0.95)
    arm = 0.18
    p = _Parts()
    p.legs(w, d, 0.08, 0.05, "wood", st.wood * 0.6)
    p.add((-w / 2, w / 2, 0.08, 0.4, 0, d), "fabric", st.main * 0.92)
    p.add((-w / 2, w / 2, 0.4, 0.85, 0, 0.2), "fabric", st.main * 0.9)
    for x0 in (-w / 2, w / 2 - arm):
        p.add((x0, x0 + arm, 0.4, 0.62, 0, d), "fabric", st.main * 0.88)
    inner = w - 2 * arm
    n = max(1, int(round(inner / 0.65)))
    cw = inner / n
    for i in range(n):
        x0 = -w / 2 + arm + i * cw
        p.add((x0 + 0.01, x0 + cw - 0.01, 0.4, 0.52, 0.2, d - 0.01), "fabric", st.main)
        p.add((x0 + 0.02, x0 + cw - 0.02, 0.5, 0.8, 0.2, 0.33), "fabric", st.main * 1.04)
    if rng.random() < 0.7:
        x0 = -w / 2 + arm + 0.05
        p.add((x0, x0 + 0.4, 0.52, 0.86, 0.33, 0.45), "fabric", st.accent)
    return p


def _armchair(rng, st, k):
    return _sofa(rng, st, 1.0, width=rng.uniform(0.8, 0.95) * k)


def _table(rng, st, k):
    w, d, h = rng.uniform(1.2, 1.8) * k, rng.uniform(0.8, 1.0) * k, rng.uniform(0.72, 0.78)
    p = _Parts()
    p.add((-w / 2, w / 2, h - 0.04, h, 0, d), "wood", st.main)
    p.add((-w / 2 + 0.06, w / 2 - 0.06, h - 0.12, h - 0.04, 0.06, d - 0.06), "wood", st.main * 0.9)
    p.legs(w, d, h - 0.04, 0.06, "wood", st.main * 0.9, inset=0.05)
    if rng.random() < 0.6:
        p.add((-0.12, 0.12, h, h + 0.02, d / 2 - 0.12, d / 2 + 0.12), "ceramic", st.white)
        p.add((-0.05, 0.05, h + 0.02, h + 0.2, d / 2 - 0.05, d / 2 + 0.05), "ceramic", st.accent)
    return p


def _coffee_table(rng, st, k):
    w, d, h = rng.uniform(0.9, 1.2) * k, rng.uniform(0.5, 0.65), rng.uniform(0.38, 0.45)
    p = _Parts()
    p.add((-w / 2, w / 2, h - 0.04, h, 0, d), "wood", st.main)
    p.legs(w, d, h - 0.04, 0.05, "wood", st.main * 0.85, inset=0.03)
    p.add((-w / 2 + 0.05, w / 2 - 0.05, 0.1, 0.12, 0.05, d - 0.05), "wood", st.main * 0.9)
    p.add((-0.2, 0.05, h, h + 0.05, d / 2 - 0.12, d / 2 + 0.1), "plain", st.accent)
    return p


def _chair(rng, st, k):
    w, d, hs = 0.45, 0.48, 0.46
    p = _Parts()
    p.legs(w, d, hs - 0.04, 0.04, "wood", st.main, inset=0.0)
    p.add((-w / 2, w / 2, hs - 0.04, hs, 0, d), "wood", st.main)
    if rng.random() < 0.6:
        p.add((-w / 2 + 0.02, w / 2 - 0.02, hs, hs + 0.04, 0.04, d - 0.02), "fabric", st.fabric)
    p.add((-w / 2, -w / 2 + 0.04, hs, 0.9, 0, 0.04), "wood", st.main)
    p.add((w / 2 - 0.04, w / 2, hs, 0.9, 0, 0.04), "wood", st.main)
    p.add((-w / 2 + 0.04, w / 2 - 0.04, 0.62, 0.88, 0.005, 0.035), "wood", st.main * 1.05)
    return p


def _desk(rng, st, k):
    w, d, h = rng.uniform(1.2, 1.6) * k, rng.uniform(0.6, 0.75), 0.75
    p = _Parts()
    p.add((-w / 2, w / 2, h - 0.04, h, 0, d), "wood", st.main)
    p.add((-w / 2, -w / 2 + 0.03, 0, h - 0.04, 0.02, d - 0.02), "wood", st.main * 0.9)
    p.add((w / 2 - 0.45, w / 2, 0, h - 0.04, 0.02, d - 0.02), "wood", st.main * 0.9)
    for i in range(3):
        y0 = 0.05 + i * 0.22
        p.add((w / 2 - 0.43, w / 2 - 0.02, y0, y0 + 0.2, d - 0.02, d), "wood", st.main * 1.05)
        p.add((w / 2 - 0.28, w / 2 - 0.17, y0 + 0.12, y0 + 0.14, d, d + 0.025), "metal", st.metal)
    p.add((-w / 2 + 0.03, w / 2 - 0.45, h - 0.5, h - 0.04, 0.02, 0.04), "wood", st.main * 0.85)
    if rng.random() < 0.7:  # a monitor
        p.add((-0.1, 0.1, h, h + 0.015, 0.12, 0.28), "metal", st.dark)
        p.add((-0.02, 0.02, h, h + 0.2, 0.15, 0.18), "metal", st.dark)
        p.add((-0.3, 0.3, h + 0.12, h + 0.47, 0.18, 0.21), "plain", st.dark)
        p.add((-0.28, 0.28, h + 0.14, h + 0.45, 0.21, 0.215), "screen", st.dark)
        p.add((-0.22, 0.22, h, h + 0.02, 0.32, 0.47), "plain", st.dark * 1.5)
    return p


def _shelf(rng, st, k):
    w, d, h = rng.uniform(0.8, 1.2) * k, rng.uniform(0.3, 0.36), rng.uniform(1.6, 2.1)
    t = 0.025
    p = _Parts()
    p.add((-w / 2, -w / 2 + t, 0, h, 0, d), "wood", st.main)
    p.add((w / 2 - t, w / 2, 0, h, 0, d), "wood", st.main)
    p.add((-w / 2 + t, w / 2 - t, 0, 0.08, 0, d), "wood", st.main * 0.9)
    p.add((-w / 2 + t, w / 2 - t, h - t, h, 0, d), "wood", st.main)
    p.add((-w / 2 + t, w / 2 - t, 0.08, h - t, 0, 0.012), "wood", st.main * 0.8)
    n = max(3, int((h - 0.1) / 0.36))
    gap = (h - 0.08 - t) / n
    for i in range(n):
        y0 = 0.08 + i * gap
        if i > 0:
            p.add((-w / 2 + t, w / 2 - t, y0 - 0.02, y0, 0.012, d), "wood", st.main * 0.95)
        x = -w / 2 + t + rng.uniform(0, 0.06)
        while True:
            bw = rng.uniform(0.02, 0.05)
            if x + bw > w / 2 - t - 0.005:
                break
            if rng.random() < 0.08:
                x += rng.uniform(0.05, 0.15)
                continue
            bh = min(rng.uniform(0.17, 0.3), gap - 0.05)
            bd = rng.uniform(0.17, min(0.26, d - 0.03))
            col = np.clip(rng.uniform(0.1, 0.85, 3) * rng.uniform(0.6, 1.1), 0, 1)
            p.add((x, x + bw, y0, y0 + bh, 0.015, 0.015 + bd), "plain", col)
            x += bw + 0.002
    return p


def _lamp(rng, st, k):
    h = rng.uniform(1.45, 1.75)
    p = _Parts()
    p.add((-0.15, 0.15, 0, 0.03, 0.05, 0.35), "metal", st.dark)
    p.add((-0.015, 0.015, 0.03, h - 0.25, 0.185, 0.215), "metal", st.metal)
    p.add((-0.17, 0.17, h - 0.3, h, 0.03, 0.37), "fabric", st.main)
    return p


def _bathtub(rng, st, k):
    w, d, h = rng.uniform(1.5, 1.75) * k, rng.uniform(0.7, 0.8), rng.uniform(0.52, 0.6)
    t = 0.07
    p = _Parts()
    p.add((-w / 2, w / 2, 0, 0.12, 0, d), "ceramic", st.main)
    p.add((-w / 2, w / 2, 0.12, h, 0, t), "ceramic", st.main)
    p.add((-w / 2, w / 2, 0.12, h, d - t, d), "ceramic", st.main)
    p.add((-w / 2, -w / 2 + t, 0.12, h, t, d - t), "ceramic", st.main)
    p.add((w / 2 - t, w / 2, 0.12, h, t, d - t), "ceramic", st.main)
    p.add((-w / 2 + t, w / 2 - t, 0.12, 0.3, t, d - t), "glass", np.array([0.55, 0.75, 0.85]))
    p.add((-w / 2 + 0.15, -w / 2 + 0.19, h, h + 0.25, 0.01, 0.05), "metal", st.metal)
    p.add((-w / 2 + 0.15, -w / 2 + 0.19, h + 0.21, h + 0.25, 0.05, 0.2), "metal", st.metal)
    return p


def _shower(rng, st, k):
    w = d = rng.uniform(0.85, 1.0)
    p = _Parts()
    p.add((-w / 2, w / 2, 0, 0.06, 0, d), "ceramic", st.white)
    glass = np.array([0.78, 0.86, 0.9])
    p.add((-w / 2, w / 2 * 0.2, 0.06, 1.95, d - 0.012, d), "glass", glass)
    p.add((w / 2 - 0.012, w / 2, 0.06, 1.95, 0, d), "glass", glass)
    p.add((-w / 2, w / 2 * 0.2, 1.93, 1.95, d - 0.03, d), "metal", st.metal)
    p.add((-0.02, 0.02, 1.0, 1.9, 0.01, 0.04), "metal", st.metal)
    p.add((-0.1, 0.1, 1.86, 1.9, 0.04, 0.25), "metal", st.metal)
    return p


def _tv(rng, st, k):
    w = rng.uniform(1.2, 1.8) * k
    d, hs = 0.42, rng.uniform(0.45, 0.55)
    p = _Parts()
    p.add((-w / 2, w / 2, 0.06, hs, 0, d), "wood", st.wood)
    p.add((-w / 2 + 0.04, w / 2 - 0.04, 0, 0.06, 0.02, d - 0.04), "dark_plain", st.dark)
    n = max(2, int(round(w / 0.5)))
    dw = (w - 0.02 * (n + 1)) / n
    for i in range(n):
        x0 = -w / 2 + 0.02 + i * (dw + 0.02)
        p.add((x0, x0 + dw, 0.08, hs - 0.02, d, d + 0.015), "wood", st.wood * 1.06)
    tw = min(w - 0.1, rng.uniform(1.0, 1.4))
    th = 0.56 * tw
    y0 = hs + 0.08
    p.add((-0.15, 0.15, hs, hs + 0.02, 0.08, 0.28), "metal", st.dark)
    p.add((-0.04, 0.04, hs, y0 + 0.1, 0.15, 0.19), "metal", st.dark)
    p.add((-tw / 2, tw / 2, y0, y0 + th, 0.19, 0.24), "dark_plain", st.dark)
    p.add((-tw / 2 + 0.02, tw / 2 - 0.02, y0 + 0.02, y0 + th - 0.02, 0.24, 0.245), "screen", st.dark)
    return p


def _counter(rng, st, k):
    w = rng.uniform(1.8, 3.0) * k
    d, h = 0.62, 0.9
    top = np.array([0.85, 0.84, 0.8]) if rng.random() < 0.5 else np.array([0.25, 0.25, 0.27])
    p = _Parts()
    p.add((-w / 2, w / 2, 0, 0.1, 0, d - 0.08), "dark_plain", st.dark)
    p.add((-w / 2, w / 2, 0.1, h - 0.04, 0, d - 0.04), "plain", st.main)
    p.add((-w / 2, w / 2, h - 0.04, h, 0, d), "marble", top, top * 0.5)
    n = max(2, int(round(w / 0.6)))
    dw = (w - 0.01 * (n + 1)) / n
    oven = int(rng.integers(n))
    sink = (oven + 1 + int(rng.integers(n - 1))) % n
    for i in range(n):
        x0 = -w / 2 + 0.01 + i * (dw + 0.01)
        if i == oven:
            p.add((x0, x0 + dw, 0.12, h - 0.06, d - 0.04, d - 0.02), "metal", st.metal)
            p.add((x0 + 0.06, x0 + dw - 0.06, 0.2, 0.6, d - 0.02, d - 0.015), "plain", st.dark)
            p.add((x0 + 0.05, x0 + dw - 0.05, 0.68, 0.7, d - 0.02, d + 0.01), "metal", st.metal)
            for j in range(4):
                cx = x0 + dw * (0.3 if j % 2 == 0 else 0.7)
                cz = 0.18 if j < 2 else 0.42
                p.add((cx - 0.08, cx + 0.08, h, h + 0.008, cz - 0.08, cz + 0.08), "plain", st.dark)
        else:
            p.add((x0, x0 + dw, 0.12, h - 0.06, d - 0.04, d - 0.02), "plain", st.main * 1.04)
            p.add((x0 + dw / 2 - 0.08, x0 + dw / 2 + 0.08, h - 0.16, h - 0.14, d - 0.02, d + 0.005), "metal", st.metal)
        if i == sink:
            p.add((x0 + 0.06, x0 + dw - 0.06, h, h + 0.01, 0.1, 0.5), "metal", st.metal * 0.8)
            p.add((x0 + dw / 2 - 0.02, x0 + dw / 2 + 0.02, h, h + 0.32, 0.03, 0.07), "metal", st.metal)
            p.add((x0 + dw / 2 - 0.02, x0 + dw / 2 + 0.02, h + 0.28, h + 0.32, 0.07, 0.22), "metal", st.metal)
    if rng.random() < 0.7:  # wall cabinets
        y0, y1 = 1.45, 1.95
        p.add((-w / 2, w / 2, y0, y1, 0, 0.33), "plain", st.main)
        for i in range(n):
            x0 = -w / 2 + 0.01 + i * (dw + 0.01)
            p.add((x0, x0 + dw, y0 + 0.01, y1 - 0.01, 0.33, 0.35), "plain", st.main * 1.04)
            p.add((x0 + dw / 2 - 0.08, x0 + dw / 2 + 0.08, y0 + 0.06, y0 + 0.08, 0.35, 0.37), "metal", st.metal)
    return p


def _fridge(rng, st, k):
    w, d, h = rng.uniform(0.6, 0.75), 0.68, rng.uniform(1.7, 1.85)
    p = _Parts()
    p.add((-w / 2, w / 2, 0, h, 0, d - 0.04), "metal", st.main)
    split = h * 0.38
    p.add((-w / 2, w / 2, 0.02, split - 0.01, d - 0.04, d), "metal", st.main * 1.03)
    p.add((-w / 2, w / 2, split + 0.01, h - 0.01, d - 0.04, d), "metal", st.main * 1.03)
    p.add((w / 2 - 0.07, w / 2 - 0.04, split + 0.1, split + 0.6, d, d + 0.04), "metal", st.metal * 0.8)
    p.add((w / 2 - 0.07, w / 2 - 0.04, split - 0.35, split - 0.1, d, d + 0.04), "metal", st.metal * 0.8)
    return p


def _toilet(rng, st, k):
    p = _Parts()
    p.add((-0.2, 0.2, 0.38, 0.8, 0, 0.19), "ceramic", st.main)
    p.add((-0.21, 0.21, 0.8, 0.83, 0, 0.2), "ceramic", st.main)
    p.add((-0.14, 0.14, 0, 0.38, 0.15, 0.55), "ceramic", st.main)
    p.add((-0.19, 0.19, 0.3, 0.4, 0.19, 0.68), "ceramic", st.main)
    p.add((-0.19, 0.19, 0.4, 0.43, 0.2, 0.7), "ceramic", st.main * 0.97)
    p.add((0.1, 0.16, 0.83, 0.85, 0.06, 0.12), "metal", st.metal)
    return p


def _sink(rng, st, k):
    w, d, h = rng.uniform(0.6, 1.0) * k, 0.5, 0.85
    p = _Parts()
    p.add((-w / 2, w / 2, 0.1, h - 0.04, 0, d - 0.03), "wood", st.wood)
    p.add((-w / 2 + 0.01, w / 2 - 0.01, 0.12, h - 0.06, d - 0.03, d - 0.01), "wood", st.wood * 1.05)
    p.add((-w / 2, w / 2, h - 0.04, h, 0, d), "marble", st.white, st.white * 0.6)
    p.add((-0.22, 0.22, h, h + 0.13, 0.1, 0.44), "ceramic", st.main)
    p.add((-0.02, 0.02, h, h + 0.25, 0.02, 0.06), "metal", st.metal)
    p.add((-0.02, 0.02, h + 0.21, h + 0.25, 0.06, 0.16), "metal", st.metal)
    mw = min(w, 0.8)
    p.add((-mw / 2, mw / 2, 1.15, 1.85, 0, 0.02), "wood", st.wood * 0.8)
    p.add((-mw / 2 + 0.03, mw / 2 - 0.03, 1.18, 1.82, 0.02, 0.025), "glass", np.array([0.7, 0.76, 0.8]))
    return p


def _fireplace(rng, st, k):
    w, d, h = rng.uniform(1.4, 1.8) * k, rng.uniform(0.35, 0.45), rng.uniform(1.1, 1.3)
    fw, fh = 0.55 * w, 0.6 * h
    mortar = np.array([0.75, 0.72, 0.68])
    p = _Parts()
    p.add((-w / 2 - 0.1, w / 2 + 0.1, 0, 0.05, 0, d + 0.35), "tiles", st.dark * 1.5, st.dark)
    p.add((-w / 2, -fw / 2, 0.05, h - 0.08, 0, d), "brick", st.main, mortar)
    p.add((fw / 2, w / 2, 0.05, h - 0.08, 0, d), "brick", st.main, mortar)
    p.add((-fw / 2, fw / 2, fh, h - 0.08, 0, d), "brick", st.main, mortar)
    p.add((-w / 2 - 0.06, w / 2 + 0.06, h - 0.08, h, 0, d + 0.08), "wood", st.wood)
    p.add((-fw / 2, fw / 2, 0.05, fh, 0, 0.05), "plain", st.dark * 0.5)
    for i in range(3):
        x0 = -fw / 2 + 0.08 + i * (fw - 0.16) / 3
        p.add((x0, x0 + (fw - 0.16) / 3 - 0.02, 0.05, 0.14, 0.12, 0.3), "wood", st.wood * 0.6)
    p.add((-fw / 4, fw / 4, 0.14, 0.14 + fh * 0.45, 0.15, 0.25), "fire", np.array([1.0, 0.45, 0.05]),
          np.array([1.0, 0.9, 0.35]))
    return p


def _nightstand(rng, st, k):
    w, d, h = rng.uniform(0.42, 0.55), 0.4, rng.uniform(0.5, 0.6)
    p = _Parts()
    p.legs(w, d, 0.1, 0.04, "wood", st.main * 0.9)
    p.add((-w / 2, w / 2, 0.1, h, 0, d), "wood", st.main)
    for i in range(2):
        y0 = 0.12 + i * (h - 0.14) / 2
        p.add((-w / 2 + 0.02, w / 2 - 0.02, y0, y0 + (h - 0.14) / 2 - 0.02, d, d + 0.015), "wood", st.main * 1.06)
        p.add((-0.05, 0.05, y0 + 0.08, y0 + 0.1, d + 0.015, d + 0.035), "metal", st.metal)
    if rng.random() < 0.7:
        p.add((-0.07, 0.07, h, h + 0.03, d / 2 - 0.07, d / 2 + 0.07), "ceramic", st.accent)
        p.add((-0.015, 0.015, h + 0.03, h + 0.28, d / 2 - 0.015, d / 2 + 0.015), "metal", st.metal)
        p.add((-0.12, 0.12, h + 0.22, h + 0.42, d / 2 - 0.12, d / 2 + 0.12), "fabric", np.array([0.95, 0.9, 0.75]))
    return p


def _dresser(rng, st, k):
    w, d, h = rng.uniform(1.0, 1.4) * k, 0.5, rng.uniform(0.8, 1.0)
    p = _Parts()
    p.add((-w / 2 + 0.03, w / 2 - 0.03, 0, 0.08, 0.03, d - 0.03), "dark_plain", st.dark)
    p.add((-w / 2, w / 2, 0.08, h, 0, d), "wood", st.main)
    rows = 3
    rh = (h - 0.12) / rows
    for r in range(rows):
        cols = 2 if r == 0 else 1
        cw = (w - 0.04) / cols
        for c in range(cols):
            x0, y0 = -w / 2 + 0.02 + c * cw, 0.1 + r * rh
            p.add((x0 + 0.005, x0 + cw - 0.005, y0, y0 + rh - 0.02, d, d + 0.015), "wood", st.main * 1.06)
            p.add((x0 + cw / 2 - 0.06, x0 + cw / 2 + 0.06, y0 + rh / 2 - 0.02, y0 + rh / 2, d + 0.015, d + 0.035),
                  "metal", st.metal)
    return p


def _rug(rng, st, k):
    w, d = rng.uniform(1.2, 2.0) * k, rng.uniform(0.8, 1.4) * k
    return _Parts().add((-w / 2, w / 2, 0, 0.012, 0, d), "rug", st.main, st.accent)


def _plant(rng, st, k):
    pot = np.array([0.72, 0.38, 0.24]) if rng.random() < 0.6 else st.white
    h = rng.uniform(0.8, 1.4)
    p = _Parts()
    p.add((-0.16, 0.16, 0, 0.32, 0.04, 0.36), "plain", pot)
    p.add((-0.14, 0.14, 0.32, 0.34, 0.06, 0.34), "plain", np.array([0.25, 0.18, 0.12]))
    p.add((-0.015, 0.015, 0.34, h - 0.1, 0.185, 0.215), "wood", np.array([0.35, 0.25, 0.12]))
    for _ in range(int(rng.integers(6, 11))):
        y = rng.uniform(0.5, h - 0.1)
        sx, sz = rng.uniform(0.1, 0.25, 2)
        cx, cz = rng.uniform(-0.1, 0.1), 0.2 + rng.uniform(-0.08, 0.08)
        x0, x1 = max(-0.28, cx - sx), min(0.28, cx + sx)
        z0, z1 = max(0.0, cz - sz), min(0.42, cz + sz)
        p.add((x0, x1, y, y + rng.uniform(0.04, 0.12), z0, z1), "leaf", _jitter(rng, st.main, 0.15))
    return p


_BUILDERS = {
    "bed": _bed, "crib": _crib, "wardrobe": _wardrobe, "sofa": _sofa, "armchair": _armchair, "table": _table,
    "coffee_table": _coffee_table, "chair": _chair, "desk": _desk, "shelf": _shelf, "lamp": _lamp,
    "bathtub": _bathtub, "shower": _shower, "tv": _tv, "counter": _counter, "fridge": _fridge,
    "toilet": _toilet, "sink": _sink, "fireplace": _fireplace, "nightstand": _nightstand, "dresser": _dresser,
    "rug": _rug, "plant": _plant,
}
assert set(_BUILDERS) == set(FURNITURE_KINDS)

