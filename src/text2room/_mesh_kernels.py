"""numba kernel of :meth:`text2room.mesh.Mesh.compact`: faces renumbered to the used vertices. Shared
machinery in :mod:`text2room._numba`.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ._numba import compile_once


def _compile(numba) -> SimpleNamespace:
    @numba.njit(cache=True)
    def compact_faces(faces, n_vertices, used, out):
        # used[v]: a face uses vertex v; out: faces renumbered to the used vertices, in vertex order (the
        # mask, cumsum and gather of Mesh.compact)
        for f in range(faces.shape[0]):
            used[faces[f, 0]] = True
            used[faces[f, 1]] = True
            used[faces[f, 2]] = True
        remap = np.empty(n_vertices, np.int64)
        count = 0
        for v in range(n_vertices):
            remap[v] = count
            if used[v]:
                count += 1
        for f in range(faces.shape[0]):
            out[f, 0], out[f, 1], out[f, 2] = remap[faces[f, 0]], remap[faces[f, 1]], remap[faces[f, 2]]

    return SimpleNamespace(compact_faces=compact_faces)


kernels = compile_once(_compile)
