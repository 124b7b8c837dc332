"""Frames: trajectory entries expanded into the cameras of the generation stage, with their prompts (§3.4
prompt engineering: floor and ceiling prompts for steep views) and adaptive arguments (§3.4 adaptive
observation distance)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..camera import camera_center, yaw_pitch_of
from . import original
from .functions import TRAJECTORY_FUNCTIONS, function_parameters
from .schema import AdaptiveArg, TrajectoryEntry, TrajectoryError

FLOOR_PROMPT = "the floor of {prompt}, plain floor, no furniture"
CEILING_PROMPT = "the ceiling of {prompt}, plain ceiling, no furniture"
FLOOR_CEILING_NEGATIVE_PROMPT = "furniture, objects, text, blurry"


@dataclass
class Frame:
    """One camera of the generation stage, expanded from a :class:`TrajectoryEntry`."""

    world_to_camera: np.ndarray
    """(4, 4) float64 world-to-camera pose (OpenCV camera frame)."""
    prompt: str
    negative_prompt: str
    surface_normal_threshold: float | None
    """δ_sn override for this frame (None: the config's value; -1: filter off)."""
    trajectory_index: int
    frame_index: int
    n_frames: int
    """Frames of this trajectory (the ``n`` the pose was evaluated with)."""
    fn_name: str
    fn_args: dict[str, Any]
    """The entry's ``fn_args``, plus the current (default) value of every adaptive argument."""
    adaptive: list[dict[str, Any]] = field(default_factory=list)
    """The entry's adaptive items as plain dicts ``{"arg", "delta", "min", "max"}`` (min/max may be None)."""
    looks_at: str | None = None
    """'floor' or 'ceiling' when the pose looks steeply down or up, else None."""


def looks_at_floor_or_ceiling(world_to_camera: np.ndarray, threshold_deg: float = 30.0) -> str | None:
    """'floor' if the camera looks down by more than ``threshold_deg`` degrees, 'ceiling' if up, else None."""
    _, pitch = yaw_pitch_of(world_to_camera)
    if pitch < -threshold_deg:
        return "floor"
    if pitch > threshold_deg:
        return "ceiling"
    return None


def _fill(text: str, prompt: str, negative_prompt: str) -> str:
    return text.replace("{prompt}", prompt).replace("{negative_prompt}", negative_prompt)


def prompt_for_view(world_to_camera: np.ndarray, prompt: str, negative_prompt: str,
                    threshold_deg: float = 30.0) -> tuple[str, str]:
    """(prompt, negative prompt) for a pose without a prompt of its own (§3.4 prompt engineering): the floor
    (ceiling) prompt when it looks down (up) by more than ``threshold_deg`` degrees, else the room prompt."""
    kind = looks_at_floor_or_ceiling(world_to_camera, threshold_deg)
    if kind is None:
        return prompt, negative_prompt
    template = FLOOR_PROMPT if kind == "floor" else CEILING_PROMPT
    return _fill(template, prompt, negative_prompt), FLOOR_CEILING_NEGATIVE_PROMPT


def frames_for(entries: list[TrajectoryEntry], default_prompt: str, default_negative_prompt: str,
               n_images_override: int | None = None, max_trajectories: int | None = None, *,
               floor_ceiling_threshold_deg: float = 30.0, prompt_engineering: bool = True) -> list[Frame]:
    """Expand trajectory entries into frames, in order.

    ``n_images_override`` replaces every entry's ``n_images``; ``max_trajectories`` keeps the first N
    entries. Entries without a prompt use ``default_prompt``; with ``prompt_engineering``, their frames that
    look down (up) by more than ``floor_ceiling_threshold_deg`` get :data:`FLOOR_PROMPT`
    (:data:`CEILING_PROMPT`) and :data:`FLOOR_CEILING_NEGATIVE_PROMPT` instead (§3.4).
    """
    if n_images_override is not None and (isinstance(n_images_override, bool)
                                          or not isinstance(n_images_override, int) or n_images_override < 1):
        raise TrajectoryError(f"n_images override must be a positive int, got {n_images_override!r}")
    if max_trajectories is not None and (isinstance(max_trajectories, bool)
                                         or not isinstance(max_trajectories, int) or max_trajectories < 1):
        raise TrajectoryError(f"max_trajectories must be a positive int, got {max_trajectories!r}")
    entries = list(entries)[:max_trajectories] if max_trajectories else list(entries)
    frames = []
    for t_index, entry in enumerate(entries):
        n = entry.n_images if entry.fn_name == original.START else (n_images_override or entry.n_images)
        params = function_parameters(entry.fn_name)
        fn_args = {**{a.arg: params[a.arg].default for a in entry.adaptive}, **copy.deepcopy(entry.fn_args)}
        adaptive = [{"arg": a.arg, "delta": a.delta, "min": a.min, "max": a.max} for a in entry.adaptive]
        for i in range(n):
            try:
                pose = entry.pose(i, n)
            except original.FrameCountError as e:
                raise TrajectoryError(f"trajectory {t_index} ({entry.fn_name}): {e} (the n_images override)") from None
            kind = looks_at_floor_or_ceiling(pose, floor_ceiling_threshold_deg)
            if entry.prompt is not None:
                prompt = _fill(entry.prompt, default_prompt, default_negative_prompt)
                negative = default_negative_prompt
            elif prompt_engineering:
                prompt, negative = prompt_for_view(pose, default_prompt, default_negative_prompt,
                                                   floor_ceiling_threshold_deg)
            else:
                prompt, negative = default_prompt, default_negative_prompt
            if entry.negative_prompt is not None:
                negative = _fill(entry.negative_prompt, default_prompt, default_negative_prompt)
            frames.append(Frame(world_to_camera=pose, prompt=prompt, negative_prompt=negative,
                                surface_normal_threshold=entry.surface_normal_threshold,
                                trajectory_index=t_index, frame_index=i, n_frames=n, fn_name=entry.fn_name,
                                fn_args=copy.deepcopy(fn_args), adaptive=copy.deepcopy(adaptive), looks_at=kind))
    return frames


def _adaptive_items(frame: Frame) -> list[AdaptiveArg]:
    return [a if isinstance(a, AdaptiveArg) else AdaptiveArg(a["arg"], a["delta"], a.get("min"), a.get("max"))
            for a in frame.adaptive]


def adaptive_values(frame: Frame) -> dict[str, float]:
    """The current value of each adaptive argument of ``frame`` (its ``fn_args`` value or the default)."""
    params = function_parameters(frame.fn_name)
    return {a.arg: float(frame.fn_args.get(a.arg, params[a.arg].default)) for a in _adaptive_items(frame)}


def advance_adaptive(frame: Frame, values: dict[str, float] | None = None) -> dict[str, float] | None:
    """One adaptive step: every adaptive argument ``arg += delta``, clamped to ``[min, max]``.

    ``values`` are the current values (default: :func:`adaptive_values`). Returns the new values, or None
    when the frame has no adaptive arguments or all of them are already at their limit.
    """
    current = adaptive_values(frame)
    if values:
        current.update(values)
    new = {a.arg: a.step(current[a.arg]) for a in _adaptive_items(frame)}
    if not new or all(math.isclose(new[k], current[k]) for k in new):
        return None
    return new


def pose_with_adaptive(frame: Frame, arg_values: dict[str, Any]) -> np.ndarray:
    """(4, 4) world-to-camera pose of ``frame`` re-evaluated with some ``fn_args`` replaced by ``arg_values``
    (e.g. from :func:`advance_adaptive`)."""
    params = function_parameters(frame.fn_name)
    for key in arg_values:
        if key not in params:
            raise TrajectoryError(f"trajectory {frame.trajectory_index} ({frame.fn_name}): field 'fn_args.{key}': "
                                  f"{frame.fn_name} takes no argument '{key}' (arguments: {', '.join(params)})")
    fn = TRAJECTORY_FUNCTIONS[frame.fn_name]
    return fn(frame.frame_index, frame.n_frames, **{**frame.fn_args, **arg_values})


def frame_centers(frames: list[Frame]) -> np.ndarray:
    """(N, 3) camera centres of frames."""
    return np.array([camera_center(f.world_to_camera) for f in frames]).reshape(-1, 3)
