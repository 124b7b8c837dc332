"""Plain-array geometry of triangles and floor polygons, in the style of trimesh's ``triangles.py``.

Triangles are (F, 3, 3) float64 corners (``vertices[faces]``), in whatever frame the vertices are (metres);
polygons are (K, 2) corners in the world's floor plane (x, z), in order. Every function is vectorised and
returns plain arrays; the mesh, fusion, postprocess, evaluation and synthetic-room modules all use these.
"""

from __future__ import annotations

import numpy as np


def triangles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3, 3) float64 corners of ``faces`` (F, 3) indexing ``vertices`` (N, 3)."""
    return vertices[faces].astype(np.float64)


def face_crosses(tri: np.ndarray) -> np.ndarray:
    """(F, 3) ``(b - a) x (c - a)`` of triangles (a, b, c): the normal by the right-hand rule, of length
    twice the area."""
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def face_areas(tri: np.ndarray) -> np.ndarray:
    """(F,) triangle areas (square metres for metre corners)."""
    return 0.5 * np.linalg.norm(face_crosses(tri), axis=1)


def face_normals(tri: np.ndarray) -> np.ndarray:
    """(F, 3) unit normals by the right-hand rule; zero for degenerate triangles."""
    n = face_crosses(tri)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def edge_lengths(tri: np.ndarray) -> np.ndarray:
    """(F, 3) lengths of the edges a-b, b-c and c-a."""
    return np.linalg.norm(tri - np.roll(tri, -1, axis=1), axis=-1)


def inside_polygon(xz: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(n,) True where points (n, 2) in (x, z) lie inside the polygon (K, 2) (even-odd rule)."""
    xz = np.asarray(xz, float).reshape(-1, 2)
    x, z = xz[:, 0], xz[:, 1]
    inside = np.zeros(len(xz), bool)
    for (x1, z1), (x2, z2) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        if z1 == z2:
            continue
        cross = (z1 > z) != (z2 > z)
        xint = x1 + (z - z1) * (x2 - x1) / (z2 - z1)
        inside ^= cross & (x < xint)
    return inside


def polygon_distance(xz: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(n,) distance of points (n, 2) in (x, z) to the nearest edge of the polygon (K, 2), inside or out."""
    xz = np.asarray(xz, float).reshape(-1, 2)
    best = np.full(len(xz), np.inf)
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        ab = b - a
        t = np.clip(((xz - a) @ ab) / max(float(ab @ ab), 1e-12), 0, 1)
        best = np.minimum(best, np.linalg.norm(xz - (a + t[:, None] * ab), axis=1))
    return best


def sample_texture(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples (n, 3) of ``texture`` at ``uv`` (n, 2), origin bottom left, clamped at the borders."""
    H, W = texture.shape[:2]
    x = np.clip(np.asarray(uv[:, 0], np.float64) * W - 0.5, 0, W - 1)
    y = np.clip((1.0 - np.asarray(uv[:, 1], np.float64)) * H - 0.5, 0, H - 1)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    x1, y1 = np.minimum(x0 + 1, W - 1), np.minimum(y0 + 1, H - 1)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    top = texture[y0, x0] * (1 - fx) + texture[y0, x1] * fx
    bottom = texture[y1, x0] * (1 - fx) + texture[y1, x1] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


def jump_adjacent(values: np.ndarray, threshold: float) -> np.ndarray:
    """(H, W) bool: the pixels of which a 4-neighbour differs from it by more than ``threshold`` in ``values``
    (both sides of each jump are marked; a NaN on either side is no jump)."""
    jump = np.zeros(values.shape, bool)
    with np.errstate(invalid="ignore"):  # NaN - x: no jump (a comparison with NaN is False)
        dx = np.abs(np.diff(values, axis=1)) > threshold
        dy = np.abs(np.diff(values, axis=0)) > threshold
    jump[:, 1:] |= dx
    jump[:, :-1] |= dx
    jump[1:, :] |= dy
    jump[:-1, :] |= dy
    return jump


def camera_normals(points: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit normals of an image's camera-frame points (H, W, 3) (OpenCV camera: x right, y down, z
    forward), by central differences between neighbouring pixels, pointing towards the camera."""
    n = -np.cross(np.gradient(points, axis=1), np.gradient(points, axis=0))
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    return n
