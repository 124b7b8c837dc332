"""Predefined camera trajectories of the generation stage (§3.4 'Generation Stage', supplement
'Importance of Predefined Trajectories', §4.4 spatially varying prompts).

A *trajectory file* is a JSON list of entries, one per trajectory, rendered in order::

    [
      {"fn_name": "forward", "fn_args": {"yaw": 0, "distance": 0.6, "z": 0.3}},
      {"fn_name": "sphere_rot", "fn_args": {"radius": 0.5, "start_yaw": 52, "angle": -30},
       "adaptive": [{"arg": "radius", "delta": 0.3, "max": 1.0}]},
      {"fn_name": "rot_left", "fn_args": {"pitch": -60, "angle": 360, "height": 0.3},
       "prompt": "floor in a single color", "negative_prompt": "furniture, objects, text, blurry"}
    ]

Fields of an entry:

* ``fn_name`` (str, required): a key of :data:`TRAJECTORY_FUNCTIONS`.
* ``fn_args`` (object, optional): keyword arguments of that function (metres and degrees).
* ``n_images`` (positive int, optional, default 10): frames sampled along the trajectory.
* ``prompt`` (str or null, optional): null uses the user's prompt. ``{prompt}`` inside the text is replaced by
  the user's prompt (used by the spatially varying presets, e.g. ``"{prompt}, kitchen area with ..."``).
* ``negative_prompt`` (str or null, optional): null uses the default negative prompt; ``{negative_prompt}``
  inside the text is replaced by it.
* ``surface_normal_threshold`` (number or null, optional): overrides δ_sn for the frames of this trajectory;
  ``-1`` disables the surface-normal filter.
* ``adaptive`` (list, optional): items ``{"arg": name, "delta": number, "min": number, "max": number}``
  (min/max optional). The pipeline may re-generate a frame's pose with ``arg += delta`` clamped to
  ``[min, max]`` (see :func:`advance_adaptive` and :func:`pose_with_adaptive`).

Every trajectory function has the signature ``fn(i, n, **fn_args) -> (4, 4) float64`` world-to-camera pose
(OpenCV camera frame, world +y up; see :mod:`text2room.camera`) of frame ``i`` of ``n`` (``0 <= i < n``).
Angles follow :func:`text2room.camera.pose_from_yaw_pitch`: yaw 0 looks along world -z, positive yaw turns
left (counter-clockwise seen from above), positive pitch looks up. Frame ``i`` sits at the fraction
``t = i / (n - 1)`` of the way from the start to the end pose (``t = 0`` when ``n == 1``).

Prompt engineering (§3.4): a frame of an entry without its own prompt whose camera looks down (up) by more
than ``floor_ceiling_threshold_deg`` gets a floor (ceiling) prompt, see :func:`frames_for`.

The original Text2Room code's ``trajectory.json`` files are read as they are (:mod:`.original`: its
functions as ``original.<name>``, converted once from its PyTorch3D poses; how a file is recognised; its
example rooms as the presets ``original/<room>``; docs/from-the-original.md).

The package: :mod:`.functions` (the trajectory functions), :mod:`.schema` (entries and their validation),
:mod:`.frames` (frames, prompts, adaptive arguments), :mod:`.presets` (the packaged presets) and
:mod:`.original` (the original code's dialect).
"""

from . import original
from .frames import (
    CEILING_PROMPT,
    FLOOR_CEILING_NEGATIVE_PROMPT,
    FLOOR_PROMPT,
    Frame,
    adaptive_values,
    advance_adaptive,
    frame_centers,
    frames_for,
    looks_at_floor_or_ceiling,
    pose_with_adaptive,
    prompt_for_view,
)
from .functions import (
    TRAJECTORY_FUNCTIONS,
    back_and_forth,
    backward,
    circle,
    forward,
    function_parameters,
    interpolate,
    rot_left,
    rot_right,
    sphere_rot,
)
from .presets import list_presets, load_preset, load_trajectory_data, preset_for_prompt, resolve_trajectory
from .schema import (
    DEFAULT_N_IMAGES,
    AdaptiveArg,
    TrajectoryEntry,
    TrajectoryError,
    dumps_trajectory,
    load_trajectory,
    save_trajectory,
)

__all__ = [
    "original",
    "TRAJECTORY_FUNCTIONS", "forward", "backward", "rot_left", "rot_right", "sphere_rot", "circle", "back_and_forth",
    "interpolate", "function_parameters", "DEFAULT_N_IMAGES", "TrajectoryError", "AdaptiveArg", "TrajectoryEntry",
    "load_trajectory", "dumps_trajectory", "save_trajectory", "FLOOR_PROMPT", "CEILING_PROMPT",
    "FLOOR_CEILING_NEGATIVE_PROMPT", "Frame", "looks_at_floor_or_ceiling", "prompt_for_view", "frames_for",
    "adaptive_values", "advance_adaptive", "pose_with_adaptive", "frame_centers", "list_presets", "load_preset",
    "load_trajectory_data", "preset_for_prompt", "resolve_trajectory",
]
