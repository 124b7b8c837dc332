"""Writing results: PLY meshes, frame images, poses, nerfstudio ``transforms.json``; reading meshes and depth back.

Every file is written to a temporary name beside its target and renamed into place, so a run that dies
never leaves a half-written file where a finished one belongs.
"""

from __future__ import annotations

import json
import os
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import cast

import cv2
import numpy as np

# the atomic write lives in the bottom module _files (texture.py and video.py import it there); re-exported
from .._files import FILE_MODE as FILE_MODE
from .._files import atomic_path as atomic_path
from ..camera import View, opencv_to_opengl
from ..errors import Text2RoomError, error_line
from ..mesh import Mesh


def write_json(data, path: str | Path) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2))
    return Path(path)


_PLY_VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
                        ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")])
_PLY_FACE = np.dtype([("n", "u1"), ("corners", "<i4", (3,))])


def write_ply(mesh: Mesh, path: str | Path, run_id: str | None = None) -> Path:
    """Binary little-endian PLY with per-vertex uint8 RGBA colours (alpha 255) and int32 triangles, readable by
    trimesh, open3d, Blender, MeshLab; the bytes trimesh's own PLY export writes for the same mesh, made with
    numpy (an order of magnitude faster on a 7M-face fused mesh). ``run_id``: written as a header comment
    ``text2room run_id <id>`` (see :func:`ply_run_id`)."""
    if mesh.n_vertices >= 2**31:
        raise Text2RoomError(f"a PLY with int32 indices holds under 2^31 vertices, the mesh has {mesh.n_vertices}")
    vertices = np.empty(mesh.n_vertices, _PLY_VERTEX)
    for k, axis in enumerate("xyz"):
        vertices[axis] = mesh.vertices[:, k]
    rgb = (np.clip(mesh.colors, 0, 1) * 255).round().astype(np.uint8)
    for k, channel in enumerate(("red", "green", "blue")):
        vertices[channel] = rgb[:, k]
    vertices["alpha"] = 255
    faces = np.empty(mesh.n_faces, _PLY_FACE)
    faces["n"] = 3
    faces["corners"] = mesh.faces
    comment = f"comment text2room run_id {run_id}\n" if run_id is not None else ""
    header = ("ply\nformat binary_little_endian 1.0\n" + comment + "comment https://github.com/mikedh/trimesh\n"
              f"element vertex {mesh.n_vertices}\nproperty float x\nproperty float y\nproperty float z\n"
              "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty uchar alpha\n"
              f"element face {mesh.n_faces}\nproperty list uchar int vertex_indices\nend_header\n")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(header.encode("ascii"))
            fh.write(vertices.tobytes())
            fh.write(faces.tobytes())
    return Path(path)


def ply_run_id(path: str | Path) -> str | None:
    """The run id in a PLY header written by :func:`write_ply` (None if it has none)."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    for line in head.split(b"end_header")[0].splitlines():
        if line.startswith(b"comment text2room run_id "):
            return line.split()[-1].decode("ascii", "replace")
    return None


def load_mesh(path: str | Path) -> Mesh:
    """Read a triangle mesh (PLY, OBJ, GLB, ...) with trimesh, keeping vertex colours (grey without)."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise Text2RoomError(f"mesh file not found: {path}")
    try:
        tm = cast(trimesh.Trimesh, trimesh.load(str(path), process=False, force="mesh"))
    except Exception as err:  # noqa: BLE001
        raise Text2RoomError(f"cannot read mesh {path}: {error_line(err)}") from None
    vertices = np.asarray(getattr(tm, "vertices", np.zeros((0, 3))))
    if len(vertices) and not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices).all(axis=1)).sum())
        raise Text2RoomError(f"{path} has {bad:,} vertices that are NaN or inf")
    if not hasattr(tm, "faces") or not len(tm.faces):
        raise Text2RoomError(f"{path} holds no triangles")
    return Mesh.from_trimesh(tm)


read_ply = load_mesh
"""A PLY written by :func:`write_ply` read back: :func:`load_mesh`."""


def _imwrite(tmp: Path, image: np.ndarray, path: str | Path) -> None:
    """``cv2.imwrite`` to ``tmp`` (the temporary file of ``path``, which the error names)."""
    if not cv2.imwrite(str(tmp), image):  # cv2 reports failure (full disk, bad folder) only by its return value
        raise Text2RoomError(f"cannot write image {path} (is the disk full?)")


def write_rgb(image: np.ndarray, path: str | Path) -> Path:
    """(H, W, 3) float RGB in [0, 1] -> 8-bit PNG."""
    img8 = (np.clip(image, 0, 1) * 255).round().astype(np.uint8)
    with atomic_path(path) as tmp:
        _imwrite(tmp, cv2.cvtColor(img8, cv2.COLOR_RGB2BGR), path)
    return Path(path)


def write_mask(mask: np.ndarray, path: str | Path) -> Path:
    """(H, W) bool -> 8-bit PNG, 255 = unobserved."""
    with atomic_path(path) as tmp:
        _imwrite(tmp, np.asarray(mask, np.uint8) * 255, path)
    return Path(path)


def write_depth(depth: np.ndarray, path: str | Path) -> Path:
    """(H, W) z-depth in metres -> 16-bit PNG in millimetres (0 = unknown)."""
    mm = np.clip(np.nan_to_num(depth) * 1000.0, 0, 65535).round().astype(np.uint16)
    with atomic_path(path) as tmp:
        _imwrite(tmp, mm, path)
    return Path(path)


def read_depth(path: str | Path) -> np.ndarray:
    """(H, W) float32 z-depth in metres of a :func:`write_depth` PNG (16-bit millimetres)."""
    depth = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if depth is None:
        raise Text2RoomError(f"cannot read depth image {path}: not found, or not an image")
    return depth.astype(np.float32) / 1000.0


def pose_record(view: View, **extra) -> dict:
    """JSON-ready record of a view: both conventions, intrinsics."""
    K = view.intrinsics
    return {
        **extra,
        "world_to_camera": view.world_to_camera.tolist(),
        "camera_to_world_opengl": opencv_to_opengl(view.camera_to_world).tolist(),
        "intrinsics": {"fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "width": K.width, "height": K.height},
    }


def transforms_json(views: list[View], image_paths: list[str]) -> dict:
    """nerfstudio / instant-ngp ``transforms.json``: OpenGL camera-to-world matrices and pinhole intrinsics."""
    K = views[0].intrinsics
    return {
        "camera_model": "OPENCV",
        "fl_x": K.fx,
        "fl_y": K.fy,
        "cx": K.cx,
        "cy": K.cy,
        "w": K.width,
        "h": K.height,
        "k1": 0.0,
        "k2": 0.0,
        "p1": 0.0,
        "p2": 0.0,
        "frames": [
            {"file_path": p, "transform_matrix": opencv_to_opengl(v.camera_to_world).tolist()}
            for v, p in zip(views, image_paths, strict=True)
        ],
    }


def write_transforms(mesh: Mesh, views: list[View], out_dir: Path) -> Path:
    """Render the final mesh from ``views`` into ``renders/`` and write nerfstudio's ``transforms.json``.

    The renders are z-buffer rasterisations (:class:`~text2room.method.render.RasterRenderer`: no ray-casting
    scene to build, which took longer than the views themselves and a few hundred MB for a 2.5M-face
    surface); they equal ray-cast renders up to float rounding and ties."""
    from ..method.render import RasterRenderer

    renderer = RasterRenderer(mesh)
    paths = []
    for k, v in enumerate(views):
        rel = f"renders/{k:04d}.png"
        write_rgb(renderer.render(v).rgb, out_dir / rel)
        paths.append(rel)
    return write_json(transforms_json(views, paths), out_dir / "transforms.json")


def frame_writer(folder: Path, writer: BackgroundWriter | None = None) -> Callable:
    """A pipeline ``on_frame`` callback that writes each fused frame as ``folder/NNNN_rgb.png`` (the inpainted
    image), ``NNNN_mask.png`` (its fusion mask) and ``NNNN_depth.png`` (its aligned depth), NNNN the frame's
    index (see :func:`write_rgb`, :func:`write_mask`, :func:`write_depth`). With a ``writer``, copies of the
    three arrays are written on its thread (the same bytes)."""

    def write_frame(stem: Path, image: np.ndarray, mask: np.ndarray, depth: np.ndarray) -> None:
        write_rgb(image, f"{stem}_rgb.png")
        write_mask(mask, f"{stem}_mask.png")
        write_depth(depth, f"{stem}_depth.png")

    def write(record, image: np.ndarray, mask: np.ndarray, depth: np.ndarray) -> None:
        stem = folder / f"{record.index:04d}"
        if writer is None:
            write_frame(stem, image, mask, depth)
        else:
            writer.submit(write_frame, stem, np.array(image), np.array(mask), np.array(depth))

    return write


class BackgroundWriter:
    """File writes on one background thread, in the order they were submitted, so that a run does not wait for
    PNG compression and the disk (both release the GIL): :meth:`submit` queues ``fn(*args)``, :meth:`wait`
    returns when every queued write is done, :meth:`close` also ends the thread. A write's error is raised by
    the next :meth:`submit`, :meth:`wait` or :meth:`close` (the writes queued after it are skipped). The
    bytes are those of the same writes in the foreground; what is handed over must not change afterwards.

    ``max_pending``: queued writes at most (then :meth:`submit` waits), which bounds their memory."""

    def __init__(self, max_pending: int = 16):
        self._jobs: queue.Queue = queue.Queue(max_pending)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, name="text2room-writer", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        try:  # below the run's own threads (nice 19: Linux sets it per thread), so that it takes a core when the
            # run leaves one idle rather than slowing the run's parallel kernels
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
        except (AttributeError, OSError):
            pass
        while True:
            job = self._jobs.get()
            try:
                if job is None:
                    return
                if self._error is None:
                    job[0](*job[1])
            except BaseException as err:  # noqa: BLE001 - handed to the submitting thread
                self._error = err
            finally:
                self._jobs.task_done()

    def _raise(self) -> None:
        if self._error is not None:
            raise self._error

    def submit(self, fn: Callable, *args) -> None:
        self._raise()
        if not self._thread.is_alive():
            raise RuntimeError("BackgroundWriter.submit after close()")
        self._jobs.put((fn, args))

    def wait(self) -> None:
        self._jobs.join()
        self._raise()

    def close(self, raise_errors: bool = True) -> None:
        """Finish the queued writes and end the thread; ``raise_errors=False``: keep quiet about a failed write
        (when the run fails anyway)."""
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join()
        if raise_errors:
            self._raise()
