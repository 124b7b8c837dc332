"""The command line end to end on the synthetic backend, and its error paths."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from text2room.cli import main


@pytest.mark.slow
def test_fast_run_writes_a_watertight_mesh_and_all_outputs(fast_run):
    tm = trimesh.load(fast_run / "mesh.ply", process=False)
    assert tm.is_watertight and len(tm.faces) > 1000
    assert tm.visual.vertex_colors.shape[0] == len(tm.vertices)
    from text2room._o3d import o3d

    o = o3d.io.read_triangle_mesh(str(fast_run / "mesh.ply"))
    assert len(o.triangles) == len(tm.faces) and o.has_vertex_colors()
    for name in ["mesh_stage1.ply", "mesh_stage2.ply", "ground_truth.ply", "poses.json", "config.json",
                 "transforms.json", "run.json"]:
        assert (fast_run / name).exists(), name
    frames = sorted((fast_run / "frames").glob("*_rgb.png"))
    assert frames and len(list((fast_run / "frames").glob("*_depth.png"))) == len(frames)
    assert not (fast_run / ".text2room-partial").exists()
    poses = json.loads((fast_run / "poses.json").read_text())
    E = np.array(poses[0]["world_to_camera"])
    assert np.allclose(E[:3, :3] @ E[:3, :3].T, np.eye(3), atol=1e-9)
    tf = json.loads((fast_run / "transforms.json").read_text())
    assert tf["w"] == 128 and tf["frames"] and (fast_run / tf["frames"][0]["file_path"]).exists()
    # the OpenGL matrix looks along -z of the OpenCV one
    gl = np.array(poses[0]["camera_to_world_opengl"])
    assert np.allclose(gl[:3, 2], -np.linalg.inv(E)[:3, 2])
    run = json.loads((fast_run / "run.json").read_text())
    assert run["watertight"] and run["faces"]["final"] == len(tm.faces)
    cfg = json.loads((fast_run / "config.json").read_text())
    assert cfg["camera"]["width"] == 128 and cfg["trajectory"]["n_images"] == 4


def test_summary_is_printed(tmp_path, short_config, run_cli):
    code, out, err = run_cli(["generate", "a small office with a desk", "--fast", "--no-frames", "--no-completion",
                              "--out", str(tmp_path / "o"), "--config", short_config, "--quiet"])
    assert code == 0
    assert "faces" in out and "mesh.ply" in out and "time per stage" in out
    assert not (tmp_path / "o" / "frames").exists()


@pytest.mark.parametrize(
    "args,needle",
    [
        (["generate", "   "], "prompt is empty"),
        (["generate", "a bedroom", "--trajectory", "castle"], "bedroom"),
        (["generate", "a bedroom", "--config", "/nonexistent/cfg.json"], "config file not found"),
    ],
)
def test_bad_input_one_line_error(args, needle, run_cli, tmp_path):
    code, out, err = run_cli(args + ["--out", str(tmp_path / "x")])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("text2room: error:") and needle in lines[0]


def test_malformed_trajectory_names_entry_and_field(tmp_path, run_cli):
    bad = tmp_path / "t.json"
    bad.write_text(json.dumps([{"fn_name": "rot_left", "fn_args": {}}, {"fn_name": "rot_left", "n_images": "ten"}]))
    code, _, err = run_cli(["generate", "a bedroom", "--trajectory", str(bad), "--out", str(tmp_path / "o")])
    assert code == 2 and "entry 1" in err and "n_images" in err and len(err.strip().splitlines()) == 1
    bad.write_text('[{"fn_name": "rot_left",}]')
    code, _, err = run_cli(["generate", "a bedroom", "--trajectory", str(bad), "--out", str(tmp_path / "o")])
    assert code == 2 and "line 1" in err
    bad.write_text(json.dumps([{"fn_name": "teleport"}]))
    code, _, err = run_cli(["generate", "a bedroom", "--trajectory", str(bad), "--out", str(tmp_path / "o")])
    assert code == 2 and "entry 0" in err and "fn_name" in err and "teleport" in err
    assert not (tmp_path / "o" / "mesh.ply").exists()


def test_unwritable_output_dir(tmp_path, run_cli):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = run_cli(["generate", "a bedroom", "--out", str(blocker / "out")])
    assert code == 2 and "cannot be written" in err


def test_no_traceback_in_a_real_process(tmp_path):
    p = subprocess.run([sys.executable, "-m", "text2room.cli", "generate", "", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stderr.strip().startswith("text2room: error:")


def test_presets_listed(run_cli):
    code, out, _ = run_cli(["presets"])
    names = out.split()
    assert code == 0
    assert {"living_room", "bedroom", "bathroom", "office", "library", "kitchen_living_room"} <= set(names)


@pytest.mark.slow
def test_eval_command(fast_run, run_cli):
    code, out, _ = run_cli(["eval", str(fast_run), "--views", "8", "--clip-model", str(fast_run / "no-clip")])
    assert code == 0 and "fscore" in out
    m = json.loads((fast_run / "metrics.json").read_text())
    flat = json.dumps(m)
    assert "fscore@0.05" in flat and "fscore@0.1" in flat  # F@5cm and F@10cm by default
    assert "skipped" in json.dumps(m["clip_score"])
    # the result and the reference are closed surfaces around the views: every ray hits something
    assert m["hole_ratio"] == 0.0 and m["reference_hole_ratio"] == 0.0


@pytest.mark.slow
def test_eval_rejects_a_bad_tau(fast_run, run_cli):
    code, _, err = run_cli(["eval", str(fast_run), "--tau", "0.05", "-1"])
    assert code == 2
    assert err.strip().splitlines() == ["text2room: error: --tau must be positive distances in metres, got -1"]


@pytest.mark.parametrize("bad,needle", [({"fusion": {"method": "tsdf"}}, "fusion.method = 'tsdf'"),
                                        ({"synthetic": {"profile": "harsh"}}, "synthetic.profile = 'harsh'")])
def test_a_bad_choice_setting_is_refused_before_the_output_folder_exists(tmp_path, run_cli, bad, needle):
    cfg = tmp_path / "bad.json"
    cfg.write_text(json.dumps(bad))
    code, _, err = run_cli(["generate", "a bedroom", "--fast", "--config", str(cfg), "--out", str(tmp_path / "o")])
    assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err
    assert not (tmp_path / "o").exists()


def test_fast_and_flags_say_what_they_replace_from_the_config(tmp_path, caplog, short_config):
    import logging

    cfg = tmp_path / "cfg.json"
    short = json.loads(Path(short_config).read_text())
    cfg.write_text(json.dumps({**short, "camera": {"width": 96, "height": 96}, "seed": 3,
                               "postprocess": {"poisson": False}}))
    with caplog.at_level(logging.INFO, logger="text2room"):
        code = main(["generate", "a bedroom", "--fast", "--config", str(cfg), "--seed", "4", "--no-frames",
                     "--no-completion", "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 0
    text = caplog.text
    assert "--fast replaces camera.width = 96 from --config with 128" in text
    assert "--seed replaces seed = 3 from --config with 4" in text
    assert "poisson" not in text  # --fast leaves it alone


@pytest.mark.slow
def test_config_json_replays_the_run_exactly(tmp_path, short_config):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["generate", "an office with a desk", "--fast", "--trajectory", "living_room", "--config",
                 short_config, "--out", str(a), "--quiet", "--no-frames"]) == 0
    cfg = json.loads((a / "config.json").read_text())
    assert isinstance(cfg["trajectory"]["trajectory"], list)  # the resolved trajectory, not 'auto'
    assert "models" in cfg and cfg["models"]["steps"] == 50
    # no --trajectory, no --fast: config.json holds it all
    assert main(["generate", "an office with a desk", "--config", str(a / "config.json"), "--out", str(b),
                 "--quiet"]) == 0
    for name in ("mesh_stage1.ply", "mesh_stage2.ply", "mesh.ply"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_python_dash_m_runs_the_cli():
    """``python -m text2room`` is the ``text2room`` command: same output, same exit codes."""
    import subprocess
    import sys

    ok = subprocess.run([sys.executable, "-m", "text2room", "presets"], capture_output=True, text=True)
    assert ok.returncode == 0 and "bedroom" in ok.stdout.split()
    bad = subprocess.run([sys.executable, "-m", "text2room", "eval", "/nonexistent/run"], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and bad.stderr.count("text2room: error:") == 1 and "Traceback" not in bad.stderr
