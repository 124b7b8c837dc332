"""A textured, lighter copy of the final mesh: decimate, UV-unwrap (xatlas), bake a colour texture from the
full-resolution mesh, write GLB (or OBJ + MTL + texture).

Conventions: UVs in [0, 1] with the origin at the bottom left of the image (OpenGL / trimesh; glTF's
top-left origin is trimesh's business when it writes the file), texture (R, R, 3) float RGB in [0, 1] with row
0 at the top. Metres, +y up, as glTF expects.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from .._files import atomic_path
from ..errors import Text2RoomError
from ..mesh import Mesh


@dataclass
class TexturedMesh:
    vertices: np.ndarray
    """(N, 3) float32 metres."""
    faces: np.ndarray
    """(M, 3) int64."""
    uvs: np.ndarray
    """(N, 2) float32 in [0, 1], origin bottom left."""
    texture: np.ndarray
    """(R, R, 3) float32 RGB in [0, 1], row 0 at the top."""

    @property
    def n_faces(self) -> int:
        return len(self.faces)


def unwrap(mesh: Mesh, resolution: int = 4096, padding: int = 2, chunk_faces: int = 2_500
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """xatlas charts packed into one ``resolution``² atlas. Returns (vertices (N', 3), faces (M, 3), uvs (N', 2))
    with vertices split along the chart seams; uvs with the origin at the bottom left.

    The mesh goes to xatlas in spatial chunks of about ``chunk_faces`` faces (faces sorted along a Morton
    curve of their centroids), one xatlas mesh each, packed into the same atlas: xatlas grows the charts of
    one connected mesh on one thread in time that grows much faster than the face count (one mesh of 5k, 20k
    and 40k faces of the default run's final surface: 0.19 s, 5.7 s and 50 s; a 300k-face room took over 20
    minutes), while chunks are charted in parallel, each quickly. A chunk border is one more seam. (The whole
    unwrap of that surface decimated to 300k faces: 40 s in chunks of 20k faces, 20 s of 5k, 19 s of 2.5k,
    the rest being xatlas' packing of ~32k charts; of a ``--fast`` surface's 20k faces: 1.1, 0.7 and 0.5 s
    in chunks of 5k, 2.5k and 1k faces.)"""
    import xatlas

    order = _morton_order(mesh.vertices[mesh.faces].mean(axis=1))
    n_chunks = max(1, int(np.ceil(mesh.n_faces / chunk_faces)))
    atlas = xatlas.Atlas()
    chunk_vertices = []  # per chunk: the mesh vertices it uses
    for face_ids in np.array_split(order, n_chunks):
        used, local = np.unique(mesh.faces[face_ids], return_inverse=True)
        atlas.add_mesh(np.ascontiguousarray(mesh.vertices[used], np.float32),
                       np.ascontiguousarray(local.reshape(-1, 3), np.uint32))
        chunk_vertices.append(used)
    charts = xatlas.ChartOptions()
    charts.max_iterations = 1
    pack = xatlas.PackOptions()
    pack.resolution = int(resolution)
    pack.padding = int(padding)
    pack.blockAlign = True
    pack.rotate_charts = False
    atlas.generate(charts, pack)
    vertices, faces, uvs, offset = [], [], [], 0
    for k, used in enumerate(chunk_vertices):
        vmap, f, uv = atlas[k]
        vertices.append(mesh.vertices[used][vmap])
        faces.append(f.astype(np.int64) + offset)
        uvs.append(uv)
        offset += len(vmap)
    return (np.concatenate(vertices).astype(np.float32), np.concatenate(faces), np.concatenate(uvs).astype(np.float32))


def _morton_order(points: np.ndarray, bits: int = 10) -> np.ndarray:
    """Indices that sort ``points`` (n, 3) along a Z-order curve (nearby points, nearby indices)."""
    lo, hi = points.min(0), points.max(0)
    q = ((points - lo) / np.maximum(hi - lo, 1e-9) * (2**bits - 1)).astype(np.uint64)
    code = np.zeros(len(points), np.uint64)
    for b in range(bits):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(b)) & np.uint64(1)) << np.uint64(3 * b + axis)
    return np.argsort(code, kind="stable")


def bake_texture(vertices: np.ndarray, faces: np.ndarray, uvs: np.ndarray, source: Mesh, resolution: int) -> np.ndarray:
    """Colour every texel of a UV-mapped mesh from the nearest point of ``source`` (the full-resolution,
    vertex-coloured mesh); texels outside every chart take the colour of the nearest texel inside one (so
    bilinear filtering and mipmaps do not bleed black into the seams). Returns (R, R, 3) float32.

    Which face covers a texel centre, and where, is a compiled rasterisation of the UV layout
    (``_texture_kernels.uv_raster``); the nearest points are open3d's (Embree), in blocks of 4M texels."""
    from .._numba import PARALLEL_LOCK
    from .._o3d import o3d, tensor
    from ._texture_kernels import kernels

    R = int(resolution)
    k = kernels()
    P = np.ascontiguousarray(uvs, np.float64) * R
    faces = np.ascontiguousarray(faces, np.int64)
    src_faces = np.ascontiguousarray(source.faces, np.int64)
    scene = None  # the full-resolution mesh, for closest points (built at the first texel inside a chart)
    texture = np.zeros((R * R, 3), np.float32)
    inside = np.zeros(R * R, bool)
    step = max(1, (1 << 22) // R)  # rows per block: about 4M texels
    for r0 in range(0, R, step):
        n = (min(R, r0 + step) - r0) * R
        # 1. which triangle covers each texel centre, and the centre's barycentric weights there
        face_of = np.full(n, -1, np.int64)
        bary = np.zeros((n, 3))
        k.uv_raster(P, faces, R, r0, face_of, bary)
        hit = np.flatnonzero(face_of >= 0)
        inside[r0 * R + hit] = True
        if not len(hit):
            continue
        # 2. the texel's point on the mesh; 3. its colour: the nearest point of the full-resolution mesh,
        # colours interpolated there
        points = np.empty((len(hit), 3), np.float32)
        with PARALLEL_LOCK:
            k.texel_points(vertices, faces, face_of, bary, hit, points)
        del face_of, bary
        if scene is None:
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(tensor(np.ascontiguousarray(source.vertices, np.float32)),
                                tensor(np.ascontiguousarray(source.faces, np.uint32)))
        near = scene.compute_closest_points(tensor(points))
        with PARALLEL_LOCK:
            k.texel_colors(source.colors, src_faces, near["primitive_ids"].numpy(), near["primitive_uvs"].numpy(),
                           r0 * R + hit, texture)
        del near, points
    scene = None  # (freed before the fill)
    if inside.any() and not inside.all():  # each texel outside the charts: a nearest texel inside one
        # (OpenCV's 5x5-mask distance transform: within a few texels of the exact nearest, far from the charts)
        import cv2

        _, found = cv2.distanceTransformWithLabels((~inside).reshape(R, R).astype(np.uint8), cv2.DIST_L2, 5,
                                                   labelType=cv2.DIST_LABEL_PIXEL)
        # (labels count the inside texels, in order, from 1)
        with PARALLEL_LOCK:
            k.fill_outside(texture, inside, np.asarray(found, np.int32).ravel(), np.flatnonzero(inside))
    np.clip(texture, 0, 1, out=texture)
    return texture.reshape(R, R, 3)


def simplify(mesh: Mesh, max_faces: int) -> Mesh:
    """Quadric decimation to about ``max_faces`` faces (fast-simplification, Garland-Heckbert quadrics as in
    Sven Forstmann's Fast-Quadric-Mesh-Simplification): on the default run's 2.4M-face mesh about 10x faster
    than open3d's, with a lower geometric error; it may leave a few non-manifold edges, which a textured
    export does not mind (its UV seams split the vertices anyway). Colours are not kept (the texture is
    baked from the full mesh)."""
    import fast_simplification

    if max_faces >= mesh.n_faces:
        return mesh
    # (its annotations: float64 points only, and a 2- or 3-tuple whatever return_collapses is)
    v, f = fast_simplification.simplify(np.ascontiguousarray(mesh.vertices, np.float32),  # pyright: ignore[reportArgumentType, reportAssignmentType]
                                        np.ascontiguousarray(mesh.faces, np.int32), target_count=int(max_faces))
    return Mesh(v, np.full((len(v), 3), 0.5, np.float32), f)


def textured_mesh(mesh: Mesh, max_faces: int = 300_000, resolution: int = 4096,
                  timings: dict | None = None) -> TexturedMesh:
    """The final mesh decimated to ``max_faces`` (:func:`simplify`), unwrapped, its texture baked from
    ``mesh`` itself at full resolution. ``timings``: if given, gets the seconds of each step (``simplify``,
    ``unwrap``, ``bake``)."""
    if mesh.n_faces == 0:
        raise Text2RoomError("cannot texture an empty mesh")
    t = timings if timings is not None else {}
    t0 = time.perf_counter()
    low = simplify(mesh, max_faces)
    t["simplify"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    vertices, faces, uvs = unwrap(low, resolution)
    t["unwrap"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    texture = bake_texture(vertices, faces, uvs, mesh, resolution)
    t["bake"] = time.perf_counter() - t0
    return TexturedMesh(vertices, faces, uvs, texture)


def _image(texture: np.ndarray):
    from PIL import Image

    return Image.fromarray((np.clip(texture, 0, 1) * 255).round().astype(np.uint8))


def _trimesh(tm: TexturedMesh, image_format: str):
    import trimesh
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    img = _image(tm.texture)
    img.format = image_format.upper()  # trimesh embeds the image in this format
    material = PBRMaterial(baseColorTexture=img, metallicFactor=0.0, roughnessFactor=1.0, doubleSided=False)
    return trimesh.Trimesh(tm.vertices, tm.faces, visual=TextureVisuals(uv=tm.uvs, material=material), process=False)


def write_glb(tm: TexturedMesh, path: str | Path, image_format: str = "jpeg") -> Path:
    """Binary glTF 2.0: one mesh, one unlit-looking PBR material (metallic 0, roughness 1) with the colour
    texture embedded as JPEG (default) or PNG."""
    if image_format not in ("jpeg", "png"):
        raise Text2RoomError(f"texture format must be jpeg or png, got {image_format!r}")
    data = cast(bytes, _trimesh(tm, image_format).export(file_type="glb", include_normals=False))
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_obj(tm: TexturedMesh, path: str | Path, image_format: str = "png") -> Path:
    """OBJ + MTL + texture image beside it (``<stem>.mtl``, ``<stem>_texture.png|jpg``)."""
    path = Path(path)
    ext = "jpg" if image_format == "jpeg" else "png"
    tex_name = f"{path.stem}_texture.{ext}"
    mtl_name = f"{path.stem}.mtl"
    lines = [f"mtllib {mtl_name}", "usemtl room"]
    v = "\n".join(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in tm.vertices)
    vt = "\n".join(f"vt {u:.6f} {w:.6f}" for u, w in tm.uvs)
    f = "\n".join(f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in (tm.faces + 1))
    with atomic_path(path.parent / tex_name) as tmp:
        _image(tm.texture).save(tmp, format=image_format.upper())
    with atomic_path(path.parent / mtl_name) as tmp:
        tmp.write_text(f"newmtl room\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nillum 1\nmap_Kd {tex_name}\n")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines + [v, vt, f]) + "\n")
    return path


def read_glb(path: str | Path) -> TexturedMesh:
    """Read a GLB written by :func:`write_glb` back (trimesh), texture included."""
    import trimesh

    scene: Any = trimesh.load(str(path), process=False)  # a Scene, or a Trimesh
    geom = scene.dump(concatenate=True) if hasattr(scene, "dump") else scene
    mat = geom.visual.material
    img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
    if img is None:
        raise Text2RoomError(f"{path} has no colour texture")
    tex = np.asarray(img.convert("RGB"), np.float32) / 255.0
    return TexturedMesh(np.asarray(geom.vertices, np.float32), np.asarray(geom.faces, np.int64),
                        np.asarray(geom.visual.uv, np.float32), tex)
