"""Top-down pictures of camera poses: a trajectory before anything runs, and the poses a run actually used.

World frame: metres, +y up, so the plot shows the x-z plane seen from above (x to the right, z downwards on
the page: a floor plan, with yaw 0 looking up the page, along -z). Each camera is a dot at
its centre and a small frustum: the horizontal extent of its field of view, 0.35 m long. matplotlib (Agg)
draws it; the PNG is the same bytes for the same poses.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._files import atomic_path
from ..camera import Intrinsics, View

FRUSTUM_LENGTH = 0.35
"""Metres from a camera's centre to the far edge of its frustum in the plot."""


@dataclass
class PoseGroup:
    """Poses drawn in one colour with one legend entry (a trajectory, or the completion stage)."""

    label: str
    world_to_camera: list = field(default_factory=list)
    """(4, 4) world-to-camera matrices, OpenCV camera frame."""


def frustum_xz(view: View, length: float = FRUSTUM_LENGTH) -> np.ndarray:
    """(3, 2) x-z points of a camera's plotted frustum: centre, left and right edge of the image's middle row,
    ``length`` metres ahead (along the ray's horizontal direction)."""
    K = view.intrinsics
    c2w = np.linalg.inv(view.world_to_camera)
    pts = [c2w[:3, 3]]
    for u in (0.0, float(K.width)):
        ray = c2w[:3, :3] @ np.array([(u - K.cx) / K.fx, 0.0, 1.0])
        flat = np.array([ray[0], ray[2]])
        norm = np.linalg.norm(flat)
        flat = flat / norm * length if norm > 1e-9 else np.zeros(2)
        pts.append(c2w[:3, 3] + np.array([flat[0], 0.0, flat[1]]))
    return np.array([[p[0], p[2]] for p in pts])


def plot_poses(groups: list[PoseGroup], path: str | Path, intrinsics: Intrinsics, title: str = "") -> Path:
    """Write a top-down PNG of ``groups`` to ``path`` and, beside it, ``<stem>_cameras.json`` with each group's label
    and camera centres ``[x, y, z]`` (what was plotted, for tools and tests)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot as plt
    from matplotlib.collections import PolyCollection

    from .formats import write_json

    path = Path(path)
    fig, ax = plt.subplots(figsize=(12, 7), dpi=100)
    colours = plt.get_cmap("tab10" if len(groups) <= 10 else "tab20")
    for k, g in enumerate(groups):
        if not g.world_to_camera:
            continue
        colour = colours(k % colours.N)
        tris = [frustum_xz(View(intrinsics, np.asarray(E, np.float64))) for E in g.world_to_camera]
        ax.add_collection(PolyCollection(tris, facecolors=[(*colour[:3], 0.12)], edgecolors=[colour], linewidths=0.6))
        centres = np.array([t[0] for t in tris])
        ax.plot(centres[:, 0], centres[:, 1], "o", ms=3, color=colour, label=_shorten(g.label))
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.invert_yaxis()  # z grows downwards on the page: a floor plan seen from above (+y up)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.grid(True, lw=0.3)
    if title:
        ax.set_title(_shorten(title, 90))
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", metadata={"Software": None})
    plt.close(fig)
    write_json([{"label": g.label, "centers": [np.linalg.inv(np.asarray(E, np.float64))[:3, 3].tolist()
                                                for E in g.world_to_camera]} for g in groups],
               cameras_path(path))
    return path


def cameras_path(path: str | Path) -> Path:
    """The JSON beside a plot of :func:`plot_poses`: ``trajectory.png`` -> ``trajectory_cameras.json``."""
    path = Path(path)
    return path.with_name(path.stem + "_cameras.json")


def _shorten(text: str, n: int = 70) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def _most_common(texts) -> str:
    """The most frequent text (the first in sorted order on a tie, so a plot is the same every time)."""
    texts = list(texts)
    return max(sorted(set(texts)), key=texts.count)


def trajectory_groups(frames) -> list[PoseGroup]:
    """One :class:`PoseGroup` per trajectory of ``frames`` (:func:`text2room.trajectories.frames_for`),
    labelled with its function and its most frequent prompt."""
    groups: dict[int, list] = {}
    for f in frames:
        groups.setdefault(f.trajectory_index, []).append(f)
    out = []
    for t, fs in groups.items():
        out.append(PoseGroup(f"{t}: {fs[0].fn_name} ({len(fs)}) — {_most_common(f.prompt for f in fs)}",
                             [f.world_to_camera for f in fs]))
    return out


def record_groups(records) -> list[PoseGroup]:
    """Groups of a run's own poses (:class:`text2room.run.pipeline.FrameRecord`): one per trajectory, as moved by
    the adaptive step-back, then the completion poses."""
    groups: dict = {}
    for r in records:
        key = ("completion", -1) if r.stage == "completion" else ("generation", r.trajectory)
        groups.setdefault(key, []).append(r)
    out = []
    for (stage, t), rs in groups.items():
        if stage == "completion":
            label = f"completion ({len(rs)})"
        else:
            label = f"{t}: ({len(rs)}) — {_most_common(r.prompt for r in rs)}"
        out.append(PoseGroup(label, [r.view.world_to_camera for r in rs]))
    return out


def preview(trajectory: str | list, prompt: str, path: str | Path = "trajectory.png", *,
            n_images: int | None = None, max_trajectories: int | None = None, fov_deg: float = 55.0,
            negative_prompt: str = "") -> Path:
    """Plot a trajectory (preset name, JSON path, 'auto' or entries) for ``prompt`` without running anything."""
    from .. import trajectories as traj

    entries = (traj.load_trajectory(trajectory) if isinstance(trajectory, list)
               else traj.resolve_trajectory(trajectory, prompt))
    frames = traj.frames_for(entries, prompt, negative_prompt, n_images, max_trajectories)
    name = trajectory if isinstance(trajectory, str) else "custom"
    if name == "auto":
        name = f"auto → {traj.preset_for_prompt(prompt)}"
    K = Intrinsics.from_fov(fov_deg, 512, 512)
    return plot_poses(trajectory_groups(frames), path, K, f"{name}: {len(frames)} frames — {prompt}")


def read_plotted(path: str | Path) -> list[dict]:
    """The JSON written beside a plot by :func:`plot_poses`."""
    return json.loads(cameras_path(path).read_text())
