"""Regenerate the trajectory presets in src/text2room/presets/ (run: python scripts/make_presets.py).

Every preset follows the generation-stage recipe of §3.4 and the supplement: a forward view at eye height,
then chunks generated in a circular motion (each starts facing mostly unobserved walls and then orbits back
into the chunk), wall passes at other heights, floor- and ceiling-looking trajectories with their own
prompts, and circle / back-and-forth moves at heights -0.3..0.3 m for side walls and behind furniture.
All cameras stay within 1.0 m of the vertical axis through the origin and at heights in [-0.5, 0.5] m,
including after the adaptive radius steps (max 1.0).
"""

from __future__ import annotations

import math
from pathlib import Path

from text2room.trajectories import dumps_trajectory, load_trajectory

OUT = Path(__file__).resolve().parents[1] / "src" / "text2room" / "presets"
FLOOR = {"prompt": "floor in a single color", "negative_prompt": "furniture, objects, text, blurry"}
CEILING = {"prompt": "ceiling in a single color", "negative_prompt": "furniture, objects, text, blurry"}
ADAPTIVE = [{"arg": "radius", "delta": 0.3, "max": 1.0}]
KITCHEN = "{prompt}, kitchen area with kitchen cabinets, a countertop, a stove and a sink"
LIVING = "{prompt}, living room area with a sofa, a coffee table, a rug and armchairs"


def r(v: float) -> float:
    return round(v, 3)


def heading(yaw: float) -> tuple[float, float]:
    a = math.radians(yaw)
    return -math.sin(a), -math.cos(a)


def build(direction: int = 1, start: float = 0.0, chunk_radius: float = 0.5, chunk_step: float = 52.0,
          chunk_sweep: float = 30.0, upper_pitch: float = 15.0, lower_pitch: float = -15.0,
          halves: tuple[str, str] | None = None) -> list[dict]:
    """``halves``: (prompt facing the front half (yaw in (-90, 90) around ``start``), prompt facing the back)."""

    def room(yaw: float) -> dict:
        if halves is None:
            return {}
        front = math.cos(math.radians(yaw - start)) > 1e-9
        return {"prompt": halves[0] if front else halves[1]}

    def sweeps(make, yaw0: float, total: float) -> list[dict]:
        """One 360° sweep of the view from yaw ``yaw0``, or (with ``halves``) two 170° sweeps, one across
        each half of the room, with that half's prompt."""
        if halves is None:
            return [make(yaw0, total, 10)]
        sign = 1 if total > 0 else -1
        first, second = start - sign * 85, start + sign * 95
        return [make(first, sign * 170, 10) | room(first), make(second, sign * 170, 10) | room(second)]

    d = direction
    entries = []
    # 1. The start view: eye height, looking ahead; walk forward into it.
    bx, bz = heading(start)
    entries.append({"fn_name": "forward", "fn_args": {"yaw": r(start), "x": r(-0.3 * bx), "z": r(-0.3 * bz),
                                                      "distance": 0.6}} | room(start))
    # 2. Chunks in a circular motion: face mostly unobserved walls, then orbit back into the chunk.
    for k in range(1, 7):
        yaw = start + d * chunk_step * k
        entries.append({"fn_name": "sphere_rot",
                        "fn_args": {"radius": chunk_radius, "start_yaw": r(yaw), "angle": r(-d * chunk_sweep)},
                        "adaptive": ADAPTIVE} | room(yaw))
    # 3. Upper and lower wall passes.
    entries += sweeps(lambda y, a, n: {"fn_name": "rot_left", "fn_args": {"start_yaw": r(y), "angle": r(a),
                                       "pitch": upper_pitch, "height": 0.3}, "n_images": n}, start + 20, d * 360)
    entries += sweeps(lambda y, a, n: {"fn_name": "rot_left", "fn_args": {"start_yaw": r(y), "angle": r(a),
                                       "pitch": lower_pitch, "height": -0.3}, "n_images": n}, start - 20, d * 360)
    # 4. Floor: orbit looking down at a centre below the eye, then a steep turn in place.
    for k in range(4):
        entries.append({"fn_name": "sphere_rot", "fn_args": {"radius": 0.8, "phi": 45, "height": -0.3,
                        "start_yaw": r(start + d * 90 * k), "angle": r(d * 90)}, "adaptive": ADAPTIVE} | FLOOR)
    entries.append({"fn_name": "rot_left", "fn_args": {"start_yaw": r(start + 45), "angle": r(d * 360),
                    "pitch": -65, "height": 0.3}} | FLOOR)
    # 5. Ceiling: orbit looking up at a centre above the eye, then a steep turn in place.
    for k in range(2):
        entries.append({"fn_name": "sphere_rot", "fn_args": {"radius": 0.8, "phi": -45, "height": 0.3,
                        "start_yaw": r(start + d * 180 * k), "angle": r(d * 180)}, "adaptive": ADAPTIVE} | CEILING)
    entries.append({"fn_name": "rot_left", "fn_args": {"start_yaw": r(start - 45), "angle": r(d * 360),
                    "pitch": 65, "height": -0.3}} | CEILING)
    # 6. Side walls and behind furniture: circles near the cylinder's edge and sideways back-and-forth moves.
    entries += sweeps(lambda y, a, n: {"fn_name": "circle", "fn_args": {"radius": 0.8, "height": -0.3,
                      "start_angle": r(y), "angle": r(a), "look_offset": 0, "pitch": -10}, "n_images": n},
                      start, d * 360)
    entries += sweeps(lambda y, a, n: {"fn_name": "circle", "fn_args": {"radius": 0.8, "height": 0.3,
                      "start_angle": r(y - d * 60), "angle": r(a), "look_offset": r(d * 60), "pitch": 10},
                      "n_images": n}, start + 90, d * 360)
    for yaw in (start + 135, start - 135):
        mx, mz = heading(yaw + 90)
        entries.append({"fn_name": "back_and_forth", "fn_args": {"yaw": r(yaw), "x": r(-0.4 * mx), "z": r(-0.4 * mz),
                        "distance": 0.8, "move_offset": 90, "turn": r(d * 20)}} | room(yaw))
    for e in entries:  # drop the default n_images
        if e.get("n_images") == 10:
            del e["n_images"]
    return entries


PRESETS = {
    "living_room": build(direction=1, start=0.0),
    "bedroom": build(direction=-1, start=0.0),
    "bathroom": build(direction=1, start=0.0, chunk_radius=0.4, lower_pitch=-25.0),
    "office": build(direction=-1, start=90.0),
    "library": build(direction=1, start=0.0, upper_pitch=25.0),
    "kitchen_living_room": build(direction=1, start=0.0, halves=(KITCHEN, LIVING)),
}


if __name__ == "__main__":
    OUT.mkdir(parents=True, exist_ok=True)
    for name, raw in PRESETS.items():
        entries = load_trajectory(raw)
        (OUT / f"{name}.json").write_text(dumps_trajectory(entries))
        print(f"{name}: {len(entries)} trajectories, {sum(e.n_images for e in entries)} frames")
