"""The original Text2Room code's trajectory format (github lukasHoel/text2room, ``trajectory.json`` as in its
README's "Trajectory Format" and ``model/trajectories/examples``), read as it is.

**Its functions.** The original's public trajectory functions (``model/trajectories/trajectory_util.py``) are
registered here as ``original.<name>`` (e.g. ``original.forward``, ``original.rot_left_up_down``) with the
original's argument names and defaults (``height``, ``rot``, ``txmax``, ``tzmax``, ``radius``, ``phi``; metres
and degrees). Each evaluates the original's formula for frame ``i`` of ``n`` — a world-to-camera matrix in
PyTorch3D's convention (camera +x left, +y up, +z forward; column vectors; Euler XYZ rotations
``R = Rx(a) Ry(b) Rz(c)``) — and converts it once into ours (:mod:`text2room.camera`):

``E_ours = C @ E_original @ W^-1`` with ``C = diag(-1, -1, 1, 1)`` (camera: PyTorch3D -> OpenCV) and
``W = diag(-1, 1, -1, 1)`` (world: a half turn about +y, so the original's start camera, at the origin
looking along its +z, looks along our -z, i.e. yaw 0). Both are rotations: camera centres and viewing
directions are the original's, mapped by ``W``. Metres stay metres.

**Recognising the dialect.** An entry votes *original* if its ``fn_name`` exists only in the original
(``forward_small``, ``rot_left_up_down``, ...) or if it is a name both have (``forward``, ``backward``,
``sphere_rot``) and one of its ``fn_args`` is an argument of the original's function only (``rot``,
``txmax``); it votes *ours* if its ``fn_name`` or one of its ``fn_args`` exists only in ours. A file with an
original vote and no vote for ours is the original's dialect (its undecided entries are read as the
original's); a file with votes for both is refused, naming the entry; any other file is ours, unchanged.
``original.<name>`` always means the original's function, in a file of ours.

**Entries.** The original's keys act as in the original: ``n_images`` (default 10), ``prompt`` (an entry
without one takes the first entry's prompt, as the original's ``generate_scene.py`` does; if the first has
none, the run's prompt), ``negative_prompt``, ``surface_normal_threshold`` and ``adaptive``. A one-frame
entry ``original.start`` is put first: the original's start image, at its identity pose.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

PREFIX = "original."
START = "original.start"

#: camera frame PyTorch3D (+x left, +y up, +z forward) -> OpenCV (+x right, +y down, +z forward)
P3D_TO_OPENCV_CAMERA = np.diag([-1.0, -1.0, 1.0, 1.0])
#: world frame of the original (its start camera looks along +z) -> ours (the start camera looks along -z)
ORIGINAL_TO_OURS_WORLD = np.diag([-1.0, 1.0, -1.0, 1.0])


def from_pytorch3d(world_to_camera: np.ndarray) -> np.ndarray:
    """(4, 4) world-to-camera pose of the original (PyTorch3D camera frame, its world) -> ours (OpenCV camera
    frame, our world): ``C @ E @ W^-1`` (see the module docstring)."""
    return P3D_TO_OPENCV_CAMERA @ np.asarray(world_to_camera, dtype=np.float64) @ ORIGINAL_TO_OURS_WORLD.T


def _rotation_xyz(angles_deg) -> np.ndarray:
    """(3, 3) ``Rx(a) @ Ry(b) @ Rz(c)`` of Euler angles ``(a, b, c)`` in degrees (PyTorch3D's "XYZ")."""
    a, b, c = np.radians(np.asarray(angles_deg, dtype=np.float64))
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rx @ ry @ rz


def _extrinsics(angles_deg, translation) -> np.ndarray:
    """(4, 4) ``[R | T]`` with ``R`` from Euler XYZ degrees (the original's ``get_extrinsics``)."""
    E = np.eye(4)
    E[:3, :3] = _rotation_xyz(angles_deg)
    E[:3, 3] = translation
    return E


class FrameCountError(ValueError):
    """An original function cannot make this many frames (``n_images``)."""


def _check_frame(i: int, n: int, halves: bool) -> None:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive int, got {n!r}")
    if halves and n < 2:
        raise FrameCountError(f"the original's function needs at least 2 frames (it splits them into two "
                              f"halves), got {n}")
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < n:
        raise ValueError(f"frame index i must be an int in [0, {n - 1}], got {i!r}")


def _two_halves(i: int, n: int, ry_sign_first: float, tx=(0.0, 0.0), ty=(0.0, 0.0), tz=(0.0, 0.0),
                rx=(0.0, 0.0), ry=(0.0, 0.0), rz=(0.0, 0.0)) -> np.ndarray:
    """The original's ``_circle`` (``ry_sign_first`` +1) and ``_back_and_forth`` (-1): each value goes from
    its min to its max in steps of ``(max - min) / (n // 2)`` over the first ``n // 2`` frames, and again over
    the rest (``f = i mod (n // 2)``); the second half mirrors x translation, y translation and the
    rotations. (min, max) pairs; translations in metres, rotations in degrees. PyTorch3D world-to-camera."""
    _check_frame(i, n, halves=True)
    half = n // 2
    f = i % half
    tx_, ty_, tz_, rx_, ry_, rz_ = (lo + f * (hi - lo) / half for lo, hi in (tx, ty, tz, rx, ry, rz))
    if i < half:
        return _extrinsics((rx_, ry_sign_first * ry_, rz_), (-tx_, ty_, tz_))
    return _extrinsics((-rx_, -ry_sign_first * ry_, -rz_), (tx_, -ty_, tz_))


def _circle(i, n, **ranges) -> np.ndarray:
    return _two_halves(i, n, 1.0, **ranges)


def _back_and_forth(i, n, **ranges) -> np.ndarray:
    return _two_halves(i, n, -1.0, **ranges)


def _rot_left(i: int, n: int, ty: float, rx: float) -> np.ndarray:
    """The original's ``_rot_left``: a full turn in whole degrees (``i * 360 // n``, floored) at height
    translation ``ty``, pitched by ``rx`` degrees. PyTorch3D world-to-camera."""
    _check_frame(i, n, halves=False)
    angle = int(i) * 360 // int(n)
    return _extrinsics((rx, -angle, 0.0), (0.0, ty, 0.0))


def _spherical_camera_to_world(theta_deg: float, phi_deg: float, radius: float) -> np.ndarray:
    """The original's ``pose_spherical``: ``rot_theta(θ) @ rot_phi(φ) @ trans_z(radius)`` with its
    translation negated (camera-to-world, PyTorch3D)."""
    th, ph = math.radians(theta_deg), math.radians(phi_deg)
    rot_theta = np.array([[math.cos(th), 0, -math.sin(th)], [0, 1, 0], [math.sin(th), 0, math.cos(th)]])
    rot_phi = np.array([[1, 0, 0], [0, math.cos(ph), -math.sin(ph)], [0, math.sin(ph), math.cos(ph)]])
    c2w = np.eye(4)
    c2w[:3, :3] = rot_theta @ rot_phi
    c2w[:3, 3] = -(c2w[:3, :3] @ np.array([0.0, 0.0, radius]))
    return c2w


def _sphere(i: int, n: int, radius: float, height: float, phi: float, double: bool) -> np.ndarray:
    """The original's ``_sphere_rot_xz`` / ``_double_sphere_rot_xz``: azimuth ``i * 360 / n`` degrees, the
    elevation ``phi`` signed by ``height`` (0 when ``height`` is 0), the centre's y replaced by ``height``
    (double: every even frame at the origin instead). PyTorch3D world-to-camera."""
    _check_frame(i, n, halves=False)
    elevation = phi if height > 0 else -phi if height < 0 else 0.0
    c2w = _spherical_camera_to_world(i * 360 / n, elevation, radius)
    if double and i % 2 == 0:
        c2w[:3, 3] = 0.0
    else:
        c2w[1, 3] = height
    return np.linalg.inv(c2w)


# ---------------------------------------------------------------- the original's public functions (ours)
# Each returns our (4, 4) world-to-camera pose of frame i of n; arguments as the original's (metres, degrees).

def _walk(i, n, tx, tz, ry, height, rot) -> np.ndarray:
    return from_pytorch3d(_circle(i, n, tx=(0.0, tx), tz=(0.0, tz), ty=(height, height), rx=(rot, rot), ry=ry))


def _sweep(i, n, tz, ry, height, rot) -> np.ndarray:
    return from_pytorch3d(_back_and_forth(i, n, tz=(0.0, tz), ty=(height, height), rx=(rot, rot), ry=ry))


def forward(i: int, n: int, height: float = 0.0, rot: float = 0.0, txmax: float = 2.0) -> np.ndarray:
    """The original's ``forward``: yaw 45..90 degrees right and left, moving up to ``txmax`` metres sideways;
    ``height`` (metres, positive = down in the first half) and ``rot`` (degrees, positive = up) mirrored in
    the second half."""
    return _walk(i, n, txmax, 0.0, (45.0, 90.0), height, rot)


def forward_small(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``forward_small``: ``forward`` with ``txmax`` 0.5."""
    return _walk(i, n, 0.5, 0.0, (45.0, 90.0), height, rot)


def left_right(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``left_right``: ``forward``'s turns, moving up to 2 metres along its z instead."""
    return _walk(i, n, 0.0, 2.0, (45.0, 90.0), height, rot)


def backward(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``backward``: ``forward`` with ``txmax`` -2."""
    return _walk(i, n, -2.0, 0.0, (45.0, 90.0), height, rot)


def backward2(i: int, n: int, height: float = 0.0, rot: float = 0.0, txmax: float = 1.0) -> np.ndarray:
    """The original's ``backward2``: yaw 180..225 degrees, moving up to ``txmax`` metres."""
    return _walk(i, n, txmax, 0.0, (180.0, 225.0), height, rot)


def backward2_small(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``backward2_small``: ``backward2`` with ``txmax`` 0.5."""
    return _walk(i, n, 0.5, 0.0, (180.0, 225.0), height, rot)


def backward3(i: int, n: int, height: float = 0.0, rot: float = 0.0, txmax: float = 1.0) -> np.ndarray:
    """The original's ``backward3``: yaw 225..270 degrees, moving up to ``txmax`` metres."""
    return _walk(i, n, txmax, 0.0, (225.0, 270.0), height, rot)


def backward3_small(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``backward3_small``: ``backward3`` with ``txmax`` 0.5."""
    return _walk(i, n, 0.5, 0.0, (225.0, 270.0), height, rot)


def rot_left_up_down(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``rot_left_up_down``: a full turn in place at ``height``, pitched by ``rot`` degrees."""
    return from_pytorch3d(_rot_left(i, n, ty=height, rx=rot))


def back_and_forth_forward(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``back_and_forth_forward``: yaw 15..60 degrees, moving up to -2 metres along its z."""
    return _sweep(i, n, -2.0, (15.0, 60.0), height, rot)


def back_and_forth_backward(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``back_and_forth_backward``: yaw -165..-120 degrees, moving up to -2 metres."""
    return _sweep(i, n, -2.0, (-165.0, -120.0), height, rot)


def back_and_forth_forward_reverse(i: int, n: int, height: float = 0.0, rot: float = 0.0,
                                   tzmax: float = 2.0) -> np.ndarray:
    """The original's ``back_and_forth_forward_reverse``: yaw -60..-15 degrees, moving up to ``tzmax``."""
    return _sweep(i, n, tzmax, (-60.0, -15.0), height, rot)


def back_and_forth_forward_reverse_small(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``back_and_forth_forward_reverse_small``: ``tzmax`` 0.5."""
    return _sweep(i, n, 0.5, (-60.0, -15.0), height, rot)


def back_and_forth_backward_reverse(i: int, n: int, height: float = 0.0, rot: float = 0.0,
                                    tzmax: float = 2.0) -> np.ndarray:
    """The original's ``back_and_forth_backward_reverse``: yaw 120..165 degrees, moving up to ``tzmax``."""
    return _sweep(i, n, tzmax, (120.0, 165.0), height, rot)


def back_and_forth_backward_reverse_small(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``back_and_forth_backward_reverse_small``: ``tzmax`` 0.5."""
    return _sweep(i, n, 0.5, (120.0, 165.0), height, rot)


def back_and_forth_backward_reverse2(i: int, n: int, height: float = 0.0, rot: float = 0.0) -> np.ndarray:
    """The original's ``back_and_forth_backward_reverse2``: yaw 60..165 degrees, moving up to 3 metres."""
    return _sweep(i, n, 3.0, (60.0, 165.0), height, rot)


def sphere_rot(i: int, n: int, radius: float = 4.0, height: float = 0.0, phi: float = 20.0) -> np.ndarray:
    """The original's ``sphere_rot``: a full orbit of ``radius`` metres looking at the vertical axis, the camera
    at height ``height`` metres (positive = up), looking down by ``phi`` degrees when ``height`` is positive,
    up when it is negative, level when it is 0."""
    return from_pytorch3d(_sphere(i, n, radius, height, phi, double=False))


def double_rot(i: int, n: int, radius: float = 4.0, height: float = 0.0, phi: float = 2.0) -> np.ndarray:
    """The original's ``double_rot``: ``sphere_rot``, every even frame moved to the origin."""
    return from_pytorch3d(_sphere(i, n, radius, height, phi, double=True))


def start(i: int, n: int) -> np.ndarray:
    """The original's start pose (its start image): the identity in its convention, at our origin looking
    along -z (yaw 0). One frame: the ``n_images`` override does not apply to it."""
    _check_frame(i, n, halves=False)
    return from_pytorch3d(np.eye(4))


ORIGINAL_FUNCTIONS = {
    "forward": forward, "forward_small": forward_small, "left_right": left_right, "backward": backward,
    "backward2": backward2, "backward2_small": backward2_small, "backward3": backward3,
    "backward3_small": backward3_small, "rot_left_up_down": rot_left_up_down,
    "back_and_forth_forward": back_and_forth_forward, "back_and_forth_backward": back_and_forth_backward,
    "back_and_forth_forward_reverse": back_and_forth_forward_reverse,
    "back_and_forth_forward_reverse_small": back_and_forth_forward_reverse_small,
    "back_and_forth_backward_reverse": back_and_forth_backward_reverse,
    "back_and_forth_backward_reverse_small": back_and_forth_backward_reverse_small,
    "back_and_forth_backward_reverse2": back_and_forth_backward_reverse2,
    "sphere_rot": sphere_rot, "double_rot": double_rot,
}
"""The original's public trajectory functions by their names there (registered as ``original.<name>``)."""


def _arg_names(fn) -> set[str]:
    import inspect

    return set(list(inspect.signature(fn).parameters)[2:])


def entry_dialect(raw: Any, ours: dict) -> tuple[str | None, str]:
    """('original' | 'ours' | None, the reason) of one raw entry (see the module docstring); ``ours`` maps our
    function names to functions."""
    if not isinstance(raw, dict) or not isinstance(raw.get("fn_name"), str):
        return None, ""
    name = raw["fn_name"]
    args = raw["fn_args"] if isinstance(raw.get("fn_args"), dict) else {}
    if name.startswith(PREFIX) or (name in ours and name not in ORIGINAL_FUNCTIONS):
        return ("ours", f"function '{name}'") if name in ours else (None, "")
    if name not in ORIGINAL_FUNCTIONS:
        return None, ""
    if name not in ours:
        return "original", f"function '{name}'"
    theirs, mine = _arg_names(ORIGINAL_FUNCTIONS[name]), _arg_names(ours[name])
    for key in args:
        if key in theirs and key not in mine:
            return "original", f"argument '{key}' of {name}"
        if key in mine and key not in theirs:
            return "ours", f"argument '{key}' of {name}"
    return None, ""


def detect_dialect(data: list, ours: dict, where: str = "") -> str:
    """'original' or 'ours' for a list of raw entries; a file that mixes them raises ``ValueError`` with a
    one-line message naming the entry."""
    first: tuple[int, str, str] | None = None
    for k, raw in enumerate(data):
        dialect, why = entry_dialect(raw, ours)
        if dialect is None:
            continue
        if first is None:
            first = (k, dialect, why)
        elif dialect != first[1]:
            names = {"original": "the original Text2Room's format", "ours": "text2room's format"}
            raise ValueError(
                f"{where}entry {k} ({raw['fn_name']}): {names[dialect]} ({why}), but entry {first[0]} is in "
                f"{names[first[1]]} ({first[2]}): a file uses one of the two (in ours, the original's functions "
                f"are 'original.<name>')")
    return first[1] if first is not None else "ours"


def convert_entries(data: list) -> list[Any]:
    """The raw entries of an original-dialect file as raw entries of ours: ``fn_name`` prefixed with
    ``original.``, the first entry's prompt given to entries without one, and the start entry first.
    Everything else as it is (validated afterwards like any entry of ours); non-objects are left for the
    validation to report."""
    first_prompt = data[0].get("prompt") if isinstance(data[0], dict) else None
    out: list[Any] = []
    for raw in data:
        if not isinstance(raw, dict):
            out.append(raw)
            continue
        entry = dict(raw)
        if isinstance(entry.get("fn_name"), str) and entry["fn_name"] in ORIGINAL_FUNCTIONS:
            entry["fn_name"] = PREFIX + entry["fn_name"]
        if entry.get("prompt") is None and first_prompt is not None:
            entry["prompt"] = first_prompt
        out.append(entry)
    return out


def start_entry(data: list) -> dict:
    """The raw start entry of an original-dialect file: one frame at the start pose, with the first entry's
    prompt (the original generates its start image from it)."""
    first_prompt = data[0].get("prompt") if isinstance(data[0], dict) else None
    return {"fn_name": START, "n_images": 1, "prompt": first_prompt}
