"""The original Text2Room code's trajectory files run unchanged: its camera path (from its formulas, written
again here with scipy, independently of text2room.trajectories.original), its per-entry settings, its 11
example rooms as presets, and the dialect rules."""

import inspect
import json
import math
from importlib import resources

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from text2room import trajectories as traj
from text2room.camera import invert_pose
from text2room.trajectories import original

# ------------------------------------------------------------------ the original's formulas (PyTorch3D)
# World-to-camera [R | T] (column vectors, X_cam = R X_world + T); PyTorch3D's camera: +x left, +y up, +z
# forward. get_extrinsics: R = euler_angles_to_matrix(angles, "XYZ") = Rx @ Ry @ Rz, i.e. scipy's intrinsic
# "XYZ".


def _rt(angles_rad, t):
    E = np.eye(4)
    E[:3, :3] = Rotation.from_euler("XYZ", angles_rad).as_matrix()
    E[:3, 3] = t
    return E


def _lerp_halves(i, steps, kw, back_and_forth):
    keys = ["tx", "ty", "tz", "rx", "ry", "rz"]
    v = {k: kw.get(k + "min", 0) + (i % (steps // 2)) * ((kw.get(k + "max", 0) - kw.get(k + "min", 0))
                                                          / (steps // 2)) for k in keys}
    deg = math.pi / 180
    sy = -1 if back_and_forth else 1
    if i < steps // 2:
        return _rt([v["rx"] * deg, sy * v["ry"] * deg, v["rz"] * deg], [-v["tx"], v["ty"], v["tz"]])
    return _rt([-v["rx"] * deg, -sy * v["ry"] * deg, -v["rz"] * deg], [v["tx"], -v["ty"], v["tz"]])


def _circle(i, steps, **kw):
    return _lerp_halves(i, steps, kw, back_and_forth=False)


def _back_and_forth(i, steps, **kw):
    return _lerp_halves(i, steps, kw, back_and_forth=True)


def _rot_left(i, steps, ty=0, rx=0):
    angle = i * 360 // steps
    return _rt([rx * math.pi / 180, -angle * math.pi / 180, 0], [0, ty, 0])


def _pose_spherical(theta, phi, radius):
    # rot_theta(th) is a rotation about y by -th, rot_phi(phi) one about x by phi; then the translation negated
    th, ph = theta / 180 * math.pi, phi / 180 * math.pi
    R = Rotation.from_euler("YX", [-th, ph]).as_matrix()
    c2w = np.eye(4)
    c2w[:3, :3] = R
    c2w[:3, 3] = -(R @ [0, 0, radius])
    return c2w


def _sphere_rot_xz(i, steps, radius=4.0, height=0.0, phi=20.0, double=False):
    phi = phi if height > 0 else -phi if height < 0 else 0
    c2w = _pose_spherical(i * 360 / steps, phi, radius)
    if double and i % 2 == 0:
        c2w[0:3, 3] = 0
    else:
        c2w[1, 3] = height
    return np.linalg.inv(c2w)


def _c(**kw):
    return lambda i, n: _circle(i, n, **kw)


def _b(**kw):
    return lambda i, n: _back_and_forth(i, n, **kw)


PUBLIC = {  # the original's public functions: name -> f(**args) -> (i, steps) -> pose, with its defaults
    "forward": lambda height=0, rot=0, txmax=2: _c(txmax=txmax, rymax=90, rymin=45, tymin=height, tymax=height,
                                                    rxmin=rot, rxmax=rot),
    "forward_small": lambda height=0, rot=0: _c(txmax=0.5, rymax=90, rymin=45, tymin=height, tymax=height,
                                                 rxmin=rot, rxmax=rot),
    "left_right": lambda height=0, rot=0: _c(tzmax=2, rymax=90, rymin=45, tymin=height, tymax=height, rxmin=rot,
                                              rxmax=rot),
    "backward": lambda height=0, rot=0: _c(txmax=-2, rymax=90, rymin=45, tymin=height, tymax=height, rxmin=rot,
                                            rxmax=rot),
    "backward2": lambda height=0, rot=0, txmax=1: _c(txmax=txmax, rymax=225, rymin=180, tymin=height,
                                                      tymax=height, rxmin=rot, rxmax=rot),
    "backward2_small": lambda height=0, rot=0: _c(txmax=0.5, rymax=225, rymin=180, tymin=height, tymax=height,
                                                   rxmin=rot, rxmax=rot),
    "backward3": lambda height=0, rot=0, txmax=1: _c(txmax=txmax, rymax=270, rymin=225, tymin=height,
                                                      tymax=height, rxmin=rot, rxmax=rot),
    "backward3_small": lambda height=0, rot=0: _c(txmax=0.5, rymax=270, rymin=225, tymin=height, tymax=height,
                                                   rxmin=rot, rxmax=rot),
    "rot_left_up_down": lambda height=0, rot=0: (lambda i, n: _rot_left(i, n, ty=height, rx=rot)),
    "back_and_forth_forward": lambda height=0, rot=0: _b(txmax=0, tzmax=-2, rymax=60, rymin=15, tymin=height,
                                                          tymax=height, rxmin=rot, rxmax=rot),
    "back_and_forth_backward": lambda height=0, rot=0: _b(txmax=0, tzmax=-2, rymax=-120, rymin=-165,
                                                           tymin=height, tymax=height, rxmin=rot, rxmax=rot),
    "back_and_forth_forward_reverse": lambda height=0, rot=0, tzmax=2: _b(
        txmax=0, tzmax=tzmax, rymax=-15, rymin=-60, tymin=height, tymax=height, rxmin=rot, rxmax=rot),
    "back_and_forth_forward_reverse_small": lambda height=0, rot=0: _b(
        txmax=0, tzmax=0.5, rymax=-15, rymin=-60, tymin=height, tymax=height, rxmin=rot, rxmax=rot),
    "back_and_forth_backward_reverse": lambda height=0, rot=0, tzmax=2: _b(
        txmax=0, tzmax=tzmax, rymax=165, rymin=120, tymin=height, tymax=height, rxmin=rot, rxmax=rot),
    "back_and_forth_backward_reverse_small": lambda height=0, rot=0: _b(
        txmax=0, tzmax=0.5, rymax=165, rymin=120, tymin=height, tymax=height, rxmin=rot, rxmax=rot),
    "back_and_forth_backward_reverse2": lambda height=0, rot=0: _b(
        txmax=0, tzmax=3, rymax=165, rymin=60, tymin=height, tymax=height, rxmin=rot, rxmax=rot),
    "sphere_rot": lambda radius=4.0, height=0.0, phi=20.0: (
        lambda i, n: _sphere_rot_xz(i, n, radius=radius, height=height, phi=phi)),
    "double_rot": lambda radius=4.0, height=0.0, phi=2.0: (
        lambda i, n: _sphere_rot_xz(i, n, radius=radius, height=height, phi=phi, double=True)),
}

W = np.diag([-1.0, 1.0, -1.0])  # the documented change of world frame: the original's -> ours


def _original_camera(E):
    """(centre, viewing direction, image-up direction) in the original's world of its world-to-camera E."""
    R, T = E[:3, :3], E[:3, 3]
    return -R.T @ T, R.T @ [0, 0, 1.0], R.T @ [0, 1.0, 0]


def _our_camera(E):
    c2w = invert_pose(E)
    return c2w[:3, 3], c2w[:3, 2], -c2w[:3, 1]  # OpenCV: +z looks ahead, -y is up in the image


def _original_args(name):
    return {p.name: p.default for p in inspect.signature(PUBLIC[name]).parameters.values()}


def test_every_public_function_of_the_original_is_there_with_its_argument_names_and_defaults():
    assert set(original.ORIGINAL_FUNCTIONS) == set(PUBLIC)
    for name in PUBLIC:
        params = traj.function_parameters("original." + name)
        assert {k: p.default for k, p in params.items()} == _original_args(name), name
        assert all(p.annotation is float for p in params.values())  # numbers: adaptive can step any of them


ARG_SETS = [{}, {"height": 0.2, "rot": 10.0}, {"height": -0.3, "rot": -15.0, "txmax": 0.7, "tzmax": 1.3,
                                                 "radius": 1.3, "phi": 35.0}]


@pytest.mark.parametrize("name", sorted(PUBLIC))
@pytest.mark.parametrize("n", [2, 3, 4, 7, 10, 15])
def test_centres_and_directions_equal_the_originals_formulas_up_to_the_fixed_frame(name, n):
    for args in ARG_SETS:
        args = {k: v for k, v in args.items() if k in _original_args(name)}
        fn = PUBLIC[name](**args)
        for i in range(n):
            E_ours = traj.TRAJECTORY_FUNCTIONS["original." + name](i, n, **args)
            c0, d0, u0 = _original_camera(fn(i, n))
            c1, d1, u1 = _our_camera(E_ours)
            np.testing.assert_allclose(c1, W @ c0, atol=1e-9, err_msg=f"{name} {args} frame {i}/{n}")
            np.testing.assert_allclose(d1, W @ d0, atol=1e-9, err_msg=f"{name} {args} frame {i}/{n}")
            np.testing.assert_allclose(u1, W @ u0, atol=1e-9, err_msg=f"{name} {args} frame {i}/{n}")
            np.testing.assert_allclose(E_ours[:3, :3] @ E_ours[:3, :3].T, np.eye(3), atol=1e-12)
            assert np.linalg.det(E_ours[:3, :3]) == pytest.approx(1.0)


def test_the_start_pose_is_the_originals_identity_looking_along_our_minus_z():
    c, d, u = _our_camera(original.start(0, 1))
    np.testing.assert_allclose(c, 0, atol=1e-12)
    np.testing.assert_allclose(d, [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(u, [0, 1, 0], atol=1e-12)


def test_the_fixed_frame_change_is_a_rotation():
    C, Wm = original.P3D_TO_OPENCV_CAMERA, original.ORIGINAL_TO_OURS_WORLD
    assert np.linalg.det(C[:3, :3]) == 1.0 and np.linalg.det(Wm[:3, :3]) == 1.0
    np.testing.assert_array_equal(Wm[:3, :3], W)


# ------------------------------------------------------------------ the 11 example rooms

ROOMS = ["baby_room", "bathroom", "bedroom", "library", "living_room", "living_room_farmhouse",
         "living_room_modern", "mix_bedroom_bathroom", "mix_kitchen_living_room", "office_large", "office_small"]


def _raw(room):
    return json.loads((resources.files("text2room") / "presets" / "original" / f"{room}.json").read_text())


def _original_path(raw):
    """The original's centres of a whole file: its start pose (identity), then every entry's frames."""
    centres = [np.zeros(3)]
    for entry in raw:
        n = entry.get("n_images", 10)
        fn = PUBLIC[entry["fn_name"]](**entry.get("fn_args", {}))
        centres += [_original_camera(fn(i, n))[0] for i in range(n)]
    return np.array(centres)


def _pairwise(x):
    return np.linalg.norm(x[:, None] - x[None], axis=-1)


def test_the_presets_list_the_originals_rooms_with_its_licence():
    assert [p for p in traj.list_presets() if p.startswith("original/")] == [f"original/{r}" for r in ROOMS]
    assert traj.list_presets()[:6] == ["bathroom", "bedroom", "kitchen_living_room", "library", "living_room",
                                       "office"]  # ours first, unchanged
    licence = (resources.files("text2room") / "presets" / "original" / "LICENSE").read_text()
    assert "MIT License" in licence and "Copyright (c) 2023 Lukas Hoellein" in licence


@pytest.mark.parametrize("room", ROOMS)
def test_each_room_has_the_originals_frames_per_entry_and_camera_path(room):
    raw = _raw(room)
    entries = traj.load_preset(f"original/{room}")
    frames = traj.frames_for(entries, "a room", "blurry")
    assert entries[0].fn_name == "original.start"
    per_entry = [sum(f.trajectory_index == k + 1 for f in frames) for k in range(len(raw))]
    assert per_entry == [e.get("n_images", 10) for e in raw]
    assert sum(f.trajectory_index == 0 for f in frames) == 1
    ours = traj.frame_centers(frames)
    theirs = _original_path(raw)
    assert ours.shape == theirs.shape
    # up to a rigid change of frame: every pairwise distance within 1 cm ...
    assert np.abs(_pairwise(ours) - _pairwise(theirs)).max() < 0.01
    # ... and that change is the documented one
    np.testing.assert_allclose(ours, theirs @ W.T, atol=1e-6)


def test_the_same_files_read_from_a_path_give_the_same_entries(tmp_path):
    path = tmp_path / "bedroom.json"
    path.write_text(json.dumps(_raw("bedroom")))
    assert traj.load_trajectory(path) == traj.load_preset("original/bedroom")
    assert traj.resolve_trajectory(str(path), "x") == traj.load_preset("original/bedroom")


def test_resolved_entries_replay_as_our_format():
    """config.json stores the resolved entries: they load back (as ours) to the same entries."""
    entries = traj.load_preset("original/bathroom")
    again = traj.load_trajectory([e.to_dict() for e in entries])
    assert again == entries
    assert [e.fn_name for e in again[:2]] == ["original.start", "original.rot_left_up_down"]


# ------------------------------------------------------------------ per-entry settings


def test_prompts_negative_prompts_and_thresholds_act_as_in_the_original():
    raw = _raw("bedroom")
    frames = traj.frames_for(traj.load_preset("original/bedroom"), "my room", "my negative")
    first = raw[0]["prompt"]
    by_entry = {f.trajectory_index: f for f in frames}
    assert by_entry[0].prompt == first and by_entry[0].negative_prompt == "my negative"  # the start image
    for k, entry in enumerate(raw):
        f = by_entry[k + 1]
        assert f.prompt == entry.get("prompt", first)  # no prompt: the first entry's, as generate_scene.py
        assert f.negative_prompt == entry.get("negative_prompt", "my negative")
        assert f.surface_normal_threshold == entry.get("surface_normal_threshold")  # None: the config's
    assert {f.surface_normal_threshold for f in frames} == {None, -1}


def test_without_a_first_prompt_entries_take_the_runs_prompt():
    data = [{"fn_name": "rot_left_up_down", "fn_args": {"rot": 5}},
            {"fn_name": "rot_left_up_down", "prompt": "a wall", "fn_args": {"height": 0.1}}]
    frames = traj.frames_for(traj.load_trajectory(data), "my room", "neg", n_images_override=3)
    assert [f.prompt for f in frames] == ["my room"] * 4 + ["a wall"] * 3  # the start frame is not multiplied


def test_adaptive_steps_the_originals_argument_clamped_to_its_max():
    raw = _raw("bedroom")
    k = next(k for k, e in enumerate(raw) if e.get("adaptive") and "max" in e["adaptive"][0])
    entry = raw[k]
    frames = [f for f in traj.frames_for(traj.load_preset("original/bedroom"), "r", "n")
              if f.trajectory_index == k + 1]
    f = frames[3]
    assert f.adaptive == [{"arg": "radius", "delta": 0.3, "min": None, "max": 2.0}]
    assert traj.adaptive_values(f) == {"radius": entry["fn_args"]["radius"]}
    values = traj.advance_adaptive(f)
    assert values == pytest.approx({"radius": entry["fn_args"]["radius"] + 0.3})
    for _ in range(10):
        values = traj.advance_adaptive(f, values) or values
    assert values == {"radius": 2.0}  # grows by delta, clamped to max, then stops
    assert traj.advance_adaptive(f, values) is None
    E = traj.pose_with_adaptive(f, values)
    args = {**entry["fn_args"], "radius": 2.0}
    c0 = _original_camera(PUBLIC["sphere_rot"](**args)(3, 10))[0]
    np.testing.assert_allclose(_our_camera(E)[0], W @ c0, atol=1e-9)


# ------------------------------------------------------------------ dialect rules and bad files


@pytest.mark.parametrize("data, dialect", [
    ([{"fn_name": "forward", "fn_args": {"rot": 0}}], "original"),
    ([{"fn_name": "rot_left_up_down"}], "original"),
    ([{"fn_name": "sphere_rot", "fn_args": {"radius": 1.0}}, {"fn_name": "backward3"}], "original"),
    ([{"fn_name": "forward", "fn_args": {"yaw": 10}}], "ours"),
    ([{"fn_name": "sphere_rot", "fn_args": {"radius": 1.0, "phi": 10}}], "ours"),  # undecided: ours
    ([{"fn_name": "original.forward", "fn_args": {"rot": 5}}, {"fn_name": "circle"}], "ours"),
])
def test_how_a_file_is_recognised(data, dialect):
    assert original.detect_dialect(data, traj.TRAJECTORY_FUNCTIONS) == dialect
    entries = traj.load_trajectory(data)
    assert (entries[0].fn_name == "original.start") == (dialect == "original")


def test_an_undecided_sphere_rot_is_ours_and_the_same_in_an_original_file_is_the_originals():
    ours = traj.load_trajectory([{"fn_name": "sphere_rot", "fn_args": {"radius": 1.0}}])
    theirs = traj.load_trajectory([{"fn_name": "sphere_rot", "fn_args": {"radius": 1.0}},
                                   {"fn_name": "rot_left_up_down"}])
    assert ours[0].fn_name == "sphere_rot" and theirs[1].fn_name == "original.sphere_rot"


@pytest.mark.parametrize("data, message", [
    ([{"fn_name": "forward", "fn_args": {"rot": 0}}, {"fn_name": "circle"}],
     r"^entry 1 \(circle\): text2room's format \(function 'circle'\), but entry 0 is in the original Text2Room's "
     r"format \(argument 'rot' of forward\)"),
    ([{"fn_name": "rot_left", "fn_args": {"angle": 90}}, {"fn_name": "sphere_rot"},
      {"fn_name": "backward2_small"}],
     r"^entry 2 \(backward2_small\): the original Text2Room's format .* but entry 0 is in text2room's format"),
    ([{"fn_name": "rot_left_up_down"}, {"fn_name": "forwad"}],
     r"^entry 1: field 'fn_name': unknown function 'forwad' of the original Text2Room's format \(known: forward,"),
    ([{"fn_name": "rot_left_up_down", "fn_args": {"rot": "up"}}],
     r"^entry 0 \(original.rot_left_up_down\): field 'fn_args.rot': must be a number"),
    ([{"fn_name": "rot_left_up_down", "fn_args": {"yaw": 3}}],
     r"^entry 0 \(original.rot_left_up_down\): field 'fn_args.yaw': original.rot_left_up_down takes no "
     r"argument 'yaw'"),
    ([{"fn_name": "forward", "n_images": 1, "fn_args": {"rot": 0}}],
     r"^entry 0 \(original.forward\): field 'n_images': original.forward: the original's function needs at "
     r"least 2 frames"),
    ([{"fn_name": "sphere_rot", "fn_args": {"radius": 1}, "adaptive": [{"arg": "radius", "delta": 0.3}]},
      {"fn_name": "backward2", "adaptive": [{"arg": "angle", "delta": 1}]}],
     r"^entry 1 \(original.backward2\): field 'adaptive\[0\].arg': original.backward2 takes no argument 'angle'"),
    ([{"fn_name": "rot_left_up_down", "comment": "x"}], r"^entry 0 \(original.rot_left_up_down\): field 'comment'"),
])
def test_bad_and_mixed_files_get_one_line_errors_naming_the_entry(data, message):
    with pytest.raises(traj.TrajectoryError, match=message) as e:
        traj.load_trajectory(data)
    assert "\n" not in str(e.value)


def test_an_n_images_override_below_two_is_a_one_line_error():
    entries = traj.load_preset("original/bathroom")
    with pytest.raises(traj.TrajectoryError, match=r"^trajectory 5 \(original.back_and_forth_forward_reverse\): "
                                                    r"the original's function needs at least 2 frames"):
        traj.frames_for(entries, "r", "n", n_images_override=1)


# ------------------------------------------------------------------ through the command line


def _copy_unchanged(room, folder):
    path = folder / f"{room}.json"
    path.write_bytes((resources.files("text2room") / "presets" / "original" / f"{room}.json").read_bytes())
    return path


@pytest.mark.parametrize("room", ROOMS)
def test_preview_runs_each_file_unchanged_on_the_originals_path(room, tmp_path, capsys):
    from text2room.cli import main
    from text2room.exports.preview import read_plotted

    path = _copy_unchanged(room, tmp_path)
    out = tmp_path / "plot.png"
    assert main(["preview", "--trajectory", str(path), "--prompt", "a room", "--out", str(out)]) == 0
    plotted = read_plotted(out)
    raw = _raw(room)
    assert [len(g["centers"]) for g in plotted] == [1] + [e.get("n_images", 10) for e in raw]
    centres = np.concatenate([np.array(g["centers"]).reshape(-1, 3) for g in plotted])
    np.testing.assert_allclose(centres, _original_path(raw) @ W.T, atol=1e-6)
    assert str(out) in capsys.readouterr().out


@pytest.mark.slow
def test_a_fast_synthetic_generate_runs_an_original_file_unchanged(tmp_path):
    """The first trajectories of the original's bedroom, as a file: the run follows its poses (unless moved
    back, §3.4) and its entries' prompts."""
    from text2room.cli import main

    path = _copy_unchanged("bedroom", tmp_path)
    out = tmp_path / "run"
    assert main(["generate", "a bedroom", "--fast", "--trajectory", str(path), "--no-frames", "--no-completion",
                 "--quiet", "--set", "trajectory.max_trajectories=4", "--set", "postprocess.poisson=false",
                 "--out", str(out)]) == 0
    poses = [p for p in json.loads((out / "poses.json").read_text()) if p["stage"] == "generation"]
    run = json.loads((out / "run.json").read_text())
    assert len(poses) + run["discarded_frames"] == 1 + 3 * 4  # the start frame, then 4 per trajectory
    raw = _raw("bedroom")
    assert poses[0]["prompt"] == raw[0]["prompt"] and poses[0]["trajectory"] == 0
    for p in poses[1:]:  # after the start frame: each entry's own prompt, or the first entry's
        assert p["prompt"] == raw[p["trajectory"] - 1].get("prompt", raw[0]["prompt"])
    np.testing.assert_allclose(np.array(poses[0]["world_to_camera"]), original.start(0, 1), atol=1e-12)
    config = json.loads((out / "config.json").read_text())
    assert [e["fn_name"] for e in config["trajectory"]["trajectory"][:3]] == [
        "original.start", "original.forward", "original.rot_left_up_down"]


# ------------------------------------------------------------------ the settings reach the pipeline


class _RecordingInpainter:
    def __init__(self):
        self.calls = []

    def inpaint(self, image, mask, prompt, negative_prompt, view):
        self.calls.append((prompt, negative_prompt))
        out = image.copy()
        out[mask] = 0.5
        return out


class _PlaneDepth:
    """A wall 2 m ahead of every view (constant z-depth): its faces turn away from the rays off the axis."""

    def predict(self, image, view, known_depth):
        return np.full((view.height, view.width), 2.0, np.float32)


def _run_entries(data):
    import text2room
    from text2room.config import default_config, update

    cfg = update(default_config(), {"camera": {"width": 48, "height": 48},
                                    "output": {"save_frames": False, "texture_size": 256}})
    inp = _RecordingInpainter()
    pipe = text2room.Text2RoomPipeline(cfg, inp, _PlaneDepth(), progress=False)
    pipe.run_generation(traj.frames_for(traj.load_trajectory(data), "a room", "the default negative"))
    return inp, pipe.state.records


@pytest.mark.parametrize("threshold, kept", [(-1, "all"), (0.97, "few")])
def test_an_entrys_negative_prompt_and_surface_normal_threshold_reach_the_pipeline(threshold, kept):
    data = [{"prompt": "walls", "negative_prompt": "no cats", "n_images": 3, "fn_name": "rot_left_up_down",
             "surface_normal_threshold": threshold, "fn_args": {"height": 0.0, "rot": 0.0}}]
    inp, records = _run_entries(data)
    assert inp.calls[0] == ("walls", "the default negative")  # the start image: the first prompt, no negative
    assert inp.calls[1:] == [("walls", "no cats")] * 3
    start, turns = records[0].new_faces, [r.new_faces for r in records if r.trajectory == 1]
    assert len(turns) == 3
    # the start frame uses the config's threshold (0.1: the whole wall, cos >= 0.82 at the corners); the
    # entry's frames: all of their faces with the filter off, only those within acos(0.97) = 14 degrees of
    # the axis with 0.97
    if kept == "all":
        assert turns == [start] * 3
    else:
        assert all(0 < t < 0.35 * start for t in turns)
