import json
import math

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, camera_center, pose_from_yaw_pitch, project, yaw_pitch_of
from text2room.trajectories import (
    CEILING_PROMPT,
    FLOOR_CEILING_NEGATIVE_PROMPT,
    TRAJECTORY_FUNCTIONS,
    TrajectoryEntry,
    TrajectoryError,
    advance_adaptive,
    frame_centers,
    frames_for,
    function_parameters,
    list_presets,
    load_preset,
    load_trajectory,
    looks_at_floor_or_ceiling,
    pose_with_adaptive,
    preset_for_prompt,
    prompt_for_view,
    resolve_trajectory,
    save_trajectory,
)

REQUIRED_PRESETS = {"living_room", "bedroom", "bathroom", "office", "library", "kitchen_living_room"}

FULL_ENTRIES = [
    {"fn_name": "forward", "fn_args": {"yaw": 0, "distance": 0.6, "z": 0.3}},
    {"prompt": "a kitchen, {prompt}", "negative_prompt": "people, {negative_prompt}", "n_images": 4,
     "surface_normal_threshold": -1, "fn_name": "sphere_rot",
     "fn_args": {"radius": 0.5, "phi": 10.0, "start_yaw": 52, "angle": -30},
     "adaptive": [{"arg": "radius", "delta": 0.3, "min": 0.2, "max": 1.0}]},
    {"fn_name": "interpolate", "n_images": 3, "surface_normal_threshold": 0.2,
     "fn_args": {"start": {"position": [0, 0, 0], "yaw": 170, "pitch": 0},
                 "end": {"position": [0.5, 0.1, -0.5], "yaw": -170, "pitch": -20}}},
]

# Arguments for every trajectory function, several per function.
FUNCTION_CASES = [
    ("forward", {}), ("forward", {"yaw": 73, "pitch": -20, "distance": -0.4, "turn": 45, "tilt": 10, "x": 0.2}),
    ("backward", {"yaw": -30, "distance": 0.5}),
    ("rot_left", {"pitch": 35, "height": 0.2, "angle": 270}), ("rot_right", {"start_yaw": 10, "tilt": -40}),
    ("sphere_rot", {"radius": 0.8, "phi": 45, "height": -0.3}), ("sphere_rot", {"phi": -30, "pitch_offset": 5}),
    ("circle", {"radius": 0.7, "look_offset": 90, "pitch": -10}), ("circle", {"look_offset": 180}),
    ("back_and_forth", {"yaw": 120, "move_offset": 90, "turn": 30}),
    ("interpolate", {"start": {"position": [0, 0, 0], "yaw": 0, "pitch": 0},
                     "end": {"position": [1, 0.2, 0], "yaw": 90, "pitch": 30}}),
]


def write(tmp_path, data, name="traj.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def check_rigid(E):
    assert E.shape == (4, 4)
    assert np.allclose(E[3], [0, 0, 0, 1])
    R = E[:3, :3]
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(R), 1.0)


def position(E):
    return camera_center(E)


# ---------------------------------------------------------------------------------------------------- format


def test_round_trip_is_lossless(tmp_path):
    entries = load_trajectory(FULL_ENTRIES)
    path = tmp_path / "out.json"
    save_trajectory(entries, path)
    again = load_trajectory(path)
    assert again == entries
    assert again[1].adaptive[0].min == 0.2 and again[1].surface_normal_threshold == -1
    for a, b in zip(entries, again, strict=True):
        for i in range(a.n_images):
            assert np.array_equal(a.pose(i), b.pose(i))
    save_trajectory(again, tmp_path / "out2.json")
    assert (tmp_path / "out2.json").read_text() == path.read_text()


def test_preset_round_trip(tmp_path):
    entries = load_preset("kitchen_living_room")
    save_trajectory(entries, tmp_path / "p.json")
    assert load_trajectory(tmp_path / "p.json") == entries


def test_defaults_of_optional_fields():
    (e,) = load_trajectory([{"fn_name": "rot_left"}])
    assert e == TrajectoryEntry(fn_name="rot_left")
    assert e.n_images == 10 and e.prompt is None and e.negative_prompt is None and e.adaptive == []


# ---------------------------------------------------------------------------------------------------- functions


@pytest.mark.parametrize("fn_name,args", FUNCTION_CASES)
def test_functions_give_rigid_poses(fn_name, args):
    fn = TRAJECTORY_FUNCTIONS[fn_name]
    for n in (1, 2, 7):
        for i in range(n):
            check_rigid(fn(i, n, **args))
    with pytest.raises(ValueError):
        fn(3, 3, **args)


def test_registry_covers_the_paper_moves():
    assert {"forward", "rot_left", "rot_right", "sphere_rot", "circle", "back_and_forth", "interpolate"} <= set(
        TRAJECTORY_FUNCTIONS)
    for name, fn in TRAJECTORY_FUNCTIONS.items():
        assert fn.__doc__, name


def test_interpolate_hits_start_and_end_and_takes_the_short_arc():
    start = {"position": [0.1, 0.0, 0.2], "yaw": 170, "pitch": 10}
    end = {"position": [-0.4, 0.3, -0.5], "yaw": -170, "pitch": -30}
    fn = TRAJECTORY_FUNCTIONS["interpolate"]
    assert np.allclose(fn(0, 5, start, end), pose_from_yaw_pitch([0.1, 0.0, 0.2], 170, 10))
    assert np.allclose(fn(4, 5, start, end), pose_from_yaw_pitch([-0.4, 0.3, -0.5], -170, -30))
    yaw, pitch = yaw_pitch_of(fn(2, 5, start, end))
    assert abs(abs(yaw) - 180) < 1e-6 and pitch == pytest.approx(-10)
    assert np.allclose(position(fn(2, 5, start, end)), [-0.15, 0.15, -0.15])


def test_rotations_turn_the_right_way():
    yaws_left = [yaw_pitch_of(TRAJECTORY_FUNCTIONS["rot_left"](i, 5, angle=80, pitch=20))[0] for i in range(5)]
    yaws_right = [yaw_pitch_of(TRAJECTORY_FUNCTIONS["rot_right"](i, 5, angle=80))[0] for i in range(5)]
    assert np.allclose(yaws_left, [0, 20, 40, 60, 80])
    assert np.allclose(yaws_right, [0, -20, -40, -60, -80])
    assert yaw_pitch_of(TRAJECTORY_FUNCTIONS["rot_left"](0, 5, pitch=20))[1] == pytest.approx(20)
    # positive yaw turns left: facing -z with +x on the right, a quarter turn left faces -x
    d = np.linalg.inv(TRAJECTORY_FUNCTIONS["rot_left"](4, 5, angle=90))[:3, 2]
    assert np.allclose(d, [-1, 0, 0])


def test_sphere_rot_looks_at_the_centre_from_radius_behind():
    for radius in (0.3, 0.8):
        for i in range(4):
            E = TRAJECTORY_FUNCTIONS["sphere_rot"](i, 4, radius=radius, phi=30, height=-0.2, start_yaw=40, angle=90)
            c = position(E)
            centre = np.array([0, -0.2, 0])
            assert np.linalg.norm(c - centre) == pytest.approx(radius)
            look = np.linalg.inv(E)[:3, 2]
            assert np.allclose(look, (centre - c) / radius)
            assert c[1] == pytest.approx(-0.2 + radius * math.sin(math.radians(30)))
    yaw, pitch = yaw_pitch_of(TRAJECTORY_FUNCTIONS["sphere_rot"](0, 4, phi=30, pitch_offset=30, start_yaw=40))
    assert yaw == pytest.approx(40) and pitch == pytest.approx(0)


def test_circle_forward_and_back_and_forth_positions():
    for i in range(6):
        c = position(TRAJECTORY_FUNCTIONS["circle"](i, 6, radius=0.7, height=0.3))
        assert math.hypot(c[0], c[2]) == pytest.approx(0.7) and c[1] == pytest.approx(0.3)
    # look_offset 0 looks outward
    E = TRAJECTORY_FUNCTIONS["circle"](0, 6, radius=0.7, start_angle=90)
    assert np.allclose(position(E), [-0.7, 0, 0]) and np.allclose(np.linalg.inv(E)[:3, 2], [-1, 0, 0])
    fwd = TRAJECTORY_FUNCTIONS["forward"]
    assert np.allclose(position(fwd(0, 3, z=0.3, distance=0.6)), [0, 0, 0.3])
    assert np.allclose(position(fwd(2, 3, z=0.3, distance=0.6)), [0, 0, -0.3])
    assert yaw_pitch_of(fwd(2, 3, turn=30))[0] == pytest.approx(30)
    assert np.allclose(position(TRAJECTORY_FUNCTIONS["backward"](2, 3, distance=0.5)), [0, 0, 0.5])
    bf = TRAJECTORY_FUNCTIONS["back_and_forth"]
    assert np.allclose(position(bf(0, 5, distance=0.8, move_offset=90)), 0)
    assert np.allclose(position(bf(2, 5, distance=0.8, move_offset=90)), [-0.8, 0, 0])
    assert np.allclose(position(bf(4, 5, distance=0.8, move_offset=90)), 0)


# ---------------------------------------------------------------------------------------------------- frames


def test_frames_for_expands_in_order_with_overrides():
    entries = load_trajectory(FULL_ENTRIES)
    frames = frames_for(entries, "a cozy room", "blurry")
    assert len(frames) == 10 + 4 + 3
    assert [(f.trajectory_index, f.frame_index) for f in frames[9:12]] == [(0, 9), (1, 0), (1, 1)]
    assert frames[0].prompt == "a cozy room" and frames[0].negative_prompt == "blurry"
    assert frames[10].prompt == "a kitchen, a cozy room" and frames[10].negative_prompt == "people, blurry"
    assert frames[10].surface_normal_threshold == -1 and frames[0].surface_normal_threshold is None
    assert np.array_equal(frames[11].world_to_camera, entries[1].pose(1))
    frames = frames_for(entries, "p", "n", n_images_override=2, max_trajectories=2)
    assert len(frames) == 4 and all(f.n_frames == 2 for f in frames)
    assert np.allclose(frames[1].world_to_camera, entries[0].pose(1, 2))
    with pytest.raises(TrajectoryError):
        frames_for(entries, "p", "n", n_images_override=0)


def test_floor_and_ceiling_prompt_rule():
    assert looks_at_floor_or_ceiling(pose_from_yaw_pitch([0, 0, 0], 10, -40)) == "floor"
    assert looks_at_floor_or_ceiling(pose_from_yaw_pitch([0, 0, 0], 10, 40)) == "ceiling"
    assert looks_at_floor_or_ceiling(pose_from_yaw_pitch([0, 0, 0], 10, -20)) is None
    assert looks_at_floor_or_ceiling(pose_from_yaw_pitch([0, 0, 0], 10, -20), threshold_deg=10) == "floor"
    entries = load_trajectory([
        {"fn_name": "rot_left", "n_images": 2, "fn_args": {"pitch": -40}},
        {"fn_name": "rot_left", "n_images": 2, "fn_args": {"pitch": 40}},
        {"fn_name": "rot_left", "n_images": 2, "fn_args": {"pitch": 5}},
        {"fn_name": "rot_left", "n_images": 2, "fn_args": {"pitch": -40}, "prompt": "floor in a single color"},
    ])
    f = frames_for(entries, "a bedroom with a bed", "blurry")
    assert f[0].prompt == "the floor of a bedroom with a bed, plain floor, no furniture"
    assert f[0].negative_prompt == FLOOR_CEILING_NEGATIVE_PROMPT and f[0].looks_at == "floor"
    assert f[2].prompt == CEILING_PROMPT.replace("{prompt}", "a bedroom with a bed") and f[2].looks_at == "ceiling"
    assert f[2].negative_prompt == FLOOR_CEILING_NEGATIVE_PROMPT
    assert f[4].prompt == "a bedroom with a bed" and f[4].negative_prompt == "blurry"
    assert f[6].prompt == "floor in a single color" and f[6].negative_prompt == "blurry"
    f = frames_for(entries, "a bedroom", "blurry", prompt_engineering=False)
    assert f[0].prompt == "a bedroom" and f[0].negative_prompt == "blurry"


def test_prompt_for_view():
    down, level = pose_from_yaw_pitch([0, 0, 0], 0, -50), pose_from_yaw_pitch([0, 0, 0], 0, 10)
    assert prompt_for_view(down, "a kitchen", "blurry") == (
        "the floor of a kitchen, plain floor, no furniture", FLOOR_CEILING_NEGATIVE_PROMPT)
    assert prompt_for_view(level, "a kitchen", "blurry") == ("a kitchen", "blurry")


def test_frames_carry_plain_adaptive_items_and_resolved_args():
    (frame,) = frames_for(load_trajectory([{"fn_name": "sphere_rot", "n_images": 1,
                                            "adaptive": [{"arg": "radius", "delta": 0.3}]}]), "p", "n")
    assert frame.adaptive == [{"arg": "radius", "delta": 0.3, "min": None, "max": None}]
    assert frame.fn_args == {"radius": 0.5}  # the default of the adaptive argument is filled in
    assert advance_adaptive(frame) == {"radius": pytest.approx(0.8)}


def test_adaptive_steps_clamp_and_regenerate_the_pose():
    frames = frames_for(load_trajectory(FULL_ENTRIES), "p", "n")
    frame = frames[12]  # sphere_rot, frame 2 of 4, radius 0.5, radius += 0.3 up to 1.0
    values = advance_adaptive(frame)
    assert values == {"radius": pytest.approx(0.8)}
    values = advance_adaptive(frame, values)
    assert values == {"radius": pytest.approx(1.0)}
    assert advance_adaptive(frame, values) is None
    E = pose_with_adaptive(frame, values)
    args = {**frame.fn_args, "radius": 1.0}
    assert np.allclose(E, TRAJECTORY_FUNCTIONS["sphere_rot"](2, 4, **args))
    assert np.linalg.norm(position(E)) == pytest.approx(1.0)
    assert advance_adaptive(frames[0]) is None  # no adaptive args
    with pytest.raises(TrajectoryError, match="fn_args.bogus"):
        pose_with_adaptive(frame, {"bogus": 1.0})


# ---------------------------------------------------------------------------------------------------- presets


def _box_coverage(frames, xmin, xmax, zmin, zmax, floor, ceiling, step=0.15):
    """Fraction of wall / floor / ceiling sample points inside some frame's frustum (an empty convex room)."""
    xs, zs, ys = (np.arange(a, b + 1e-9, step) for a, b in ((xmin, xmax), (zmin, zmax), (floor, ceiling)))
    X, Z = np.meshgrid(xs, zs)
    parts = {"floor": np.stack([X.ravel(), np.full(X.size, floor), Z.ravel()], 1),
             "ceiling": np.stack([X.ravel(), np.full(X.size, ceiling), Z.ravel()], 1)}
    walls = []
    for x in (xmin, xmax):
        Y, Z2 = np.meshgrid(ys, zs)
        walls.append(np.stack([np.full(Y.size, x), Y.ravel(), Z2.ravel()], 1))
    for z in (zmin, zmax):
        Y, X2 = np.meshgrid(ys, xs)
        walls.append(np.stack([X2.ravel(), Y.ravel(), np.full(Y.size, z)], 1))
    parts["wall"] = np.concatenate(walls)
    K = Intrinsics.from_fov(55.0, 32, 32)
    out = {}
    for name, pts in parts.items():
        seen = np.zeros(len(pts), bool)
        for f in frames:
            uv, z = project(pts, View(K, f.world_to_camera))
            seen |= (z > 0.05) & (uv >= 0).all(-1) & (uv < 32).all(-1)
        out[name] = seen.mean()
    return out


def test_required_presets_exist():
    assert REQUIRED_PRESETS <= set(list_presets())


@pytest.mark.parametrize("name", sorted(REQUIRED_PRESETS))
def test_preset_geometry(name):
    entries = load_preset(name)
    frames = frames_for(entries, "a room", "blurry")
    assert len(entries) >= 18 and len(frames) >= 180
    # every camera stays in the furniture-free cylinder, also after the adaptive steps at their maximum
    centres = frame_centers(frames)
    for f in frames:
        values = advance_adaptive(f)
        while values is not None:
            centres = np.vstack([centres, position(pose_with_adaptive(f, values))])
            values = advance_adaptive(f, values)
    assert np.hypot(centres[:, 0], centres[:, 2]).max() <= 1.0 + 1e-9
    assert np.abs(centres[:, 1]).max() <= 0.5 + 1e-9
    # the first trajectory is a level forward view at eye height
    yaw0, pitch0 = yaw_pitch_of(frames[0].world_to_camera)
    assert abs(pitch0) < 1e-6 and abs(centres[0, 1]) < 1e-6 and entries[0].fn_name == "forward"
    # wall-looking yaws span 360 degrees without a 45-degree gap
    angles = np.array([yaw_pitch_of(f.world_to_camera) for f in frames])
    level = np.sort(angles[np.abs(angles[:, 1]) <= 30, 0] % 360)
    gaps = np.diff(np.concatenate([level, [level[0] + 360]]))
    assert gaps.max() < 45
    # floor- and ceiling-looking frames exist and have floor / ceiling prompts
    floor = [f for f in frames if f.looks_at == "floor"]
    ceiling = [f for f in frames if f.looks_at == "ceiling"]
    assert len(floor) >= 20 and len(ceiling) >= 20
    assert all("floor" in f.prompt for f in floor) and all("ceiling" in f.prompt for f in ceiling)
    assert all("furniture" in f.negative_prompt for f in floor + ceiling)
    # main-room entries use the user's prompt (the spatially varying mix embeds it)
    room = [f for f in frames if f.looks_at is None]
    assert all("a room" in f.prompt for f in room)
    # the heights of the side passes span -0.3..0.3
    assert centres[:, 1].min() <= -0.25 and centres[:, 1].max() >= 0.25


@pytest.mark.parametrize("name", sorted(REQUIRED_PRESETS))
def test_preset_sees_the_whole_room(name):
    frames = frames_for(load_preset(name), "a room", "blurry")
    for room in [(-1.4, 1.4, -1.4, 1.4, -1.3, 1.2), (-2.2, 2.8, -1.4, 3.6, -1.6, 0.9),
                 (-2.5, 2.5, -2.5, 2.5, -1.3, 1.6)]:
        coverage = _box_coverage(frames, *room)
        assert min(coverage.values()) > 0.99, (room, coverage)


@pytest.mark.parametrize("name", sorted(REQUIRED_PRESETS))
def test_preset_chunks_start_from_mostly_unobserved_views(name):
    """Supplement: each of the first (layout) trajectories starts facing mostly unobserved walls."""
    frames = frames_for(load_preset(name), "a room", "blurry")
    ys = np.arange(-1.3, 1.2 + 1e-9, 0.1)
    s = np.arange(-1.4, 1.4 + 1e-9, 0.1)
    Y, S = np.meshgrid(ys, s)
    Y, S = Y.ravel(), S.ravel()
    one = np.full(Y.size, 1.4)
    walls = np.concatenate([np.stack([one, Y, S], 1), np.stack([-one, Y, S], 1),
                            np.stack([S, Y, one], 1), np.stack([S, Y, -one], 1)])
    K = Intrinsics.from_fov(55.0, 32, 32)
    seen = np.zeros(len(walls), bool)
    novelty = []
    for f in frames:
        if f.trajectory_index >= 7:
            break
        uv, z = project(walls, View(K, f.world_to_camera))
        visible = (z > 0.05) & (uv >= 0).all(-1) & (uv < 32).all(-1)
        if f.frame_index == 0:
            novelty.append((visible & ~seen).sum() / visible.sum())
        seen |= visible
    assert len(novelty) == 7 and min(novelty) > 0.55, novelty


def test_kitchen_living_room_varies_the_prompt_by_direction():
    frames = frames_for(load_preset("kitchen_living_room"), "a modern house", "blurry")
    kitchen = {i for i, f in enumerate(frames) if "kitchen" in f.prompt}
    living = {i for i, f in enumerate(frames) if "living room" in f.prompt}
    assert kitchen and living and not kitchen & living
    for i in kitchen | living:
        assert "a modern house" in frames[i].prompt
    # the start view of each trajectory decides: kitchen trajectories start facing -z, living room ones +z
    for f in frames:
        if f.frame_index == 0 and f.looks_at is None:
            yaw, _ = yaw_pitch_of(f.world_to_camera)
            expect = "kitchen" if math.cos(math.radians(yaw)) > 0 else "living room"
            assert expect in f.prompt, (f.trajectory_index, yaw, f.prompt)


def test_resolve_trajectory(tmp_path):
    assert preset_for_prompt("A cozy Bedroom with a big bed") == "bedroom"
    assert preset_for_prompt("a living room with a kitchen") == "kitchen_living_room"
    assert preset_for_prompt("a bathroom with a bathtub") == "bathroom"
    assert preset_for_prompt("a home office, desk") == "office"
    assert preset_for_prompt("an old library with bookshelves") == "library"
    assert preset_for_prompt("a cozy room") == "living_room"
    assert resolve_trajectory("auto", "a bedroom") == load_preset("bedroom")
    assert resolve_trajectory("office", "a bedroom") == load_preset("office")
    path = write(tmp_path, FULL_ENTRIES)
    assert resolve_trajectory(str(path), "p") == load_trajectory(FULL_ENTRIES)
    with pytest.raises(TrajectoryError, match="living_room"):
        resolve_trajectory("nonexistent", "p")
    with pytest.raises(TrajectoryError, match="not found"):
        resolve_trajectory(str(tmp_path / "missing.json"), "p")
    with pytest.raises(TrajectoryError, match=r"unknown trajectory preset 'garage' \(presets: .*bedroom"):
        load_preset("garage")


# ---------------------------------------------------------------------------------------------------- errors


def test_malformed_json_names_line_and_column(tmp_path):
    path = write(tmp_path, '[\n  {"fn_name": "forward",\n   "n_images": 10 "fn_args": {}}\n]')
    with pytest.raises(TrajectoryError, match=r"line 3, column 19") as e:
        load_trajectory(path)
    assert str(path) in str(e.value) and "\n" not in str(e.value)


def test_file_not_found(tmp_path):
    with pytest.raises(TrajectoryError, match="not found"):
        load_trajectory(tmp_path / "nope.json")


@pytest.mark.parametrize("data,pattern", [
    ({"fn_name": "forward"}, r"must be a JSON list"),
    ([], r"at least one entry"),
    ([{"fn_name": "forward"}, 3], r"entry 1: must be an object, got int"),
    ([{"fn_args": {}}], r"entry 0: field 'fn_name': missing"),
    ([{"fn_name": 3}], r"entry 0: field 'fn_name': must be a string"),
    ([{"fn_name": "forward"}, {"fn_name": "teleport"}],
     r"entry 1: field 'fn_name': unknown function 'teleport' \(known: forward, .*interpolate"),
    ([{"fn_name": "forward", "fn_args": [1]}], r"entry 0 \(forward\): field 'fn_args': must be an object"),
    ([{"fn_name": "rot_left", "fn_args": {"speed": 1}}],
     r"entry 0 \(rot_left\): field 'fn_args.speed': rot_left takes no argument 'speed' \(arguments: start_yaw"),
    ([{"fn_name": "rot_left", "fn_args": {"pitch": "up"}}],
     r"entry 0 \(rot_left\): field 'fn_args.pitch': must be a number"),
    ([{"fn_name": "rot_left", "fn_args": {"pitch": True}}], r"field 'fn_args.pitch': must be a number"),
    ([{"fn_name": "interpolate", "fn_args": {"start": {}}}], r"entry 0 \(interpolate\): field 'fn_args.end': missing"),
    ([{"fn_name": "interpolate", "fn_args": {"start": {"position": [0, 0]}, "end": {}}}],
     r"entry 0 \(interpolate\): field 'fn_args': .*'start.position' must be a list of 3 numbers"),
    ([{"fn_name": "forward", "n_images": 0}], r"entry 0 \(forward\): field 'n_images': must be a positive int"),
    ([{"fn_name": "forward", "n_images": 2.5}], r"field 'n_images': must be a positive int"),
    ([{"fn_name": "forward", "n_images": True}], r"field 'n_images': must be a positive int"),
    ([{"fn_name": "forward", "n_images": "10"}], r"field 'n_images': must be a positive int"),
    ([{"fn_name": "forward", "surface_normal_threshold": "low"}],
     r"entry 0 \(forward\): field 'surface_normal_threshold': must be a number"),
    ([{"fn_name": "forward", "prompt": 5}], r"field 'prompt': must be a string or null"),
    ([{"fn_name": "forward", "negative_prompt": ["x"]}], r"field 'negative_prompt': must be a string or null"),
    ([{"fn_name": "forward", "colour": "red"}], r"entry 0 \(forward\): field 'colour': unknown field"),
    ([{"fn_name": "sphere_rot", "adaptive": {"arg": "radius"}}], r"field 'adaptive': must be a list"),
    ([{"fn_name": "sphere_rot", "adaptive": [{"delta": 0.3}]}],
     r"entry 0 \(sphere_rot\): field 'adaptive\[0\].arg': missing"),
    ([{"fn_name": "sphere_rot", "adaptive": [{"arg": "radius"}]}], r"field 'adaptive\[0\].delta': missing"),
    ([{"fn_name": "sphere_rot", "adaptive": [{"arg": "zoom", "delta": 1}]}],
     r"field 'adaptive\[0\].arg': sphere_rot takes no argument 'zoom'"),
    ([{"fn_name": "sphere_rot", "adaptive": [{"arg": "radius", "delta": "big"}]}],
     r"field 'adaptive\[0\].delta': must be a number"),
    ([{"fn_name": "sphere_rot", "adaptive": [{"arg": "radius", "delta": 0.3, "max": "2"}]}],
     r"field 'adaptive\[0\].max'"),
    ([{"fn_name": "sphere_rot", "adaptive": [{"arg": "radius", "delta": 0.3, "min": 2, "max": 1}]}],
     r"field 'adaptive\[0\]': min 2 is larger than max 1"),
    ([{"fn_name": "sphere_rot", "adaptive": [3]}], r"field 'adaptive\[0\]': must be an object"),
])
def test_validation_errors(tmp_path, data, pattern):
    with pytest.raises(TrajectoryError, match=pattern) as e:
        load_trajectory(data)
    assert "\n" not in str(e.value)
    # the same error from a file names the file too
    path = write(tmp_path, data)
    with pytest.raises(TrajectoryError, match=pattern) as e:
        load_trajectory(path)
    assert str(e.value).startswith(str(path))


def test_function_parameters_exclude_i_and_n():
    assert list(function_parameters("rot_left")) == ["start_yaw", "angle", "pitch", "height", "x", "z", "tilt"]
    assert list(function_parameters("interpolate")) == ["start", "end"]
