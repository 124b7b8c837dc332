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
"""

from __future__ import annotations

import copy
import inspect
import json
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .camera import camera_center, pose_from_yaw_pitch, yaw_pitch_of
from .errors import Text2RoomError, read_user_text

DEFAULT_N_IMAGES = 10
FLOOR_PROMPT = "the floor of {prompt}, plain floor, no furniture"
CEILING_PROMPT = "the ceiling of {prompt}, plain ceiling, no furniture"
FLOOR_CEILING_NEGATIVE_PROMPT = "furniture, objects, text, blurry"


class TrajectoryError(Text2RoomError):
    """A trajectory file, entry or preset is invalid. The message is one line naming the entry and field."""


# ----------------------------------------------------------------------------------------------------------
# Trajectory functions
# ----------------------------------------------------------------------------------------------------------


def _fraction(i: int, n: int) -> float:
    """t in [0, 1] of frame i of n."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive int, got {n!r}")
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
        raise ValueError(f"frame index i must be an int in [0, {n - 1}], got {i!r}")
    return 0.0 if n == 1 else float(i) / (n - 1)


def _heading(yaw_deg: float) -> np.ndarray:
    """(3,) horizontal unit vector of heading ``yaw_deg`` (yaw 0 = -z, positive = left)."""
    yaw = math.radians(yaw_deg)
    return np.array([-math.sin(yaw), 0.0, -math.cos(yaw)])


def _direction(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """(3,) unit look direction of heading ``yaw_deg`` and elevation ``pitch_deg``."""
    pitch = math.radians(pitch_deg)
    return _heading(yaw_deg) * math.cos(pitch) + np.array([0.0, math.sin(pitch), 0.0])


def forward(i: int, n: int, yaw: float = 0.0, pitch: float = 0.0, height: float = 0.0, x: float = 0.0,
            z: float = 0.0, distance: float = 1.0, turn: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Walk ``distance`` metres along heading ``yaw`` from ``(x, height, z)`` while turning.

    The camera moves along the fixed heading ``yaw`` (degrees); its view turns from ``yaw`` to ``yaw + turn``
    (degrees, positive = left) and tilts from ``pitch`` to ``pitch + tilt`` (degrees, positive = up).
    A negative ``distance`` walks backwards.
    """
    t = _fraction(i, n)
    position = np.array([x, height, z], dtype=np.float64) + t * distance * _heading(yaw)
    return pose_from_yaw_pitch(position, yaw + t * turn, pitch + t * tilt)


def backward(i: int, n: int, yaw: float = 0.0, pitch: float = 0.0, height: float = 0.0, x: float = 0.0,
             z: float = 0.0, distance: float = 1.0, turn: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Step ``distance`` metres backwards (away from heading ``yaw``) from ``(x, height, z)``, still looking
    along ``yaw`` (turning by ``turn`` and tilting by ``tilt`` degrees on the way): :func:`forward` with
    ``-distance``."""
    return forward(i, n, yaw=yaw, pitch=pitch, height=height, x=x, z=z, distance=-distance, turn=turn,
                   tilt=tilt)


def rot_left(i: int, n: int, start_yaw: float = 0.0, angle: float = 90.0, pitch: float = 0.0,
             height: float = 0.0, x: float = 0.0, z: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Rotate in place at ``(x, height, z)``: yaw goes from ``start_yaw`` to ``start_yaw + angle`` (degrees,
    turning left for positive ``angle``) while pitch goes from ``pitch`` to ``pitch + tilt`` (degrees)."""
    t = _fraction(i, n)
    return pose_from_yaw_pitch([x, height, z], start_yaw + t * angle, pitch + t * tilt)


def rot_right(i: int, n: int, start_yaw: float = 0.0, angle: float = 90.0, pitch: float = 0.0,
              height: float = 0.0, x: float = 0.0, z: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Rotate in place at ``(x, height, z)``: yaw goes from ``start_yaw`` to ``start_yaw - angle`` (degrees,
    turning right for positive ``angle``) while pitch goes from ``pitch`` to ``pitch + tilt`` (degrees)."""
    return rot_left(i, n, start_yaw=start_yaw, angle=-angle, pitch=pitch, height=height, x=x, z=z, tilt=tilt)


def sphere_rot(i: int, n: int, radius: float = 0.5, phi: float = 0.0, start_yaw: float = 0.0,
               angle: float = 90.0, height: float = 0.0, pitch_offset: float = 0.0) -> np.ndarray:
    """Orbit on a sphere around the centre ``(0, height, 0)`` while looking at it.

    The camera looks along heading ``yaw`` (from ``start_yaw`` to ``start_yaw + angle``, degrees, positive =
    left) with elevation ``-phi`` at the centre, from ``radius`` metres behind it: it sits at elevation
    ``phi`` (degrees; positive = above the centre, looking down). Its line of sight passes through the centre
    and on across the room, so a larger ``radius`` moves the camera further back and it sees more of the
    wall ahead. ``pitch_offset`` (degrees) tilts the view away from the centre (e.g. ``phi`` to look level).
    The camera is ``radius * cos(phi)`` metres from the vertical axis through the centre, at height
    ``height + radius * sin(phi)``.
    """
    t = _fraction(i, n)
    yaw = start_yaw + t * angle
    centre = np.array([0.0, height, 0.0])
    position = centre - radius * _direction(yaw, -phi)
    return pose_from_yaw_pitch(position, yaw, -phi + pitch_offset)


def circle(i: int, n: int, radius: float = 0.5, height: float = 0.0, start_angle: float = 0.0,
           angle: float = 360.0, look_offset: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Move along a horizontal circle of ``radius`` metres around the vertical axis at height ``height``.

    The camera sits at azimuth ``a`` (degrees, same convention as yaw: ``a = 0`` is the point at -z) going
    from ``start_angle`` to ``start_angle + angle`` (positive = counter-clockwise seen from above). It looks
    along yaw ``a + look_offset`` with elevation ``pitch``: ``look_offset`` 0 looks outward at the nearest
    wall, 90 along the direction of motion, 180 inward across the room.
    """
    t = _fraction(i, n)
    a = start_angle + t * angle
    position = radius * _heading(a) + np.array([0.0, height, 0.0])
    return pose_from_yaw_pitch(position, a + look_offset, pitch)


def back_and_forth(i: int, n: int, yaw: float = 0.0, pitch: float = 0.0, height: float = 0.0, x: float = 0.0,
                   z: float = 0.0, distance: float = 0.5, move_offset: float = 0.0,
                   turn: float = 0.0) -> np.ndarray:
    """Move ``distance`` metres away from ``(x, height, z)`` and back again, looking along ``yaw``.

    The camera moves along heading ``yaw + move_offset`` (degrees: 0 forward, 90 sideways to the left,
    180 backward), reaches ``distance`` at the middle frame and returns to the start at the last frame.
    Its view turns by ``turn`` degrees (positive = left) at the far point and back.
    """
    t = _fraction(i, n)
    s = 1.0 - abs(2.0 * t - 1.0)
    position = np.array([x, height, z], dtype=np.float64) + s * distance * _heading(yaw + move_offset)
    return pose_from_yaw_pitch(position, yaw + s * turn, pitch)


def _pose_spec(spec: Any, name: str) -> tuple[np.ndarray, float, float]:
    if not isinstance(spec, dict):
        raise ValueError(f"'{name}' must be an object {{position: [x, y, z], yaw, pitch}}, got {spec!r}")
    unknown = set(spec) - {"position", "yaw", "pitch"}
    if unknown:
        raise ValueError(f"'{name}' has unknown key(s) {sorted(unknown)} (known: position, yaw, pitch)")
    pos = spec.get("position", [0.0, 0.0, 0.0])
    if (not isinstance(pos, (list, tuple)) or len(pos) != 3
            or not all(_is_number(v) and math.isfinite(v) for v in pos)):
        raise ValueError(f"'{name}.position' must be a list of 3 numbers, got {pos!r}")
    angles = []
    for key in ("yaw", "pitch"):
        v = spec.get(key, 0.0)
        if not _is_number(v) or not math.isfinite(v):
            raise ValueError(f"'{name}.{key}' must be a number (degrees), got {v!r}")
        angles.append(float(v))
    return np.asarray(pos, dtype=np.float64), angles[0], angles[1]


def interpolate(i: int, n: int, start: dict, end: dict) -> np.ndarray:
    """Linear interpolation from the ``start`` pose to the ``end`` pose (supplement: each trajectory has a
    start and an end pose, linearly interpolated).

    A pose is ``{"position": [x, y, z], "yaw": degrees, "pitch": degrees}`` (missing keys are 0). Position
    and pitch are interpolated linearly, yaw along the shorter arc. Frame 0 is ``start``, frame ``n - 1`` is
    ``end``.
    """
    t = _fraction(i, n)
    p0, yaw0, pitch0 = _pose_spec(start, "start")
    p1, yaw1, pitch1 = _pose_spec(end, "end")
    dyaw = (yaw1 - yaw0 + 180.0) % 360.0 - 180.0
    return pose_from_yaw_pitch((1 - t) * p0 + t * p1, yaw0 + t * dyaw, (1 - t) * pitch0 + t * pitch1)


TRAJECTORY_FUNCTIONS: dict[str, Callable[..., np.ndarray]] = {
    "forward": forward,
    "backward": backward,
    "rot_left": rot_left,
    "rot_right": rot_right,
    "sphere_rot": sphere_rot,
    "circle": circle,
    "back_and_forth": back_and_forth,
    "interpolate": interpolate,
}
"""fn_name -> ``fn(i, n, **fn_args) -> (4, 4)`` world-to-camera pose."""


def function_parameters(fn_name: str) -> dict[str, inspect.Parameter]:
    """The ``fn_args`` a trajectory function takes (everything after ``i, n``), by name."""
    fn = TRAJECTORY_FUNCTIONS[fn_name]
    params = list(inspect.signature(fn, eval_str=True).parameters.values())
    return {p.name: p for p in params[2:]}


# ----------------------------------------------------------------------------------------------------------
# Entries, frames, validation
# ----------------------------------------------------------------------------------------------------------


@dataclass
class AdaptiveArg:
    """One adaptive argument: the pipeline may re-generate a pose with ``arg += delta``, clamped to
    ``[min, max]`` (None = unbounded)."""

    arg: str
    delta: float
    min: float | None = None
    max: float | None = None

    def step(self, value: float) -> float:
        """``value + delta`` clamped to ``[min, max]``."""
        v = value + self.delta
        if self.min is not None:
            v = max(v, self.min)
        if self.max is not None:
            v = min(v, self.max)
        return float(v)

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"arg": self.arg, "delta": self.delta}
        if self.min is not None:
            d["min"] = self.min
        if self.max is not None:
            d["max"] = self.max
        return d


@dataclass
class TrajectoryEntry:
    """One trajectory of a trajectory file (see the module docstring for the fields)."""

    fn_name: str
    fn_args: dict[str, Any] = field(default_factory=dict)
    n_images: int = DEFAULT_N_IMAGES
    prompt: str | None = None
    negative_prompt: str | None = None
    surface_normal_threshold: float | None = None
    adaptive: list[AdaptiveArg] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {
            "prompt": self.prompt,
            "negative_prompt": self.negative_prompt,
            "n_images": self.n_images,
            "surface_normal_threshold": self.surface_normal_threshold,
            "fn_name": self.fn_name,
            "fn_args": copy.deepcopy(self.fn_args),
            "adaptive": [a.to_dict() for a in self.adaptive],
        }

    def pose(self, i: int, n: int | None = None, **overrides) -> np.ndarray:
        """(4, 4) world-to-camera pose of frame ``i`` of ``n`` (default ``n_images``), with ``fn_args``
        updated by ``overrides``."""
        n = self.n_images if n is None else n
        return TRAJECTORY_FUNCTIONS[self.fn_name](i, n, **{**self.fn_args, **overrides})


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


_ENTRY_FIELDS = ("prompt", "negative_prompt", "n_images", "surface_normal_threshold", "fn_name", "fn_args",
                 "adaptive")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _type_name(v: Any) -> str:
    return "null" if v is None else {dict: "object", list: "list", str: "string", bool: "boolean",
                                     int: "int", float: "number"}.get(type(v), type(v).__name__)


def _check_value(value: Any, annotation: Any) -> str | None:
    """None if ``value`` fits ``annotation`` (one of float, int, str, bool, dict, list), else the expected
    type's name."""
    if annotation is float:
        return None if _is_number(value) and math.isfinite(value) else "a number"
    if annotation is int:
        return None if isinstance(value, int) and not isinstance(value, bool) else "an int"
    if annotation is str:
        return None if isinstance(value, str) else "a string"
    if annotation is bool:
        return None if isinstance(value, bool) else "a boolean"
    if annotation is dict:
        return None if isinstance(value, dict) else "an object"
    if annotation is list:
        return None if isinstance(value, list) else "a list"
    return None


def _entry_error(where: str, index: int, fn_name: str | None, fld: str, message: str) -> TrajectoryError:
    who = f"entry {index}" + (f" ({fn_name})" if fn_name else "")
    return TrajectoryError(f"{where}{who}: field '{fld}': {message}")


def _parse_entry(raw: Any, index: int, where: str) -> TrajectoryEntry:
    if isinstance(raw, TrajectoryEntry):
        raw = raw.to_dict()
    if not isinstance(raw, dict):
        raise TrajectoryError(f"{where}entry {index}: must be an object, got {_type_name(raw)}")
    fn_name = raw.get("fn_name")
    name = fn_name if isinstance(fn_name, str) and fn_name in TRAJECTORY_FUNCTIONS else None

    def err(fld: str, message: str) -> TrajectoryError:
        return _entry_error(where, index, name, fld, message)

    unknown = [k for k in raw if k not in _ENTRY_FIELDS]
    if unknown:
        raise err(unknown[0], f"unknown field (known: {', '.join(_ENTRY_FIELDS)})")
    if "fn_name" not in raw:
        raise err("fn_name", f"missing (one of: {', '.join(TRAJECTORY_FUNCTIONS)})")
    if not isinstance(fn_name, str):
        raise err("fn_name", f"must be a string, got {_type_name(fn_name)}")
    if fn_name not in TRAJECTORY_FUNCTIONS:
        raise err("fn_name", f"unknown function '{fn_name}' (known: {', '.join(TRAJECTORY_FUNCTIONS)})")

    for key in ("prompt", "negative_prompt"):
        if raw.get(key) is not None and not isinstance(raw[key], str):
            raise err(key, f"must be a string or null, got {_type_name(raw[key])}")

    n_images = raw.get("n_images", DEFAULT_N_IMAGES)
    if n_images is None:
        n_images = DEFAULT_N_IMAGES
    if isinstance(n_images, bool) or not isinstance(n_images, int) or n_images < 1:
        raise err("n_images", f"must be a positive int, got {n_images!r}")

    snt = raw.get("surface_normal_threshold")
    if snt is not None and (not _is_number(snt) or not math.isfinite(snt)):
        raise err("surface_normal_threshold", f"must be a number or null (-1 disables the filter), got {snt!r}")

    fn_args = raw.get("fn_args", {})
    if fn_args is None:
        fn_args = {}
    if not isinstance(fn_args, dict):
        raise err("fn_args", f"must be an object, got {_type_name(fn_args)}")
    params = function_parameters(fn_name)
    for key, value in fn_args.items():
        if key not in params:
            raise err(f"fn_args.{key}", f"{fn_name} takes no argument '{key}' (arguments: {', '.join(params)})")
        expected = _check_value(value, params[key].annotation)
        if expected:
            raise err(f"fn_args.{key}", f"must be {expected}, got {value!r}")
    missing = [k for k, p in params.items() if p.default is inspect.Parameter.empty and k not in fn_args]
    if missing:
        raise err(f"fn_args.{missing[0]}", f"missing required argument of {fn_name}")

    adaptive_raw = raw.get("adaptive", [])
    if adaptive_raw is None:
        adaptive_raw = []
    if not isinstance(adaptive_raw, list):
        raise err("adaptive", f"must be a list of {{arg, delta, min, max}}, got {_type_name(adaptive_raw)}")
    adaptive = []
    for k, item in enumerate(adaptive_raw):
        fld = f"adaptive[{k}]"
        if isinstance(item, AdaptiveArg):
            item = item.to_dict()
        if not isinstance(item, dict):
            raise err(fld, f"must be an object {{arg, delta, min, max}}, got {_type_name(item)}")
        bad = [key for key in item if key not in ("arg", "delta", "min", "max")]
        if bad:
            raise err(f"{fld}.{bad[0]}", "unknown key (known: arg, delta, min, max)")
        for key in ("arg", "delta"):
            if key not in item:
                raise err(f"{fld}.{key}", "missing")
        arg = item["arg"]
        if not isinstance(arg, str) or arg not in params:
            raise err(f"{fld}.arg", f"{fn_name} takes no argument {arg!r} (arguments: {', '.join(params)})")
        if params[arg].annotation is not float:
            raise err(f"{fld}.arg", f"argument '{arg}' of {fn_name} is not a number")
        for key in ("delta", "min", "max"):
            v = item.get(key)
            if (key == "delta" or v is not None) and (not _is_number(v) or not math.isfinite(v)):
                raise err(f"{fld}.{key}", f"must be a number, got {v!r}")
        lo, hi = item.get("min"), item.get("max")
        if lo is not None and hi is not None and lo > hi:
            raise err(fld, f"min {lo} is larger than max {hi}")
        adaptive.append(AdaptiveArg(arg, item["delta"], lo, hi))

    entry = TrajectoryEntry(fn_name=fn_name, fn_args=copy.deepcopy(fn_args), n_images=n_images,
                            prompt=raw.get("prompt"), negative_prompt=raw.get("negative_prompt"),
                            surface_normal_threshold=snt, adaptive=adaptive)
    try:  # the arguments' values (e.g. interpolate's pose objects) are checked by evaluating the function
        for i in {0, n_images - 1}:
            pose = entry.pose(i)
            if not np.isfinite(pose).all():
                raise ValueError("the pose is not finite")
    except (ValueError, TypeError, KeyError) as e:
        raise err("fn_args", f"{fn_name} fails with these arguments: {e}") from None
    return entry


def load_trajectory(path_or_list: str | Path | list) -> list[TrajectoryEntry]:
    """Parse and validate a trajectory: a JSON file path, or an already loaded list of entry dicts (or
    :class:`TrajectoryEntry`). Raises :class:`TrajectoryError` with a one-line message."""
    where = ""
    data = path_or_list
    if isinstance(path_or_list, (str, Path)):
        path = Path(path_or_list)
        where = f"{path}: "
        text = read_user_text(path, "trajectory file", TrajectoryError)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise TrajectoryError(f"{path}: invalid JSON: {e.msg} at line {e.lineno}, column {e.colno}") from None
    if not isinstance(data, list):
        raise TrajectoryError(f"{where}a trajectory must be a JSON list of entries, got {_type_name(data)}")
    if not data:
        raise TrajectoryError(f"{where}a trajectory needs at least one entry")
    return [_parse_entry(raw, k, where) for k, raw in enumerate(data)]


def dumps_trajectory(entries: list[TrajectoryEntry]) -> str:
    """JSON text of a trajectory, one entry per line."""
    lines = [json.dumps(e.to_dict() if isinstance(e, TrajectoryEntry) else e) for e in entries]
    return "[\n" + ",\n".join("  " + line for line in lines) + "\n]\n"


def save_trajectory(entries: list[TrajectoryEntry], path: str | Path) -> None:
    """Write ``entries`` as a trajectory JSON file (lossless: :func:`load_trajectory` gives them back)."""
    entries = load_trajectory(list(entries))  # validate before writing
    Path(path).write_text(dumps_trajectory(entries))


# ----------------------------------------------------------------------------------------------------------
# Frames and prompts
# ----------------------------------------------------------------------------------------------------------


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
               n_images_override: int | None = None, max_trajectories: int | None = None,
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
        n = n_images_override or entry.n_images
        params = function_parameters(entry.fn_name)
        fn_args = {**{a.arg: params[a.arg].default for a in entry.adaptive}, **copy.deepcopy(entry.fn_args)}
        adaptive = [{"arg": a.arg, "delta": a.delta, "min": a.min, "max": a.max} for a in entry.adaptive]
        for i in range(n):
            pose = entry.pose(i, n)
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


# ----------------------------------------------------------------------------------------------------------
# Presets
# ----------------------------------------------------------------------------------------------------------

_ROOM_WORDS = [  # first match wins
    ("kitchen_living_room", r"kitchens?"),
    ("bathroom", r"bath ?rooms?|restrooms?|washrooms?|showers?|toilets?"),
    ("bedroom", r"bed ?rooms?|dormitory|dorm room"),
    ("library", r"librar(?:y|ies)|reading rooms?|bookstores?"),
    ("office", r"offices?|workspaces?|studys?|studio"),
    ("living_room", r"living ?rooms?|lounges?|sitting rooms?"),
]


def list_presets() -> list[str]:
    """Names of the packaged trajectory presets."""
    folder = resources.files("text2room") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def load_preset(name: str) -> list[TrajectoryEntry]:
    """The entries of the packaged preset ``name`` (see :func:`list_presets`)."""
    presets = list_presets()
    if name not in presets:
        raise TrajectoryError(f"unknown trajectory preset '{name}' (presets: {', '.join(presets)})")
    text = (resources.files("text2room") / "presets" / f"{name}.json").read_text()
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise TrajectoryError(f"preset {name}: invalid JSON: {e.msg} at line {e.lineno}, column {e.colno}") from None
    return load_trajectory_data(data, f"preset {name}")


def load_trajectory_data(data: Any, source: str) -> list[TrajectoryEntry]:
    """:func:`load_trajectory` of loaded JSON data, naming ``source`` in error messages."""
    try:
        return load_trajectory(data)
    except TrajectoryError as e:
        raise TrajectoryError(f"{source}: {e}") from None


def preset_for_prompt(prompt: str) -> str:
    """The preset whose room type the prompt names (kitchen -> kitchen_living_room; default living_room)."""
    text = prompt.lower()
    for name, pattern in _ROOM_WORDS:
        if re.search(rf"\b(?:{pattern})\b", text):
            return name
    return "living_room"


def resolve_trajectory(spec: str, prompt: str) -> list[TrajectoryEntry]:
    """Entries for ``spec``: 'auto' (preset chosen from the room words of ``prompt``), a preset name, or a
    path to a trajectory JSON file."""
    if spec == "auto":
        return load_preset(preset_for_prompt(prompt))
    if spec in list_presets():
        return load_preset(spec)
    path = Path(spec)
    if path.exists() or spec.endswith(".json") or "/" in spec or "\\" in spec:
        return load_trajectory(path)
    raise TrajectoryError(f"unknown trajectory '{spec}': not 'auto', a preset ({', '.join(list_presets())}) "
                          f"or an existing JSON file")
