"""Trajectory functions: ``fn(i, n, **fn_args) -> (4, 4)`` world-to-camera pose of frame ``i`` of ``n``.

Metres and degrees; OpenCV camera frame, world +y up (:mod:`text2room.camera`). Yaw 0 looks along world -z,
positive yaw turns left (counter-clockwise seen from above), positive pitch looks up. Frame ``i`` sits at
the fraction ``t = i / (n - 1)`` of the way from the start to the end pose (``t = 0`` when ``n == 1``).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable
from typing import Any, TypeGuard

import numpy as np

from ..camera import pose_from_yaw_pitch
from . import original as _original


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


def forward(i: int, n: int, *, yaw: float = 0.0, pitch: float = 0.0, height: float = 0.0, x: float = 0.0,
            z: float = 0.0, distance: float = 1.0, turn: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Walk ``distance`` metres along heading ``yaw`` from ``(x, height, z)`` while turning.

    The camera moves along the fixed heading ``yaw`` (degrees); its view turns from ``yaw`` to ``yaw + turn``
    (degrees, positive = left) and tilts from ``pitch`` to ``pitch + tilt`` (degrees, positive = up).
    A negative ``distance`` walks backwards.
    """
    t = _fraction(i, n)
    position = np.array([x, height, z], dtype=np.float64) + t * distance * _heading(yaw)
    return pose_from_yaw_pitch(position, yaw + t * turn, pitch + t * tilt)


def backward(i: int, n: int, *, yaw: float = 0.0, pitch: float = 0.0, height: float = 0.0, x: float = 0.0,
             z: float = 0.0, distance: float = 1.0, turn: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Step ``distance`` metres backwards (away from heading ``yaw``) from ``(x, height, z)``, still looking
    along ``yaw`` (turning by ``turn`` and tilting by ``tilt`` degrees on the way): :func:`forward` with
    ``-distance``."""
    return forward(i, n, yaw=yaw, pitch=pitch, height=height, x=x, z=z, distance=-distance, turn=turn,
                   tilt=tilt)


def rot_left(i: int, n: int, *, start_yaw: float = 0.0, angle: float = 90.0, pitch: float = 0.0,
             height: float = 0.0, x: float = 0.0, z: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Rotate in place at ``(x, height, z)``: yaw goes from ``start_yaw`` to ``start_yaw + angle`` (degrees,
    turning left for positive ``angle``) while pitch goes from ``pitch`` to ``pitch + tilt`` (degrees)."""
    t = _fraction(i, n)
    return pose_from_yaw_pitch([x, height, z], start_yaw + t * angle, pitch + t * tilt)


def rot_right(i: int, n: int, *, start_yaw: float = 0.0, angle: float = 90.0, pitch: float = 0.0,
              height: float = 0.0, x: float = 0.0, z: float = 0.0, tilt: float = 0.0) -> np.ndarray:
    """Rotate in place at ``(x, height, z)``: yaw goes from ``start_yaw`` to ``start_yaw - angle`` (degrees,
    turning right for positive ``angle``) while pitch goes from ``pitch`` to ``pitch + tilt`` (degrees)."""
    return rot_left(i, n, start_yaw=start_yaw, angle=-angle, pitch=pitch, height=height, x=x, z=z, tilt=tilt)


def sphere_rot(i: int, n: int, *, radius: float = 0.5, phi: float = 0.0, start_yaw: float = 0.0,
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


def circle(i: int, n: int, *, radius: float = 0.5, height: float = 0.0, start_angle: float = 0.0,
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


def back_and_forth(i: int, n: int, *, yaw: float = 0.0, pitch: float = 0.0, height: float = 0.0, x: float = 0.0,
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


def _is_number(v: Any) -> TypeGuard[int | float]:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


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
    **{_original.PREFIX + name: fn for name, fn in _original.ORIGINAL_FUNCTIONS.items()},
    _original.START: _original.start,
}
"""fn_name -> ``fn(i, n, **fn_args) -> (4, 4)`` world-to-camera pose. ``original.<name>``: the original
Text2Room code's functions (:mod:`.original`)."""

OWN_FUNCTIONS = [name for name in TRAJECTORY_FUNCTIONS if not name.startswith(_original.PREFIX)]
"""The names of our own trajectory functions (without the original's)."""


def function_parameters(fn_name: str) -> dict[str, inspect.Parameter]:
    """The ``fn_args`` a trajectory function takes (everything after ``i, n``), by name."""
    fn = TRAJECTORY_FUNCTIONS[fn_name]
    params = list(inspect.signature(fn, eval_str=True).parameters.values())
    return {p.name: p for p in params[2:]}
