"""Random cameras inside a room, renders from them and the hole ratio.

Positions come from a free-space sampler ``sample_free_points(n, rng) -> (n, 3)`` (world metres); views are
:class:`text2room.camera.View` (see :mod:`text2room.camera` for the convention).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..camera import Intrinsics, View, pose_from_yaw_pitch
from ..geometry import inside_polygon, polygon_distance
from ..mesh import Mesh
from ..method.render import MeshRenderer, Render
from .geometry import _Surface


def room_free_point_sampler(floor_y: float, ceiling_y: float, footprint, margin: float = 0.3,
                            ceiling_planes=None, columns=()) -> Callable[[int, np.random.Generator], np.ndarray]:
    """``sample_free_points(n, rng) -> (n, 3)`` for a room given as a floor polygon ``footprint``
    [[x, z], ...] between heights ``floor_y`` and ``ceiling_y``: uniform inside, at least ``margin`` metres
    from the walls, floor and ceiling.

    A ceiling that is not flat: ``ceiling_planes`` [[a, b, c], ...], the ceiling at (x, z) being the lowest
    a x + b z + c (``ceiling_y`` its highest point); ``columns`` [{"center": [x, z], "radius": r}, ...] are
    round columns from floor to ceiling, kept ``margin`` away from too."""
    planes = None if ceiling_planes is None else np.asarray(ceiling_planes, np.float64).reshape(-1, 3)
    cols = [(np.asarray(c["center"], np.float64), float(c["radius"])) for c in columns]
    poly = np.asarray(footprint, np.float64).reshape(-1, 2)
    if len(poly) < 3:
        raise ValueError(f"room footprint needs at least 3 corners, got {len(poly)}")
    y0, y1 = float(floor_y) + margin, float(ceiling_y) - margin
    if not y0 < y1:
        raise ValueError(f"room from y={floor_y} to y={ceiling_y} has no room for a {margin} m margin")
    lo, hi = poly.min(0), poly.max(0)

    def sample_free_points(n: int, rng: np.random.Generator) -> np.ndarray:
        out, have = [], 0
        for _ in range(200):
            xz = lo + rng.random((max(4 * n, 64), 2)) * (hi - lo)
            xz = xz[inside_polygon(xz, poly)]
            xz = xz[polygon_distance(xz, poly) > margin]
            y = rng.uniform(y0, y1, len(xz))
            keep = np.ones(len(xz), bool)
            if planes is not None:
                keep &= y <= (xz @ planes[:, :2].T + planes[:, 2]).min(1) - margin
            for c, r in cols:
                keep &= np.linalg.norm(xz - c, axis=1) > r + margin
            xz, y = xz[keep], y[keep]
            out.append(np.stack([xz[:, 0], y, xz[:, 1]], -1))
            have += len(xz)
            if have >= n:
                break
        pts = np.concatenate(out)
        if len(pts) < n:
            raise ValueError(f"room footprint leaves no space {margin} m away from its walls")
        return pts[:n]

    return sample_free_points


def room_sampler(room, margin: float = 0.3) -> Callable[[int, np.random.Generator], np.ndarray]:
    """:func:`room_free_point_sampler` for a room dict (``run.json``'s "room": ``floor_y``, ``ceiling_y``,
    ``footprint`` and, when the ceiling is not flat or the room has columns, ``ceiling_planes`` and
    ``columns``) or a :class:`~text2room.synthetic.SyntheticRoom`."""
    if not isinstance(room, dict):
        room = room.shell_info()
    return room_free_point_sampler(room["floor_y"], room["ceiling_y"], room["footprint"], margin=margin,
                                   ceiling_planes=room.get("ceiling_planes"), columns=room.get("columns") or ())


def bounding_box_sampler(mesh: Mesh, shrink: float = 0.2) -> Callable[[int, np.random.Generator], np.ndarray]:
    """``sample_free_points(n, rng)``: uniform in the mesh's bounding box scaled by ``1 - shrink`` about its
    centre (``shrink`` = 0.2 removes 10 % of each extent on either side)."""
    b = mesh.bounds().astype(np.float64)
    mid, half = 0.5 * (b[0] + b[1]), 0.5 * (b[1] - b[0]) * (1 - shrink)

    def sample_free_points(n: int, rng: np.random.Generator) -> np.ndarray:
        return mid - half + rng.random((n, 3)) * 2 * half

    return sample_free_points


def random_views_inside(room_or_sampler, n: int = 60, intrinsics: Intrinsics | None = None, seed: int = 0, *,
                        pitch_range: tuple[float, float] = (-30.0, 30.0), avoid: Mesh | None = None,
                        min_distance: float = 0.3, shrink: float = 0.2) -> list[View]:
    """``n`` random cameras inside a room, with yaw uniform in [0, 360) and pitch uniform in ``pitch_range``
    degrees (:func:`text2room.camera.pose_from_yaw_pitch`).

    ``room_or_sampler`` gives the positions:

    * a callable ``sample_free_points(n, rng) -> (n, 3)``, or an object with such a method;
    * a room dict ``{"floor_y", "ceiling_y", "footprint": [[x, z], ...]}``, optionally with ``ceiling_planes``
      and ``columns`` (:func:`room_sampler`);
    * a :class:`Mesh` (a plain reference mesh): uniform in its bounding box shrunk by ``shrink`` (20 %),
      kept only if farther than ``min_distance`` (0.3 m) from its surface.

    Positions closer than ``min_distance`` to ``avoid`` (a mesh) are rejected as well.
    ``intrinsics`` default to 256 x 256 pixels with a 55° field of view.
    """
    rng = np.random.default_rng(seed)
    intrinsics = intrinsics or Intrinsics.from_fov(55.0, 256, 256)
    if isinstance(room_or_sampler, Mesh):
        avoid = avoid if avoid is not None else room_or_sampler
        sampler = bounding_box_sampler(room_or_sampler, shrink)
    elif isinstance(room_or_sampler, dict):
        missing = {"floor_y", "ceiling_y", "footprint"} - set(room_or_sampler)
        if missing:
            raise ValueError(f"room description lacks {', '.join(sorted(missing))}")
        sampler = room_sampler(room_or_sampler, margin=min_distance)
    elif hasattr(room_or_sampler, "sample_free_points"):
        sampler = room_or_sampler.sample_free_points
    elif callable(room_or_sampler):
        sampler = room_or_sampler
    else:
        raise TypeError("random_views_inside needs a sample_free_points callable, a room dict or a Mesh, "
                        f"got {type(room_or_sampler).__name__}")
    surface = None
    if avoid is not None and avoid.n_faces:
        b = avoid.bounds()
        surface = _Surface(avoid, 0.5 * (b[0] + b[1]))
    found, have = [], 0
    for _ in range(100):
        pts = np.asarray(sampler(max(2 * (n - have), 16), rng), np.float64).reshape(-1, 3)
        if surface is not None:
            pts = pts[surface.distance(pts) > min_distance]
        found.append(pts)
        have += len(pts)
        if have >= n:
            break
    pts = np.concatenate(found)[:n]
    if len(pts) < n:
        raise ValueError(f"found only {len(pts)} of {n} camera positions at least {min_distance} m from the surface")
    yaw = rng.uniform(0.0, 360.0, n)
    pitch = rng.uniform(pitch_range[0], pitch_range[1], n)
    return [View(intrinsics, pose_from_yaw_pitch(p, y, a)) for p, y, a in zip(pts, yaw, pitch, strict=True)]


def _renderer(mesh_or_renderer) -> MeshRenderer:
    return mesh_or_renderer if isinstance(mesh_or_renderer, MeshRenderer) else MeshRenderer(mesh_or_renderer)


def render_views(mesh_or_renderer, views: Sequence[View]) -> list[Render]:
    r = _renderer(mesh_or_renderer)
    return [r.render(v) for v in views]


def hole_ratio(mesh_or_renderer, views: Sequence[View], renders: Sequence[Render] | None = None) -> float:
    """Fraction of pixels, over all ``views``, whose ray hits no surface. Pass ``renders`` to reuse them."""
    renders = renders if renders is not None else render_views(mesh_or_renderer, views)
    if not len(renders):
        raise ValueError("hole_ratio needs at least one view")
    return float(np.mean([r.mask.mean() for r in renders]))
