"""A run owns its output folder, and a run that dies resumes exactly.

The reference is one uninterrupted run; a run killed (SIGKILL, at a random frame; or between the writes of its
checkpoint) and then resumed with ``--resume`` must give byte-identical ``mesh_stage1.ply``,
``mesh_stage2.ply`` and ``mesh.ply``.
"""

import json
import os
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

from text2room.cli import main
from text2room.run.folder import CHECKPOINT, STAGING

PROMPT = "a bedroom with a bed and a wardrobe"
MESHES = ("mesh_stage1.ply", "mesh_stage2.ply", "mesh.ply")


def args_for(out, short_config):
    return ["generate", PROMPT, "--fast", "--out", str(out), "--config", short_config, "--quiet"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory, short_config):
    out = tmp_path_factory.mktemp("ref") / "run"
    assert main(args_for(out, short_config)) == 0
    return out


@pytest.mark.slow
def test_two_runs_with_the_same_seed_are_byte_identical(reference, short_config, tmp_path, assert_same_meshes):
    assert main(args_for(tmp_path / "again", short_config)) == 0
    assert_same_meshes(reference, tmp_path / "again")
    for name in ("poses.json", "config.json", "run.json"):
        assert (tmp_path / "again" / name).exists()


@pytest.mark.slow
def test_final_stage_twice_gives_the_same_bytes(reference, tmp_path):
    from text2room.config import default_config, fast_config
    from text2room.exports.formats import read_ply, write_ply
    from text2room.method.surface import finalize_mesh

    fused = read_ply(reference / "mesh_stage2.ply")
    cfg = fast_config(default_config()).postprocess
    a = write_ply(finalize_mesh(fused, cfg, 0), tmp_path / "a.ply").read_bytes()
    b = write_ply(finalize_mesh(fused, cfg, 0), tmp_path / "b.ply").read_bytes()
    assert a == b


@pytest.mark.slow
def test_sigkill_at_a_random_frame_then_resume(reference, short_config, tmp_path, assert_same_meshes):
    out = tmp_path / "killed"
    kill_after = int(np.random.default_rng().integers(6, 20))  # frames written before the kill
    cmd = [sys.executable, "-m", "text2room.cli"] + args_for(out, short_config)
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    frames = out / STAGING / "frames"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if frames.is_dir() and len(list(frames.glob("*_rgb.png"))) >= kill_after:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "mesh.ply").exists() and not (out / "run.json").exists()
    # without --resume the unfinished run is not touched
    p = subprocess.run(cmd, capture_output=True, text=True)
    assert p.returncode == 2 and "--resume" in p.stderr and "unfinished run" in p.stderr
    p = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert_same_meshes(reference, out)
    assert not (out / STAGING).exists()


@pytest.mark.slow
def test_killed_while_writing_the_checkpoint(reference, short_config, tmp_path, monkeypatch, assert_same_meshes):
    from text2room import api

    out = tmp_path / "torn"
    real_savez = np.savez
    calls = {"n": 0}

    def dies_mid_write(fh, **arrays):
        calls["n"] += 1
        if calls["n"] == 2:  # the second checkpoint: half of it reaches the disk, then the process dies
            fh.write(b"PK\x03\x04" + b"\0" * 1000)
            (out / STAGING / ".checkpoint.killed.npz").write_bytes(b"PK\x03\x04")  # what SIGKILL leaves
            raise KeyboardInterrupt
        return real_savez(fh, **arrays)

    monkeypatch.setattr(api.np, "savez", dies_mid_write)
    monkeypatch.setattr("text2room.run.checkpoint.CHECKPOINT_INTERVAL_S", 0.0)  # a checkpoint after every trajectory
    assert main(args_for(out, short_config)) == 130
    monkeypatch.setattr(api.np, "savez", real_savez)
    assert (out / STAGING / CHECKPOINT).exists()  # the first checkpoint, whole
    assert main(args_for(out, short_config) + ["--resume"]) == 0
    assert_same_meshes(reference, out)
    assert not (out / STAGING).exists()


def test_damaged_checkpoint_is_one_line(short_config, tmp_path, capsys):
    out = tmp_path / "bad"
    (out / STAGING).mkdir(parents=True)
    (out / STAGING / CHECKPOINT).write_bytes(b"PK\x03\x04 truncated")
    code = main(args_for(out, short_config) + ["--resume"])
    err = capsys.readouterr().err
    assert code == 2 and "checkpoint" in err and "damaged" in err and "--overwrite" in err
    assert len([ln for ln in err.splitlines() if "error" in ln]) == 1


def test_resume_with_another_trajectory_is_refused(short_config, tmp_path, monkeypatch, capsys):
    from text2room.run import pipeline

    out = tmp_path / "mixed"
    real_step = pipeline.Text2RoomPipeline.step
    calls = {"n": 0}

    def dying_step(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 7:  # in the second trajectory, after the first checkpoint
            raise KeyboardInterrupt
        return real_step(self, *a, **k)

    monkeypatch.setattr(pipeline.Text2RoomPipeline, "step", dying_step)
    assert main(args_for(out, short_config)) == 130
    assert (out / STAGING / CHECKPOINT).exists() and not (out / "mesh.ply").exists()
    monkeypatch.setattr(pipeline.Text2RoomPipeline, "step", real_step)
    capsys.readouterr()
    code = main(args_for(out, short_config) + ["--resume", "--trajectory", "living_room"])
    err = capsys.readouterr().err
    assert code == 2 and "another prompt, trajectory or settings" in err


@pytest.mark.slow
def test_the_output_folder_is_one_unit(reference, short_config, tmp_path, capsys, assert_same_meshes):
    # a finished run is refused without --overwrite, and cleared with it
    out = tmp_path / "unit"
    assert main(args_for(out, short_config) + ["--no-completion"]) == 0
    n_frames = len(list((out / "frames").glob("*_rgb.png")))
    capsys.readouterr()
    assert main(args_for(out, short_config)) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(args_for(out, short_config) + ["--resume"]) == 2
    assert "finished run" in capsys.readouterr().err
    (out / "frames" / "9999_rgb.png").write_bytes(b"stale")
    assert main(args_for(out, short_config) + ["--overwrite"]) == 0
    assert not (out / "frames" / "9999_rgb.png").exists()
    assert len(list((out / "frames").glob("*_rgb.png"))) > n_frames  # now with the completion frames
    assert_same_meshes(reference, out)
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []  # no temp files left
    # every mesh says which run wrote it, and eval checks it
    from text2room.exports.formats import ply_run_id

    run_id = json.loads((out / "run.json").read_text())["run_id"]
    assert all(ply_run_id(out / n) == run_id for n in MESHES)
    # files get normal permissions under the usual umask
    mode = stat.S_IMODE(os.stat(out / "mesh.ply").st_mode)
    assert mode == 0o666 & ~_umask()


def test_overwrite_never_clears_a_foreign_folder(short_config, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    assert main(args_for(out, short_config) + ["--overwrite"]) == 2
    assert "clears only a text2room output folder" in capsys.readouterr().err
    assert (out / "thesis.tex").read_text() == "precious"


@pytest.mark.slow
def test_eval_refuses_a_folder_that_mixes_two_runs(reference, tmp_path, capsys):
    import shutil

    from text2room.exports.formats import read_ply, write_ply

    mixed = tmp_path / "mixed"
    shutil.copytree(reference, mixed)
    write_ply(read_ply(reference / "mesh.ply"), mixed / "mesh.ply", run_id="0123456789abcdef")
    code = main(["eval", str(mixed), "--views", "2"])
    err = capsys.readouterr().err
    assert code == 2 and "mixes two runs" in err


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_checkpoints_first_last_and_every_interval(monkeypatch, tmp_path):
    from text2room.run import checkpoint

    saved = []
    monkeypatch.setattr(checkpoint, "save_checkpoint", lambda staging, state, fp: saved.append(state.next_frame))
    clock = {"t": 0.0}
    monkeypatch.setattr(checkpoint.time, "perf_counter", lambda: clock["t"])
    monkeypatch.setattr(checkpoint, "CHECKPOINT_INTERVAL_S", 30.0)
    save = checkpoint.Checkpointer(tmp_path, "fp", n_frames=50)

    class State:
        next_frame = 0

    for frame, t in ((10, 5.0), (20, 20.0), (30, 36.0), (40, 50.0), (50, 55.0)):  # trajectory ends
        State.next_frame, clock["t"] = frame, t
        save(State())
    assert saved == [10, 30, 50]  # the first; the one 31 s after it; the last (19 s after the one before)


def test_background_writer_keeps_order_and_hands_back_the_first_error():
    from text2room.exports.formats import BackgroundWriter

    done = []
    w = BackgroundWriter(max_pending=2)  # (a small queue: submit waits for room)
    for k in range(20):
        w.submit(done.append, k)
    w.wait()
    assert done == list(range(20))

    def fails():
        raise OSError(28, "No space left on device")

    w.submit(fails)
    w.submit(done.append, "after the error")  # skipped
    with pytest.raises(OSError, match="No space left"):
        w.wait()
    with pytest.raises(OSError):  # and raised again, until the writer is done with
        w.submit(done.append, "later")
    w.close(raise_errors=False)
    assert done == list(range(20))
    with pytest.raises(OSError):
        w.close()


def test_a_background_checkpoint_is_the_state_when_it_was_taken(tmp_path):
    """The checkpoint written on the writer's thread holds the same bytes as save_checkpoint's, even if the
    fused mesh changes right after the call (the pipeline goes on with the next frame)."""
    from text2room.exports.formats import BackgroundWriter
    from text2room.mesh import Mesh
    from text2room.run import checkpoint
    from text2room.run.pipeline import PipelineState

    rng = np.random.default_rng(0)
    mesh = Mesh(rng.random((50, 3)).astype(np.float32), rng.random((50, 3)).astype(np.float32),
                rng.integers(0, 50, (80, 3)))
    state = PipelineState(mesh, next_frame=7, weights=rng.random(50))
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    checkpoint.save_checkpoint(tmp_path / "a", state, "fp")
    w = BackgroundWriter()
    gate = __import__("threading").Event()
    w.submit(gate.wait)  # the checkpoint waits behind this until the state has changed
    save = checkpoint.Checkpointer(tmp_path / "b", "fp", n_frames=7, writer=w)
    w_wait = w.wait
    w.wait = lambda: None  # (the Checkpointer waits for the writer first: here that would be for ever)
    save(state)
    w.wait = w_wait
    state.fused.view().vertices[:] = 0  # the pipeline moves vertices, and goes on
    state.fused.weights[:] = 0
    state.next_frame = 8
    gate.set()
    w.close()
    written = (tmp_path / "b" / checkpoint.CHECKPOINT).read_bytes()
    assert written == (tmp_path / "a" / checkpoint.CHECKPOINT).read_bytes()
    loaded = checkpoint.load_checkpoint(tmp_path / "b", "fp")
    assert loaded is not None and loaded.next_frame == 7
    np.testing.assert_array_equal(loaded.mesh.vertices, mesh.vertices)
