"""`text2room video`: flythrough.mp4 of a run, H.264 yuv420p, read back with imageio-ffmpeg's ffmpeg."""

import json

import numpy as np
import pytest

from text2room.camera import camera_center, pose_from_yaw_pitch, yaw_pitch_of
from text2room.cli import main
from text2room.exports.video import flythrough_poses, path_poses, probe


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("video") / "run"
    cfg = out.parent / "c.json"
    cfg.write_text(json.dumps({"trajectory": {"max_trajectories": 2}, "completion": {"max_poses": 2},
                               "postprocess": {"poisson_depth": 6}}))
    assert main(["generate", "a bedroom", "--fast", "--no-frames", "--video", "--config", str(cfg), "--out", str(out),
                 "--quiet"]) == 0
    return out


@pytest.mark.slow
def test_generate_video_writes_h264_yuv420p(small_run):
    info = probe(small_run / "flythrough.mp4")
    assert info["codec"] == "h264" and info["pix_fmt"].startswith("yuv420p")
    assert info["size"] == (640, 360) and info["frames"] == 24 * 8 + 24 * 6


@pytest.mark.slow
def test_video_command_frame_count_size_and_repeatability(small_run, tmp_path, capsys):
    a, b = tmp_path / "a.mp4", tmp_path / "b.mp4"
    for p in (a, b):
        assert main(["video", str(small_run), "--out", str(p), "--fps", "10", "--path-seconds", "1.5",
                     "--turn-seconds", "1", "--size", "160x90", "--quiet"]) == 0
    info = probe(a)
    assert info["codec"] == "h264" and info["size"] == (160, 90) and info["frames"] == 15 + 10
    assert a.read_bytes() == b.read_bytes()
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(a))
    next(reader)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert len(frames) == 25 and np.mean([f.std() for f in frames]) > 5  # the room, not black frames


def test_path_passes_through_its_keyframes_and_the_turn_goes_round():
    poses = [pose_from_yaw_pitch([0.1 * k, 1.5, 0.0], 10.0 * k, 0.0) for k in range(5)]
    path = path_poses(poses, 9, n_keyframes=5)
    np.testing.assert_allclose(path[0], poses[0], atol=1e-9)
    np.testing.assert_allclose(path[-1], poses[-1], atol=1e-9)
    np.testing.assert_allclose(path[4], poses[2], atol=1e-9)  # t = 2 exactly
    full = flythrough_poses(poses, fps=4, path_seconds=1, turn_seconds=2)
    assert len(full) == 4 + 8
    turn = full[4:]
    centre = np.mean([camera_center(p) for p in poses], axis=0)
    assert all(np.allclose(camera_center(p), centre) for p in turn)
    yaws = np.unwrap(np.radians([yaw_pitch_of(p)[0] for p in turn]))
    assert np.all(np.diff(yaws) > 0) and abs(np.degrees(yaws[-1] - yaws[0]) - 315.0) < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("args,needle", [
    (["--size", "641x360"], "must be even"),
    (["--size", "big"], "--size must be WIDTHxHEIGHT"),
    (["--fps", "0"], "fps must be an integer >= 1"),
])
def test_video_bad_input(small_run, args, needle, tmp_path, capsys):
    assert main(["video", str(small_run), "--out", str(tmp_path / "v.mp4"), "--quiet"] + args) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "v.mp4").exists()


def test_video_of_a_folder_that_is_no_run(tmp_path, capsys):
    assert main(["video", str(tmp_path)]) == 2
    assert "holds no poses.json" in capsys.readouterr().err
