"""Pinhole cameras and poses: the one camera convention of text2room.

Conventions (used by every function in the package that takes a pose):

* **World frame**: right-handed, metres, **+y is up** (the floor is a plane y = const).
* **Camera frame**: OpenCV — +x right, +y down, +z forward (the camera looks along +z).
* **Pose**: a 4x4 ``world_to_camera`` matrix ``E`` with ``X_cam = E @ X_world`` (homogeneous).
  Its inverse is ``camera_to_world``. The paper's ``E_t`` is this matrix.
* **Pixels**: pixel ``(row i, column j)`` has its centre at image coordinates ``(u, v) = (j + 0.5, i + 0.5)``;
  ``K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` maps camera points to ``(u, v)``.
* **Depth**: z-depth in metres (distance along the optical axis, not along the ray). ``0`` means unknown.

``opencv_to_opengl`` / ``opengl_to_opencv`` convert camera-to-world matrices to and from the OpenGL /
nerfstudio / Blender convention (+x right, +y up, camera looks along -z).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OPENCV_TO_OPENGL = np.diag([1.0, -1.0, -1.0, 1.0])
WORLD_UP = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height`` pixels."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fov(cls, fov_deg: float = 55.0, width: int = 512, height: int = 512) -> Intrinsics:
        """Intrinsics with horizontal field of view ``fov_deg`` (degrees) and square pixels."""
        if not 1.0 < fov_deg < 179.0:
            raise ValueError(f"field of view must be between 1 and 179 degrees, got {fov_deg}")
        if width < 2 or height < 2:
            raise ValueError(f"image size must be at least 2x2, got {width}x{height}")
        f = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
        return cls(f, f, width / 2.0, height / 2.0, int(width), int(height))

    @property
    def matrix(self) -> np.ndarray:
        """(3, 3) float64 K."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same camera at another resolution."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, self.cx * sx, self.cy * sy, int(width), int(height))

    @property
    def fov_deg(self) -> float:
        return math.degrees(2 * math.atan(0.5 * self.width / self.fx))


@dataclass(frozen=True)
class View:
    """A camera: intrinsics plus a 4x4 ``world_to_camera`` pose (OpenCV camera frame)."""

    intrinsics: Intrinsics
    world_to_camera: np.ndarray

    def __post_init__(self):
        E = np.asarray(self.world_to_camera, dtype=np.float64)
        if E.shape != (4, 4):
            raise ValueError(f"world_to_camera must be 4x4, got {E.shape}")
        object.__setattr__(self, "world_to_camera", E)

    @property
    def camera_to_world(self) -> np.ndarray:
        return invert_pose(self.world_to_camera)

    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in world coordinates."""
        return camera_center(self.world_to_camera)

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit look-at direction (camera +z) in world coordinates."""
        return self.camera_to_world[:3, 2].copy()

    @property
    def width(self) -> int:
        return self.intrinsics.width

    @property
    def height(self) -> int:
        return self.intrinsics.height


def invert_pose(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform (rotation + translation)."""
    T = np.asarray(T, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def camera_center(world_to_camera: np.ndarray) -> np.ndarray:
    """(3,) camera centre ``-R^T t`` of a world-to-camera pose."""
    E = np.asarray(world_to_camera, dtype=np.float64)
    return -E[:3, :3].T @ E[:3, 3]


def look_at(eye, target, up=WORLD_UP) -> np.ndarray:
    """World-to-camera pose (OpenCV frame) of a camera at ``eye`` looking at ``target``.

    ``up`` is the world direction that appears upward in the image (camera -y).
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    n = np.linalg.norm(z)
    if n < 1e-12:
        raise ValueError("look_at: eye and target coincide")
    z /= n
    x = np.cross(z, np.asarray(up, dtype=np.float64))  # right = forward x up
    if np.linalg.norm(x) < 1e-9:  # looking straight along up: pick any horizontal x
        x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2], c2w[:3, 3] = x, y, z, eye
    return invert_pose(c2w)


def pose_from_yaw_pitch(position, yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """World-to-camera pose at ``position`` with heading ``yaw_deg`` and elevation ``pitch_deg``.

    Yaw 0 looks along world -z; positive yaw turns left (counter-clockwise seen from above, about +y).
    Positive pitch looks up. Pitch is clamped to (-89.9, 89.9) degrees.
    """
    yaw, pitch = math.radians(yaw_deg), math.radians(float(np.clip(pitch_deg, -89.9, 89.9)))
    direction = np.array([-math.sin(yaw) * math.cos(pitch), math.sin(pitch), -math.cos(yaw) * math.cos(pitch)])
    position = np.asarray(position, dtype=np.float64)
    return look_at(position, position + direction)


def yaw_pitch_of(world_to_camera: np.ndarray) -> tuple[float, float]:
    """Inverse of :func:`pose_from_yaw_pitch`'s angles: (yaw, pitch) in degrees of a pose's look direction."""
    d = invert_pose(world_to_camera)[:3, 2]
    pitch = math.degrees(math.asin(float(np.clip(d[1], -1, 1))))
    yaw = math.degrees(math.atan2(-d[0], -d[2]))
    return yaw, pitch


def pixel_grid(intrinsics: Intrinsics, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) float64 arrays ``u, v`` of pixel-centre image coordinates; with ``stride`` k, of every k-th pixel
    of each row and column from ``k // 2`` (the pixels ``image[k // 2::k, k // 2::k]``)."""
    k = int(stride)
    j = np.arange(k // 2, intrinsics.width, k) + 0.5
    i = np.arange(k // 2, intrinsics.height, k) + 0.5
    return np.meshgrid(j, i)


def camera_rays(intrinsics: Intrinsics, stride: int = 1) -> np.ndarray:
    """(H, W, 3) float64 camera-frame ray directions ``K^-1 (u, v, 1)`` with z = 1 (``stride``: of the pixels
    :func:`pixel_grid` takes).

    Scaling a ray by the z-depth gives the camera-frame point.
    """
    u, v = pixel_grid(intrinsics, stride)
    return np.stack([(u - intrinsics.cx) / intrinsics.fx, (v - intrinsics.cy) / intrinsics.fy, np.ones_like(u)], -1)


def unproject(depth: np.ndarray, view: View) -> np.ndarray:
    """Back-project a z-depth map (H, W) in metres to world points (H, W, 3) — the paper's Eq. (5)."""
    depth = np.asarray(depth, dtype=np.float64)
    if depth.shape != (view.height, view.width):
        raise ValueError(f"depth shape {depth.shape} does not match the view ({view.height}, {view.width})")
    pts_cam = camera_rays(view.intrinsics) * depth[..., None]
    c2w = view.camera_to_world
    return pts_cam @ c2w[:3, :3].T + c2w[:3, 3]


def unproject_parts(depth: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
    """:func:`unproject` in two parts: the (H, W, 3) float64 camera-frame points rotated into the world frame
    and the (3,) translation; their sum (float64, ``parts[0] + parts[1]``) is :func:`unproject`'s result bit for
    bit. For compiled loops that add the translation where they read a point (the camera-frame points come
    from one, the rotation is :func:`unproject`'s own matrix product)."""
    from ._camera_kernels import kernels

    depth = np.ascontiguousarray(depth, dtype=np.float64)
    if depth.shape != (view.height, view.width):
        raise ValueError(f"depth shape {depth.shape} does not match the view ({view.height}, {view.width})")
    k = view.intrinsics
    pts_cam = np.empty(depth.shape + (3,))  # (allocated as camera_rays(K) * depth[..., None] is)
    kernels().camera_grid(depth, float(k.fx), float(k.fy), float(k.cx), float(k.cy), pts_cam)
    c2w = view.camera_to_world
    return pts_cam @ c2w[:3, :3].T, c2w[:3, 3]


def to_camera(points: np.ndarray, view: View) -> np.ndarray:
    """World points (..., 3) -> the same points (..., 3) float64 in the view's camera frame (OpenCV)."""
    E = view.world_to_camera
    return np.asarray(points, dtype=np.float64) @ E[:3, :3].T + E[:3, 3]


def project(points: np.ndarray, view: View) -> tuple[np.ndarray, np.ndarray]:
    """Project world points (..., 3) to image coordinates (..., 2) ``(u, v)`` and z-depth (...)."""
    cam = to_camera(points, view)
    z = cam[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = view.intrinsics.fx * cam[..., 0] / z + view.intrinsics.cx
        v = view.intrinsics.fy * cam[..., 1] / z + view.intrinsics.cy
    return np.stack([u, v], -1), z


def opencv_to_opengl(camera_to_world: np.ndarray) -> np.ndarray:
    """OpenCV camera-to-world (4, 4) -> OpenGL/nerfstudio camera-to-world (camera looks along -z, +y up)."""
    return np.asarray(camera_to_world, dtype=np.float64) @ OPENCV_TO_OPENGL


def opengl_to_opencv(camera_to_world: np.ndarray) -> np.ndarray:
    """Inverse of :func:`opencv_to_opengl`."""
    return np.asarray(camera_to_world, dtype=np.float64) @ OPENCV_TO_OPENGL
