"""The scene mesh M = (V, C, S) of the paper: vertices, vertex colours and faces as plain arrays.

* ``vertices``: (N, 3) float32, world coordinates in metres (see :mod:`text2room.camera`).
* ``colors``: (N, 3) float32 RGB in [0, 1].
* ``faces``: (M, 3) int64 vertex indices; counter-clockwise seen from the side the normal points to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Mesh:
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    colors: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.float32))
    faces: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), np.int64))

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float32).reshape(-1, 3)
        self.colors = np.ascontiguousarray(self.colors, dtype=np.float32).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64).reshape(-1, 3)
        if len(self.colors) != len(self.vertices):
            raise ValueError(f"{len(self.colors)} colours for {len(self.vertices)} vertices")
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise ValueError("face index out of range")

    @classmethod
    def trusted(cls, vertices: np.ndarray, colors: np.ndarray, faces: np.ndarray) -> Mesh:
        """A mesh over the given arrays as they are (no copy, no checks): for arrays that already have the
        dtypes and shapes above and valid face indices, e.g. views into :class:`~text2room.method.fusion.FusedMesh`'s
        buffers, where the O(M) checks of the constructor would cost more than the frame's own work."""
        mesh = object.__new__(cls)
        mesh.vertices, mesh.colors, mesh.faces = vertices, colors, faces
        return mesh

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def copy(self) -> Mesh:
        return Mesh(self.vertices.copy(), self.colors.copy(), self.faces.copy())

    def face_normals(self, index: np.ndarray | None = None) -> np.ndarray:
        """(M, 3) float64 unit normals by the right-hand rule (zero for degenerate faces); of the faces
        ``index`` (K,) only, if given."""
        from .geometry import face_normals, triangles

        return face_normals(triangles(self.vertices, self.faces if index is None else self.faces[index]))

    def bounds(self) -> np.ndarray:
        """(2, 3) min and max corner of the vertices that faces use."""
        if not len(self.faces):
            raise ValueError("empty mesh has no bounds")
        mark = np.zeros(len(self.vertices), bool)
        mark[self.faces.ravel()] = True
        used = self.vertices[mark]
        return np.stack([used.min(0), used.max(0)])

    def remove_faces(self, face_mask: np.ndarray) -> Mesh:
        """A mesh without the faces where ``face_mask`` (M,) is True; vertices are kept (indices stay valid)."""
        return Mesh(self.vertices, self.colors, self.faces[~np.asarray(face_mask, bool)])

    def compact(self) -> Mesh:
        """Drop vertices no face uses, renumbering faces (the kept vertices stay in order; compiled, O(N + M))."""
        from ._mesh_kernels import kernels

        used = np.zeros(len(self.vertices), bool)
        faces = np.empty_like(self.faces)
        kernels().compact_faces(self.faces, len(self.vertices), used, faces)
        return Mesh.trusted(self.vertices[used], self.colors[used], faces)

    @staticmethod
    def concatenate(meshes: list[Mesh]) -> Mesh:
        """One mesh of ``meshes`` (their faces renumbered); an empty mesh for an empty list."""
        if not meshes:
            return Mesh(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int64))
        offsets = np.cumsum([0] + [m.n_vertices for m in meshes[:-1]])
        return Mesh(
            np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.colors for m in meshes]),
            np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)]),
        )

    def to_trimesh(self):
        import trimesh

        colors = (np.clip(self.colors, 0, 1) * 255).round().astype(np.uint8)
        return trimesh.Trimesh(self.vertices, self.faces, vertex_colors=colors, process=False)

    @classmethod
    def from_trimesh(cls, tm) -> Mesh:
        vc = getattr(tm.visual, "vertex_colors", None)
        colors = (np.asarray(vc)[:, :3] / 255.0) if vc is not None and len(vc) == len(tm.vertices) else None
        if colors is None:
            colors = np.full((len(tm.vertices), 3), 0.5)
        return cls(np.asarray(tm.vertices), colors, np.asarray(tm.faces))

    def to_open3d(self):
        from ._o3d import o3d

        m = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(self.vertices.astype(np.float64)),
            o3d.utility.Vector3iVector(self.faces.astype(np.int32)),
        )
        m.vertex_colors = o3d.utility.Vector3dVector(np.clip(self.colors, 0, 1).astype(np.float64))
        return m

    @classmethod
    def from_open3d(cls, m) -> Mesh:
        v = np.asarray(m.vertices)
        c = np.asarray(m.vertex_colors) if m.has_vertex_colors() else np.full((len(v), 3), 0.5)
        return cls(v, c, np.asarray(m.triangles))


def box_mesh(lo, hi, color=(0.5, 0.5, 0.5), inward: bool = False) -> Mesh:
    """Axis-aligned box between corners ``lo`` and ``hi`` (12 triangles); normals outward unless ``inward``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    # corner index = 4*ix + 2*iy + iz
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = []
    for a, b, cc, d in quads:
        faces += [(a, b, cc), (a, cc, d)]
    faces = np.array(faces)
    if inward:
        faces = faces[:, ::-1]
    return Mesh(c, np.tile(np.asarray(color, float), (8, 1)), faces)
