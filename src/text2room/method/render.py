"""Rendering r(M, E) of the paper's Eq. (1): mesh -> RGB, z-depth, hole mask and face ids, by Embree ray casting.

Uses open3d's ``RaycastingScene``. One ray per pixel centre; colours are the barycentric interpolation of
vertex colours, or bilinear samples of a texture at the interpolated UVs (no shading), depth is z-depth in
metres (0 at holes). See :mod:`text2room.camera` for the conventions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numba import PARALLEL_LOCK
from ..camera import View, camera_rays, to_camera
from ..mesh import Mesh
from ._render_kernels import kernels


@dataclass
class Render:
    """What a view sees of the mesh. Shapes (H, W[, 3])."""

    rgb: np.ndarray  # float32 in [0, 1]; 0 at holes
    depth: np.ndarray  # float32 z-depth in metres; 0 at holes
    mask: np.ndarray  # bool, True where no surface was hit (unobserved)
    face_ids: np.ndarray  # int64 index into mesh.faces; -1 at holes
    nearest_vertex: np.ndarray  # int64 vertex index of the hit face's corner nearest the hit; -1 at holes

    @property
    def hole_ratio(self) -> float:
        return float(self.mask.mean())


def frustum_faces(mesh: Mesh, view: View, margin: float) -> np.ndarray:
    """(F,) bool: the faces that may intersect ``view``'s viewing frustum (the pyramid through the image
    borders, in front of the camera) — conservatively, given that no edge is longer than ``margin`` metres:
    a face is kept if any corner lies within ``margin`` of the frustum. Rays through the image's pixels
    can hit no other face, so a renderer of these faces renders ``view`` exactly as one of the whole mesh."""
    if mesh.n_faces == 0:
        return np.zeros(0, bool)
    p = to_camera(mesh.vertices, view)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    k = view.intrinsics
    near = z > -margin
    # side planes through the camera centre and the image borders u = 0, W and v = 0, H; each test is the
    # signed distance (inside > 0) of the point to the plane
    inside = near
    for coord, slope in ((x, -k.cx / k.fx), (y, -k.cy / k.fy)):
        inside &= (coord - slope * z) / np.hypot(1.0, slope) > -margin
    for coord, slope in ((x, (k.width - k.cx) / k.fx), (y, (k.height - k.cy) / k.fy)):
        inside &= (slope * z - coord) / np.hypot(1.0, slope) > -margin
    return inside[mesh.faces].any(1)


class MeshRenderer:
    """Ray-casts one fixed mesh; build once, render many views (the BVH build is the costly part).

    ``faces``: optional (F,) bool mask of the faces to put in the ray-casting scene (e.g.
    :func:`frustum_faces` of the one view to render, which makes the build several times cheaper); the
    others are invisible to :meth:`cast`, :meth:`render` and :meth:`distance_to_surface`. Face ids in the
    results always index ``mesh.faces``.
    """

    def __init__(self, mesh: Mesh, faces: np.ndarray | None = None, uvs: np.ndarray | None = None,
                 texture: np.ndarray | None = None):
        from .._o3d import o3d, tensor

        self.mesh = mesh
        self.uvs, self.texture = uvs, texture
        """Optional (N, 2) per-vertex UVs (origin bottom left) and (R, R, 3) texture: colours are then sampled
        from the texture (bilinear) instead of interpolated from the vertex colours."""
        self.face_index = None if faces is None else np.flatnonzero(np.asarray(faces, bool))
        tri = mesh.faces if self.face_index is None else mesh.faces[self.face_index]
        self.n_scene_faces = len(tri)
        self._scene = o3d.t.geometry.RaycastingScene()
        if self.n_scene_faces:
            self._scene.add_triangles(
                tensor(np.ascontiguousarray(mesh.vertices, np.float32)),
                tensor(np.ascontiguousarray(tri, np.uint32)),
            )
        if self.n_scene_faces:  # open3d builds the BVH lazily at the first cast: build it here, where it is timed
            self.cast(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> dict:
        """Cast rays (n, 3) + (n, 3); returns open3d's result as numpy (t_hit in units of |direction|)."""
        rays = np.concatenate([origins, directions], axis=-1).astype(np.float32).reshape(-1, 6)
        if not self.n_scene_faces:
            n = len(rays)
            return {"t_hit": np.full(n, np.inf, np.float32), "primitive_ids": np.full(n, -1, np.int64),
                    "primitive_uvs": np.zeros((n, 2), np.float32)}
        from .._o3d import tensor

        out = self._scene.cast_rays(tensor(rays))
        ids = out["primitive_ids"].numpy().astype(np.int64)
        miss = ids == np.iinfo(np.uint32).max
        ids[miss] = -1
        if self.face_index is not None:
            ids[~miss] = self.face_index[ids[~miss]]
        return {"t_hit": out["t_hit"].numpy(), "primitive_ids": ids, "primitive_uvs": out["primitive_uvs"].numpy()}

    def render(self, view: View) -> Render:
        H, W = view.height, view.width
        c2w = view.camera_to_world
        dirs = camera_rays(view.intrinsics).reshape(-1, 3) @ c2w[:3, :3].T  # z-component 1 in camera frame
        origins = np.broadcast_to(c2w[:3, 3], dirs.shape)
        hit = self.cast(origins, dirs)
        t = hit["t_hit"]
        ids = hit["primitive_ids"]
        valid = np.isfinite(t) & (ids >= 0)
        depth = np.where(valid, t, 0).astype(np.float32)
        ids = np.where(valid, ids, -1)
        rgb = np.zeros((H * W, 3), np.float32)
        nearest = np.full(H * W, -1, np.int64)
        if valid.any() and self.texture is None:  # colour and nearest corner per pixel (compiled, the same bytes)
            from ._render_kernels import kernels

            uv = np.ascontiguousarray(hit["primitive_uvs"], np.float32)
            kernels().shade(ids, uv[:, 0], uv[:, 1], False, self.mesh.faces, self.mesh.colors, rgb, nearest)
        elif valid.any():  # sampled from the texture at the interpolated UVs
            from ..geometry import sample_texture

            if self.uvs is None or self.texture is None:  # (indexing None would raise this TypeError too)
                raise TypeError("MeshRenderer: a texture needs uvs")
            f = self.mesh.faces[ids[valid]]
            uv = hit["primitive_uvs"][valid]
            bary = np.stack([1 - uv[:, 0] - uv[:, 1], uv[:, 0], uv[:, 1]], -1).astype(np.float32)
            rgb[valid] = sample_texture(self.texture, np.einsum("nk,nkc->nc", bary, self.uvs[f].astype(np.float32)))
            nearest[valid] = f[np.arange(len(f)), bary.argmax(1)]
        return Render(
            rgb=np.clip(rgb, 0, 1).reshape(H, W, 3),
            depth=depth.reshape(H, W),
            mask=~valid.reshape(H, W),
            face_ids=ids.reshape(H, W),
            nearest_vertex=nearest.reshape(H, W),
        )

    def distance_to_surface(self, points: np.ndarray) -> np.ndarray:
        """(n,) unsigned distance in metres from points (n, 3) to the mesh (inf for an empty mesh)."""
        points = np.asarray(points, np.float32).reshape(-1, 3)
        if not self.n_scene_faces:
            return np.full(len(points), np.inf)
        from .._o3d import tensor

        return self._scene.compute_distance(tensor(points)).numpy()


def render(mesh: Mesh, view: View) -> Render:
    """Render one view of ``mesh`` (builds the ray-casting scene; use :class:`MeshRenderer` for many)."""
    return MeshRenderer(mesh).render(view)


# ---------------------------------------------------------------------------------------------------- raster
# A z-buffer rasteriser for the pipeline's frames: the mesh changes every frame (new faces, consensus moves
# vertices), so a BVH built per frame costs more than the frame's own work. Each face in view is tested at the
# pixel centres of its projected bounding box with the same ray-triangle test a ray caster makes (in the
# camera frame, rays (x, y, 1), so the ray parameter is the z-depth): the same picture as MeshRenderer up to
# float rounding and ties, at O(faces in view) with no structure to build. Kernels: text2room.method._render_kernels.


class RasterRenderer:
    """Renders views of a mesh that changes between frames (the pipeline's fused mesh), by z-buffer
    rasterisation with exact ray-triangle tests at the pixel centres (the same picture as
    :class:`MeshRenderer`, up to float rounding and ties), so that nothing is built per mesh.

    ``faces``: optional (F,) bool mask of the faces to render (e.g. the live faces); ``view``: if given, only
    the faces that may lie in its frustum (as :func:`frustum_faces`, with ``margin``) are kept, and
    :attr:`face_index` lists them, for the fusion step's candidates. Face ids in the results index
    ``mesh.faces``. :meth:`cast` and :meth:`distance_to_surface` (arbitrary rays) build a
    :class:`MeshRenderer` of the same faces on first use.
    """

    def __init__(self, mesh: Mesh, faces: np.ndarray | None = None, view: View | None = None, margin: float = 0.0):
        self.mesh = mesh
        self._cached = None  # (world_to_camera bytes, camera-frame vertices)
        self._raycaster = None
        use = np.ones(mesh.n_faces, bool) if faces is None else np.asarray(faces, bool)
        if view is not None and mesh.n_faces:
            # one pass over the vertices (camera frame, inside test) and one over the faces; only the kept
            # faces' corners get their camera-frame points, which is all that rendering and fusion read
            frustum_cull = kernels().frustum_cull
            E = np.ascontiguousarray(view.world_to_camera, np.float64)
            points = np.empty((mesh.n_vertices, 3))
            with PARALLEL_LOCK:
                index = frustum_cull(mesh.vertices, np.ascontiguousarray(E[:3, :3]), np.ascontiguousarray(E[:3, 3]),
                                     mesh.faces, use, _frustum_planes(view), float(margin), points,
                                     np.empty(mesh.n_vertices, np.bool_))
            self._cached = (view.world_to_camera.tobytes(), points)
        else:
            index = np.arange(mesh.n_faces) if faces is None else np.flatnonzero(use)
        self.face_index = index
        self.n_scene_faces = len(index)

    def camera_points(self, view: View) -> np.ndarray:
        """(N, 3) float64 the mesh's vertices in ``view``'s camera frame (cached for the last pose; whoever moves
        vertices of the mesh must update it or make a new renderer). For the ``view`` the renderer was culled
        to, only the rows of the corners of :attr:`face_index`'s faces are set (the others are undefined)."""
        key = view.world_to_camera.tobytes()
        if self._cached is None or self._cached[0] != key:
            to_camera_f64 = kernels().to_camera
            E = np.ascontiguousarray(view.world_to_camera, np.float64)
            with PARALLEL_LOCK:
                points = to_camera_f64(self.mesh.vertices, np.ascontiguousarray(E[:3, :3]),
                                       np.ascontiguousarray(E[:3, 3]))
            self._cached = (key, points)
        return self._cached[1]

    def render(self, view: View) -> Render:
        H, W = view.height, view.width
        zbuf = np.full(H * W, np.inf)
        fid = np.full(H * W, -1, np.int64)
        bu = np.zeros(H * W)
        bv = np.zeros(H * W)
        if self.n_scene_faces:
            rasterize = kernels().rasterize
            k = view.intrinsics
            points = self.camera_points(view)
            with PARALLEL_LOCK:
                rasterize(points, self.mesh.faces, self.face_index, float(k.fx), float(k.fy), float(k.cx),
                          float(k.cy), W, H, zbuf, fid, bu, bv)
        valid = fid >= 0
        depth = np.where(valid, zbuf, 0).astype(np.float32)
        rgb = np.zeros((H * W, 3), np.float32)
        nearest = np.full(H * W, -1, np.int64)
        if self.n_scene_faces:  # colour and nearest corner per pixel, as MeshRenderer.render computes them
            kernels().shade(fid, bu, bv, True, self.mesh.faces, self.mesh.colors, rgb, nearest)
        return Render(rgb=rgb.reshape(H, W, 3), depth=depth.reshape(H, W), mask=~valid.reshape(H, W),
                      face_ids=fid.reshape(H, W), nearest_vertex=nearest.reshape(H, W))

    def _rays(self) -> MeshRenderer:
        if self._raycaster is None:
            keep = np.zeros(self.mesh.n_faces, bool)
            keep[self.face_index] = True
            self._raycaster = MeshRenderer(self.mesh, keep)
        return self._raycaster

    def cast(self, origins: np.ndarray, directions: np.ndarray) -> dict:
        """As :meth:`MeshRenderer.cast`: a few rays (up to 16) are tested against every face, more build a
        ray-casting scene of the same faces on first use."""
        origins = np.asarray(origins, np.float64).reshape(-1, 3)
        directions = np.asarray(directions, np.float64).reshape(-1, 3)
        if len(origins) > 16 or self._raycaster is not None:
            return self._rays().cast(origins, directions)
        n = len(origins)
        t_hit, ids, uvs = np.full(n, np.inf), np.full(n, -1, np.int64), np.zeros((n, 2))
        kernels().cast_brute(self.mesh.vertices, self.mesh.faces, self.face_index, np.ascontiguousarray(origins),
                             np.ascontiguousarray(directions), t_hit, ids, uvs)
        return {"t_hit": t_hit.astype(np.float32), "primitive_ids": ids, "primitive_uvs": uvs.astype(np.float32)}

    def distance_to_surface(self, points: np.ndarray) -> np.ndarray:
        return self._rays().distance_to_surface(points)


def _frustum_planes(view: View) -> np.ndarray:
    """(4, 3) unit normals (inside > 0) of the planes through the camera centre and the image borders, in
    the camera frame."""
    k = view.intrinsics
    planes = []
    for axis, slope, sign in ((0, -k.cx / k.fx, 1), (1, -k.cy / k.fy, 1), (0, (k.width - k.cx) / k.fx, -1),
                              (1, (k.height - k.cy) / k.fy, -1)):
        n = np.zeros(3)
        n[axis], n[2] = sign, -sign * slope
        planes.append(n / np.hypot(1.0, slope))
    return np.array(planes)
