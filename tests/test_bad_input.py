"""Bad input as a new user gives it, through the CLI and the Python API.

Every case must give one line on stderr (``text2room: error: ...``), a non-zero exit, no traceback, and no
file where a finished output belongs. The settings cases fail before any work: the output folder is not even
made.
"""

import json

import numpy as np
import pytest

import text2room
from text2room.config import check_config, default_config, update
from text2room.errors import ConfigError, PortContractError, Text2RoomError

FINISHED = ("mesh.ply", "mesh_stage1.ply", "mesh_stage2.ply", "run.json", "config.json", "poses.json")


def assert_one_line(code, err, needle, expected_code=2):
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("text2room: ") or "error" in ln]
    errors = [ln for ln in err.strip().splitlines() if ln.startswith("text2room: error:")]
    assert code == expected_code, err
    assert "Traceback" not in err
    assert len(errors) == 1 and len(lines) == 1, err
    assert needle in errors[0], errors[0]


# settings in a --config file: (overrides, text the error must contain)
BAD_SETTINGS = [
    ({"postprocess": {"decimate_faces": -5}}, "postprocess.decimate_faces = -5, must be an integer in 4.."),
    ({"postprocess": {"poisson_depth": 40}}, "postprocess.poisson_depth = 40, must be an integer in 5..12"),
    ({"postprocess": {"max_points": 0}}, "postprocess.max_points = 0"),
    ({"postprocess": {"decimate_faces": "abc"}}, "postprocess.decimate_faces = 'abc'"),
    ({"postprocess": {"poisson_density_quantile": 0.9}}, "postprocess.poisson_density_quantile"),
    ({"fusion": {"edge_threshold": float("nan")}}, "fusion.edge_threshold = nan"),
    ({"fusion": {"edge_threshold": 0}}, "fusion.edge_threshold = 0"),
    ({"fusion": {"method": "tsdf"}}, "fusion.method = 'tsdf', must be one of consensus, mesh"),
    ({"fusion": {"surface_normal_threshold": "x"}}, "fusion.surface_normal_threshold = 'x'"),
    ({"fusion": {"stretch_removal": "yes"}}, "fusion.stretch_removal = 'yes', must be true or false"),
    ({"completion": {"voxel_size": 0}}, "completion.voxel_size = 0"),
    ({"completion": {"max_unobserved_ratio": 2}}, "completion.max_unobserved_ratio"),
    ({"completion": {"rounds": 1.5}}, "completion.rounds = 1.5, must be an integer"),
    ({"masks": {"dilate_kernel": -7}}, "masks.dilate_kernel = -7, must be an integer in 1..63"),
    ({"alignment": {"smooth_kernel": 4}}, "alignment.smooth_kernel = 4, must be an odd integer"),
    ({"alignment": {"method": "magic"}}, "alignment.method = 'magic'"),
    ({"seed": -1}, "seed = -1"),
    ({"camera": {"width": 2}}, "camera.width = 2, must be an integer in 16..4096"),
    ({"camera": {"fov_deg": 0}}, "camera.fov_deg = 0"),
    ({"trajectory": {"n_images": 1e12}}, "trajectory.n_images"),
    ({"trajectory": {"n_images": 100000}}, "trajectory.n_images = 100000, must be an integer in 1..1000"),
    ({"trajectory": {"adaptive_step": -1}}, "trajectory.adaptive_step"),
    ({"synthetic": {"profile": "extreme"}}, "synthetic.profile = 'extreme'"),
    ({"synthetic": {"severity": -1}}, "synthetic.severity = -1"),
    ({"synthetic": {"noise": True}}, "synthetic.noise = True"),
    ({"models": {"steps": 0}}, "models.steps = 0"),
    ({"models": {"device": "tpu"}}, "models.device = 'tpu'"),
    ({"output": {"save_frames": 1}}, "output.save_frames = 1"),
    ({"camera": {"focal": 3}}, "unknown setting 'camera.focal'"),
    ({"lighting": {}}, "unknown setting 'lighting'"),
    ({"camera": 5}, "config camera: expected an object"),
]


@pytest.mark.parametrize("overrides,needle", BAD_SETTINGS,
                         ids=[n.split(" =")[0].split(",")[0] for _, n in BAD_SETTINGS])
def test_bad_setting_in_config_file(overrides, needle, tmp_path, run_cli):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps(overrides))
    out = tmp_path / "out"
    code, _, err = run_cli(["generate", "a bedroom", "--fast", "--config", str(cfg), "--out", str(out), "--quiet"])
    assert_one_line(code, err, needle)
    assert not out.exists()  # checked before anything is made


@pytest.mark.parametrize("overrides,needle", BAD_SETTINGS[:8])
def test_bad_setting_through_the_python_api(overrides, needle, tmp_path):
    with pytest.raises(ConfigError, match=None) as info:
        cfg = update(default_config(), overrides)
        text2room.generate("a bedroom", tmp_path / "out", config=cfg, fast=True, progress=False)
    assert needle in str(info.value)
    assert not (tmp_path / "out").exists()


def test_a_config_built_by_hand_is_checked_before_work(tmp_path):
    import dataclasses

    cfg = default_config()
    cfg = dataclasses.replace(cfg, postprocess=dataclasses.replace(cfg.postprocess, decimate_faces=-5))
    with pytest.raises(ConfigError, match=r"postprocess.decimate_faces = -5, must be an integer in 4..1000000000"):
        text2room.generate("a bedroom", tmp_path / "out", config=cfg, fast=True, progress=False)
    assert not (tmp_path / "out").exists()
    check_config(default_config())  # the defaults are valid


@pytest.mark.parametrize(
    "flag,content,needle",
    [
        ("--config", b"[1, 2]", "must hold a JSON object"),
        ("--config", b"{not json", "is not valid JSON"),
        ("--config", b'{"seed": "\xff\xfe"}', "is not UTF-8 text"),
        ("--trajectory", b"\xff\xfe[not utf-8", "is not UTF-8 text"),
        ("--trajectory", b'{"fn_name": "rot_left"}', "must be a JSON list"),
        ("--trajectory", b"[]", "at least one entry"),
    ],
)
def test_bad_config_or_trajectory_file(flag, content, needle, tmp_path, run_cli):
    path = tmp_path / "file.json"
    path.write_bytes(content)
    code, _, err = run_cli(["generate", "a bedroom", flag, str(path), "--out", str(tmp_path / "o")])
    assert_one_line(code, err, needle)
    assert not (tmp_path / "o").exists()


def test_config_file_missing_or_a_folder(tmp_path, run_cli):
    code, _, err = run_cli(["generate", "a bedroom", "--config", str(tmp_path / "nope.json"),
                            "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "config file not found")
    code, _, err = run_cli(["generate", "a bedroom", "--config", str(tmp_path), "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "is a folder")


@pytest.mark.parametrize(
    "args,needle",
    [
        (["generate", "   "], "prompt is empty"),
        (["generate", "a bedroom", "--resolution", "8"], "--resolution must be at least 16"),
        (["generate", "a bedroom", "--trajectory", "castle"], "unknown trajectory 'castle'"),
        (["generate", "a bedroom", "--seed", "-5"], "seed = -5"),
        (["generate", "a bedroom", "--steps", "0"], "models.steps = 0"),
        (["eval", "/nonexistent/run"], "run folder not found"),
    ],
)
def test_bad_command_line(args, needle, tmp_path, run_cli):
    out = tmp_path / "o"
    code, _, err = run_cli(args + (["--out", str(out)] if args[0] == "generate" else []))
    assert_one_line(code, err, needle)
    assert not out.exists()


def test_empty_out_and_out_that_is_a_file(tmp_path, run_cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(["generate", "a bedroom", "--fast", "--out", ""])
    assert_one_line(code, err, "the output folder is empty")
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder
    (tmp_path / "f").write_text("x")
    code, _, err = run_cli(["generate", "a bedroom", "--fast", "--out", str(tmp_path / "f")])
    assert_one_line(code, err, "is a file")


def test_a_run_that_cannot_fit_is_refused_before_work(tmp_path, run_cli):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"trajectory": {"n_images": 1000}, "camera": {"width": 4096, "height": 4096}}))
    code, _, err = run_cli(["generate", "a bedroom", "--config", str(cfg), "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "--force")
    assert "GB" in err and not (tmp_path / "o").exists()


def test_non_utf8_prompt_through_the_api(tmp_path):
    with pytest.raises(Text2RoomError, match="not valid UTF-8"):
        text2room.generate("a bedroom \udcff", tmp_path / "o", fast=True, progress=False)
    assert not (tmp_path / "o").exists()


def test_unknown_backend_through_the_api(tmp_path):
    with pytest.raises(Text2RoomError, match="unknown backend 'dream'"):
        text2room.generate("a bedroom", tmp_path / "o", backend="dream", fast=True, progress=False)


# ---------------------------------------------------------------------------------------- the port contract
class Inpainter:
    def __init__(self, kind):
        self.kind = kind

    def inpaint(self, image, mask, prompt, negative_prompt, view):
        if self.kind == "uint8":
            return np.full(image.shape, 128, np.uint8)
        if self.kind == "bool":
            return np.ones(image.shape, bool)
        if self.kind == "shape":
            return np.zeros((4, 4, 3), np.float32)
        return np.full(image.shape, 0.5, np.float32)


class Depth:
    def __init__(self, kind="ok"):
        self.kind = kind

    def predict(self, image, view, known_depth):
        shape = image.shape[:2]
        if self.kind == "bool":
            return np.ones(shape, bool)
        if self.kind == "huge":
            return np.full(shape, 1e30, np.float64)
        if self.kind == "zero":
            return np.zeros(shape, np.float32)
        return np.full(shape, 2.0, np.float32)


def tiny_config():
    return update(default_config(), {"trajectory": {"max_trajectories": 1, "n_images": 2},
                                     "completion": {"enabled": False}, "postprocess": {"poisson": False}})


def test_uint8_inpainter_output_is_read_as_0_to_255():
    res = text2room.generate("a room", None, config=tiny_config(), inpainter=Inpainter("uint8"),
                             depth_estimator=Depth(), fast=True, progress=False)
    colors = res.mesh.colors
    assert len(colors) and np.allclose(colors, 128 / 255, atol=1 / 255)  # not clipped to white


@pytest.mark.parametrize(
    "inpainter,depth,needle",
    [
        ("bool", "ok", "inpainter returned bool pixels"),
        ("shape", "ok", "inpainter returned shape (4, 4, 3)"),
        ("float", "bool", "depth estimator returned bool values"),
        ("float", "huge", "depth estimator returned depths up to 1e+30"),
        ("float", "zero", "<= 0"),
    ],
)
def test_port_contract_violations_get_their_own_error(inpainter, depth, needle, tmp_path):
    with pytest.raises(PortContractError) as info:
        text2room.generate("a room", tmp_path / "o", config=tiny_config(), inpainter=Inpainter(inpainter),
                           depth_estimator=Depth(depth), fast=True, progress=False)
    assert needle in str(info.value) and "\n" not in str(info.value)
    for name in FINISHED:
        assert not (tmp_path / "o" / name).exists()


# ---------------------------------------------------------------------------------------- bugs vs user errors
def test_a_bug_is_exit_1_with_a_hint_and_its_traceback_under_verbose(tmp_path, run_cli, monkeypatch):
    from text2room.method import fusion

    def broken(*a, **k):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setitem(fusion.FUSION_METHODS, "consensus", broken)
    args = ["generate", "a bedroom", "--fast", "--quiet", "--out", str(tmp_path / "o")]
    code, _, err = run_cli(args)
    assert code == 1 and "Traceback" not in err
    assert "internal error: ValueError: operands could not be broadcast" in err and "--verbose" in err
    for name in FINISHED:
        assert not (tmp_path / "o" / name).exists()
    code, _, err = run_cli(["--verbose"] + args[:-2] + ["--out", str(tmp_path / "o2")])
    assert code == 1 and "Traceback" in err


def test_a_full_disk_is_one_line(tmp_path, run_cli, monkeypatch):
    import cv2

    monkeypatch.setattr(cv2, "imwrite", lambda *a, **k: False)  # what cv2 does when the write fails
    code, _, err = run_cli(["generate", "a bedroom", "--fast", "--quiet", "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "cannot write image")
    for name in FINISHED:
        assert not (tmp_path / "o" / name).exists()


# ---------------------------------------------------------------------------------------- eval
def test_eval_bad_views_and_tau_fail_at_once(tmp_path, run_cli):
    code, _, err = run_cli(["eval", str(tmp_path), "--views", "0"])
    assert_one_line(code, err, "--views must be at least 1")
    code, _, err = run_cli(["eval", str(tmp_path), "--tau", "-1"])
    assert_one_line(code, err, "--tau must be positive")


def test_eval_of_a_mesh_with_nan_vertices(tmp_path, run_cli):
    import trimesh

    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    v[1, 0] = np.nan
    trimesh.Trimesh(v, [[0, 1, 2]], process=False).export(tmp_path / "mesh.ply")
    code, _, err = run_cli(["eval", str(tmp_path)])
    assert_one_line(code, err, "1 vertices that are NaN or inf")


def test_eval_of_a_folder_without_a_mesh(tmp_path, run_cli):
    code, _, err = run_cli(["eval", str(tmp_path)])
    assert_one_line(code, err, "mesh file not found")


def test_a_missing_depth_image_is_one_line(tmp_path):
    from text2room.exports.formats import read_depth, write_depth

    depth = np.full((4, 5), 2.5, np.float32)
    assert np.allclose(read_depth(write_depth(depth, tmp_path / "d.png")), 2.5)
    (tmp_path / "junk.png").write_bytes(b"not a png")
    for path in (tmp_path / "missing.png", tmp_path / "junk.png"):
        with pytest.raises(Text2RoomError, match="cannot read depth image"):
            read_depth(path)
