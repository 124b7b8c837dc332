"""``flythrough.mp4``: a smooth path through a run's own poses, then a 360° turn from the room centre.

Rendered with the project's renderer (:class:`~text2room.method.render.MeshRenderer`, vertex colours, holes black)
and encoded H.264, yuv420p (plays in browsers and QuickTime) with the ffmpeg that ``imageio-ffmpeg`` ships.
The path: keyframes taken evenly from the run's generation poses, positions through a cubic spline,
rotations by spherical interpolation (scipy). The turn: the mean generation camera centre, level, yaw
0..360° from the first pose's heading.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .._files import atomic_path
from ..camera import Intrinsics, View, camera_center, pose_from_yaw_pitch, yaw_pitch_of
from ..errors import Text2RoomError


def path_poses(world_to_camera: list[np.ndarray], n_frames: int, n_keyframes: int = 12) -> list[np.ndarray]:
    """``n_frames`` world-to-camera poses along a smooth path through ``n_keyframes`` evenly picked poses."""
    from scipy.interpolate import CubicSpline
    from scipy.spatial.transform import Rotation, Slerp

    if n_frames <= 0:
        return []
    E = [np.asarray(e, np.float64) for e in world_to_camera]
    if len(E) == 1:
        return [E[0].copy() for _ in range(n_frames)]
    pick = np.unique(np.linspace(0, len(E) - 1, min(n_keyframes, len(E))).round().astype(int))
    keys = [E[i] for i in pick]
    c2w = [np.linalg.inv(e) for e in keys]
    t_keys = np.arange(len(keys), dtype=np.float64)
    centres = np.array([c[:3, 3] for c in c2w])
    spline = CubicSpline(t_keys, centres, bc_type="natural") if len(keys) > 2 else None
    slerp = Slerp(t_keys, Rotation.from_matrix(np.array([c[:3, :3] for c in c2w])))
    t = np.linspace(0.0, t_keys[-1], n_frames)
    pos = spline(t) if spline is not None else np.array([np.interp(t, t_keys, centres[:, k]) for k in range(3)]).T
    rot = slerp(t).as_matrix()
    out = []
    for R, p in zip(rot, pos, strict=True):
        m = np.eye(4)
        m[:3, :3], m[:3, 3] = R, p
        out.append(np.linalg.inv(m))
    return out


def turn_poses(centre: np.ndarray, start_yaw_deg: float, n_frames: int) -> list[np.ndarray]:
    """``n_frames`` level poses at ``centre`` turning once around (+y), from ``start_yaw_deg``."""
    return [pose_from_yaw_pitch(centre, start_yaw_deg + 360.0 * k / n_frames, 0.0) for k in range(n_frames)]


def flythrough_poses(world_to_camera: list[np.ndarray], fps: int = 24, path_seconds: float = 8.0,
                     turn_seconds: float = 6.0) -> list[np.ndarray]:
    """The whole fly-through: the path, then the turn; ``round(fps * seconds)`` frames each."""
    if not world_to_camera:
        raise Text2RoomError("the run has no poses to fly through")
    path = path_poses(world_to_camera, int(round(fps * path_seconds)))
    centre = np.mean([camera_center(np.asarray(e, np.float64)) for e in world_to_camera], axis=0)
    yaw, _ = yaw_pitch_of(np.asarray(world_to_camera[0], np.float64))
    return path + turn_poses(centre, yaw, int(round(fps * turn_seconds)))


def encode_h264(frames, path: str | Path, size: tuple[int, int], fps: int = 24, progress=None) -> Path:
    """Encode an iterable of (H, W, 3) float RGB [0, 1] frames as H.264 yuv420p MP4 (``size`` = (W, H),
    both even). Written to a temporary name and renamed, bit-exact for the same frames."""
    import imageio_ffmpeg

    w, h = size
    if w % 2 or h % 2:
        raise Text2RoomError(f"video size must be even for yuv420p, got {w}x{h}")
    path = Path(path)
    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
            quality=None,  # pyright: ignore[reportArgumentType] - documented: no bitrate flags; annotated int
            macro_block_size=2, output_params=["-crf", "20", "-preset", "medium", "-threads", "1",
                                               "-fflags", "+bitexact", "-flags:v", "+bitexact",
                                               "-movflags", "+faststart", "-f", "mp4"],
            ffmpeg_log_level="error")
        writer.send(None)
        for frame in frames:
            writer.send(np.ascontiguousarray((np.clip(frame, 0, 1) * 255).round().astype(np.uint8)))
            if progress is not None:
                progress.update(1)
        writer.close()
    return path


def make_flythrough(run_dir: str | Path, out: str | Path | None = None, *, fps: int = 24, path_seconds: float = 8.0,
                    turn_seconds: float = 6.0, width: int = 640, height: int = 360, fov_deg: float = 70.0,
                    progress: bool = True) -> Path:
    """Render ``run_dir/mesh.ply`` along :func:`flythrough_poses` of ``run_dir/poses.json`` into
    ``out`` (default ``run_dir/flythrough.mp4``)."""
    from ..method.render import MeshRenderer
    from ..progress import progress_bar
    from .formats import load_mesh

    run_dir = Path(run_dir)
    if not (run_dir / "poses.json").is_file():
        raise Text2RoomError(f"{run_dir} holds no poses.json: is it a folder written by `text2room generate`?")
    for name, value, lo in (("fps", fps, 1), ("width", width, 16), ("height", height, 16)):
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise Text2RoomError(f"video {name} must be an integer >= {lo}, got {value!r}")
    if not (path_seconds >= 0 and turn_seconds >= 0 and path_seconds + turn_seconds > 0):
        raise Text2RoomError("the video needs a positive length (path and turn seconds >= 0, not both 0)")
    if not 10.0 <= fov_deg <= 150.0:
        raise Text2RoomError(f"video field of view must be in 10..150 degrees, got {fov_deg}")
    mesh = load_mesh(run_dir / "mesh.ply")
    poses = json.loads((run_dir / "poses.json").read_text())
    gen = [np.array(p["world_to_camera"]) for p in poses if p.get("stage", "generation") == "generation"] or \
          [np.array(p["world_to_camera"]) for p in poses]
    views = [View(Intrinsics.from_fov(fov_deg, width, height), E)
             for E in flythrough_poses(gen, fps, path_seconds, turn_seconds)]
    renderer = MeshRenderer(mesh)
    bar = progress_bar(total=len(views), desc="video", unit="frame", disable=not progress)
    path = encode_h264((renderer.render(v).rgb for v in views), out or run_dir / "flythrough.mp4",
                       (width, height), fps, bar)
    bar.close()
    return path


def probe(path: str | Path) -> dict:
    """Codec, pixel format, size, fps and frame count of a video, read back with imageio-ffmpeg's ffmpeg."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    reader.close()
    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    return {"codec": meta.get("codec"), "pix_fmt": meta.get("pix_fmt"), "size": tuple(meta.get("size")),
            "fps": meta.get("fps"), "frames": n_frames}
