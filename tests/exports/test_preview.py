"""`text2room preview`: a top-down plot of a trajectory's cameras, before anything runs, and the plot every
run writes of the poses it used."""

import json

import numpy as np
import pytest
from PIL import Image

from text2room import trajectories as traj
from text2room.cli import main
from text2room.exports.preview import cameras_path, frustum_xz, read_plotted


@pytest.mark.parametrize("preset", traj.list_presets())
def test_preview_of_every_preset_plots_the_frames_of_frames_for(preset, tmp_path, capsys):
    out = tmp_path / f"{preset}.png"
    assert main(["preview", "--trajectory", preset, "--prompt", "a bedroom with a bed", "--out", str(out)]) == 0
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[0] > 300 and img.std() > 10  # a picture, not a blank page
    plotted = read_plotted(out)
    frames = traj.frames_for(traj.resolve_trajectory(preset, "a bedroom with a bed"), "a bedroom with a bed", "")
    centres = np.concatenate([np.array(g["centers"]).reshape(-1, 3) for g in plotted])
    expected = np.array([np.linalg.inv(f.world_to_camera)[:3, 3] for f in frames])
    np.testing.assert_allclose(centres, expected, atol=1e-12)
    assert len(plotted) == len({f.trajectory_index for f in frames})
    indices = sorted({f.trajectory_index for f in frames})
    prompts = [{f.prompt for f in frames if f.trajectory_index == t} for t in indices]
    # each trajectory's prompt is in the legend
    assert all(any(p in g["label"] for p in ps) for g, ps in zip(plotted, prompts, strict=True))
    assert str(out) in capsys.readouterr().out


def test_frustum_points_along_the_view_direction():
    from text2room.camera import Intrinsics, View, look_at

    E = look_at(np.array([1.0, 1.5, 2.0]), np.array([1.0, 1.5, 5.0]))  # looks along +z
    tri = frustum_xz(View(Intrinsics.from_fov(90, 64, 64), E), length=1.0)
    np.testing.assert_allclose(tri[0], [1.0, 2.0])
    assert tri[1][1] > 2.0 and tri[2][1] > 2.0  # both edges ahead of the camera
    np.testing.assert_allclose(np.linalg.norm(tri[1:] - tri[0], axis=1), 1.0)
    assert abs(abs(tri[1][0] - tri[2][0]) - np.sqrt(2)) < 1e-6  # 90° field of view


@pytest.mark.parametrize("args,needle", [
    (["--trajectory", "castle"], "unknown trajectory 'castle'"),
    (["--n-images", "0"], "--n-images must be in 1..1000"),
    (["--out", "plot.jpg"], "must name a .png"),
])
def test_preview_bad_input(args, needle, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["preview"] + args) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_a_run_plots_the_poses_it_used(tmp_path):
    out = tmp_path / "run"
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps({"trajectory": {"max_trajectories": 2}, "completion": {"max_poses": 3},
                               "postprocess": {"poisson": False}}))
    assert main(["generate", "a bedroom", "--fast", "--no-frames", "--config", str(cfg), "--out", str(out),
                 "--quiet"]) == 0
    assert (out / "trajectory.png").is_file() and cameras_path(out / "trajectory.png").is_file()
    poses = json.loads((out / "poses.json").read_text())
    plotted = read_plotted(out / "trajectory.png")
    centres = np.concatenate([np.array(g["centers"]).reshape(-1, 3) for g in plotted])
    used = np.array([np.linalg.inv(np.array(p["world_to_camera"]))[:3, 3] for p in poses])
    # the same poses (grouped per trajectory, then completion), with the adaptive step-backs applied
    np.testing.assert_allclose(np.sort(centres, axis=0), np.sort(used, axis=0), atol=1e-9)
    labels = [g["label"] for g in plotted]
    assert labels[0].startswith("0:") and any(lb.startswith("completion") for lb in labels) == any(
        p["stage"] == "completion" for p in poses)
    assert {p["trajectory"] for p in poses if p["stage"] == "generation"} == {0, 1}
