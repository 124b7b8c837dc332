"""Nothing of the user's is lost, and nothing half-checked runs (issue 27; ``bench/reliability.py`` re-runs
every case of these families and more).

1. The output folder is the user's: ``--overwrite`` clears only a folder that provably holds a text2room run,
   and only the files that run wrote; a folder inside a run is refused; no subcommand overwrites a run's own
   outputs.
2. A checkpoint is validated in full against its run; a lock keeps a second process out of a staging folder.
3. Input is checked before anything is written to ``--out``.
4. An empty mesh is one line naming the likely cause, exit 2.
5. ``generate``'s own arguments are type-checked.
"""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

import text2room
from text2room.api import BACKENDS, EmptyMeshError, resolve_run
from text2room.cli import main
from text2room.config import default_config, update
from text2room.errors import ArgumentError, PortContractError, Text2RoomError
from text2room.evaluate.run import check_run_id
from text2room.run.backends import synthetic_backend
from text2room.run.folder import CHECKPOINT, STAGING

PROMPT = "a bedroom with a bed and a wardrobe"
# a tiny run: two frames of one trajectory, no completion (a few seconds)
TINY = {"trajectory": {"max_trajectories": 1, "n_images": 2}, "completion": {"enabled": False}}


def errors_of(err: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("text2room: error:")]


def assert_one_line(code, err, needle, expected=2):
    assert code == expected, err
    assert "Traceback" not in err
    errors = errors_of(err)
    assert len(errors) == 1 and needle in errors[0], err


@pytest.fixture(scope="module")
def tiny_config(tmp_path_factory):
    p = tmp_path_factory.mktemp("cfg") / "tiny.json"
    p.write_text(json.dumps(TINY))
    return str(p)


@pytest.fixture(scope="module")
def finished(tmp_path_factory, tiny_config):
    """A finished tiny run (tests copy it before they change it)."""
    out = tmp_path_factory.mktemp("fin") / "run"
    assert main(["generate", PROMPT, "--fast", "--quiet", "--config", tiny_config, "--out", str(out)]) == 0
    return out


def copy_of(folder, tmp_path, name="run"):
    dst = tmp_path / name
    shutil.copytree(folder, dst, symlinks=True)
    return dst


def snapshot(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------------------------------- 1. the folder
def test_overwrite_refuses_a_folder_with_another_tools_run_json(tmp_path, run_cli, tiny_config):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"tool": "something else"}))
    (out / "thesis.tex").write_text("precious")
    before = snapshot(out)
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", tiny_config, "--out", str(out),
                            "--overwrite"])
    assert_one_line(code, err, "clears only a text2room output folder")
    assert "run.json that text2room did not write" in err
    assert snapshot(out) == before and not (out / STAGING).exists()


def test_a_run_json_that_copies_our_fields_but_no_mesh_of_that_run_is_not_ours(tmp_path, finished, run_cli,
                                                                            tiny_config):
    out = tmp_path / "fake"
    out.mkdir()
    (out / "run.json").write_bytes((finished / "run.json").read_bytes())  # our format, but no mesh proves it
    (out / "notes.txt").write_text("mine")
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", tiny_config, "--out", str(out),
                            "--overwrite"])
    assert_one_line(code, err, "clears only a text2room output folder")
    assert (out / "notes.txt").read_text() == "mine"


def test_overwrite_of_our_run_keeps_the_users_files_beside_it(tmp_path, finished, run_cli, tiny_config):
    out = copy_of(finished, tmp_path)
    (out / "thesis.tex").write_text("precious")
    (out / "frames" / "notes.txt").write_text("about frame 0")
    (out / "figures").mkdir()
    (out / "figures" / "plot.pdf").write_text("%PDF")
    (out / "frames" / "9999_rgb.png").write_bytes(b"stale")  # ours by its name: removed
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", tiny_config, "--out", str(out),
                            "--overwrite"])
    assert code == 0, err
    assert (out / "thesis.tex").read_text() == "precious"
    assert (out / "frames" / "notes.txt").read_text() == "about frame 0"
    assert (out / "figures" / "plot.pdf").read_text() == "%PDF"
    assert not (out / "frames" / "9999_rgb.png").exists()
    assert (out / "mesh.ply").read_bytes() == (finished / "mesh.ply").read_bytes()


@pytest.mark.parametrize("inside", ["sub", "frames/sub", f"{STAGING}/x"])
def test_out_inside_a_run_is_refused(tmp_path, finished, run_cli, tiny_config, inside):
    run = copy_of(finished, tmp_path)
    (run / STAGING).mkdir(exist_ok=True) if inside.startswith(STAGING) else None
    before = snapshot(run)
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", tiny_config,
                            "--out", str(run / inside)])
    assert_one_line(code, err, "is inside the text2room run")
    assert snapshot(run) == before and not (run / inside).exists()


@pytest.mark.parametrize("args", [
    ["export", "{run}", "--format", "ply", "--faces", "100", "--out", "{run}/mesh.ply"],
    ["export", "{run}", "--format", "ply", "--out", "{run}/mesh_stage1.ply"],
    ["export", "{run}", "--format", "ply", "--out", "{run}/ground_truth.ply"],
    ["export", "{run}", "--format", "glb", "--out", "{run}/mesh.glb"],
    ["export", "{run}", "--format", "ply", "--out", "{run}/frames/0000_rgb.ply"],
    ["preview", "--out", "{run}/trajectory.png"],
])
def test_no_subcommand_overwrites_a_runs_own_outputs(tmp_path, finished, run_cli, args):
    run = copy_of(finished, tmp_path)
    before = snapshot(run)
    code, _, err = run_cli([a.format(run=run) for a in args])
    assert code == 2 and len(errors_of(err)) == 1, err
    assert snapshot(run) == before
    check_run_id(run, json.loads((run / "run.json").read_text()))  # eval's own check: the folder is one run


def test_export_beside_a_run_still_works(tmp_path, finished, run_cli):
    run = copy_of(finished, tmp_path)
    code, _, err = run_cli(["export", str(run), "--format", "ply", "--faces", "100"])
    assert code == 0, err
    code, _, err = run_cli(["export", str(run), "--format", "ply", "--faces", "100"])  # again: its own file
    assert code == 0, err
    assert (run / "mesh_export.ply").is_file()


# ---------------------------------------------------------------------------------------- 2. the checkpoint
@pytest.fixture(scope="module")
def interrupted(tmp_path_factory, short_config):
    """An unfinished run (killed in its second trajectory, after the first checkpoint) and its frame count."""
    from text2room.run import pipeline

    out = tmp_path_factory.mktemp("int") / "run"
    real_step = pipeline.Text2RoomPipeline.step
    calls = {"n": 0}

    def dying_step(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return real_step(self, *a, **k)

    pipeline.Text2RoomPipeline.step = dying_step
    try:
        assert main(["generate", PROMPT, "--fast", "--quiet", "--config", short_config, "--out", str(out)]) == 130
    finally:
        pipeline.Text2RoomPipeline.step = real_step
    assert (out / STAGING / CHECKPOINT).is_file()
    return out


def edit_checkpoint(path, state=None, **arrays):
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(data["state"].tobytes().decode())
    if state:
        meta.update(state)
    data["state"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    for k, fn in arrays.items():
        data[k] = fn(data[k])
    with open(path, "wb") as fh:
        np.savez(fh, **data)


@pytest.mark.parametrize("edit,why", [
    (dict(state={"next_frame": 1_000_000}), "next frame 1000000 of"),
    (dict(state={"next_frame": -3}), "next frame -3"),
    (dict(state={"next_frame": 2.5}), "next frame 2.5"),
    (dict(weights=lambda w: w[: len(w) // 2]), "weights for"),
    (dict(vertices=lambda v: np.where(np.arange(len(v))[:, None] == 0, np.nan, v)), "NaN or inf"),
    (dict(faces=lambda f: f[: len(f) // 2]), None),  # consistent on its own: accepted (a mesh with fewer faces)
])
def test_a_checkpoint_is_checked_against_its_run(tmp_path, interrupted, short_config, run_cli, edit, why):
    out = copy_of(interrupted, tmp_path)
    edit_checkpoint(out / STAGING / CHECKPOINT, **edit)
    if why is None:
        from text2room.run.checkpoint import load_checkpoint

        fp = json.loads(np.load(out / STAGING / CHECKPOINT)["state"].tobytes())["fingerprint"]
        assert load_checkpoint(out / STAGING, fp, 24, out / STAGING / "frames") is not None
        return
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", short_config, "--out", str(out),
                            "--resume"])
    assert_one_line(code, err, "is damaged")
    assert why in err and "--overwrite" in err
    assert not (out / "mesh.ply").exists()


def test_frames_missing_from_staging_are_damage(tmp_path, interrupted, short_config, run_cli):
    out = copy_of(interrupted, tmp_path)
    (out / STAGING / "frames" / "0003_depth.png").unlink()
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", short_config, "--out", str(out),
                            "--resume"])
    assert_one_line(code, err, "frame 0003_depth.png is missing")


LOCKER = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)
fcntl.flock(fd, fcntl.LOCK_EX)
print("locked", flush=True)
time.sleep(60)
"""


def test_a_second_process_on_the_same_folder_is_refused(tmp_path, interrupted, short_config, run_cli):
    out = copy_of(interrupted, tmp_path)
    holder = subprocess.Popen([sys.executable, "-c", LOCKER, str(out / STAGING / ".lock")], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        before = snapshot(out)
        for flag in ("--resume", "--overwrite"):
            code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", short_config,
                                    "--out", str(out), flag])
            assert_one_line(code, err, "another text2room process is working in")
        assert snapshot(out) == before  # (--overwrite cleared nothing)
    finally:
        holder.kill()
        holder.wait()
    # the lock goes with the process that held it: now the resume runs
    code, _, err = run_cli(["generate", PROMPT, "--fast", "--quiet", "--config", short_config, "--out", str(out),
                            "--resume"])
    assert code == 0, err
    assert not (out / STAGING).exists()


def test_the_lock_is_released_when_a_run_fails(tmp_path, short_config, run_cli):
    out = tmp_path / "o"
    cfg = update(default_config(), TINY)
    with pytest.raises(PortContractError):
        text2room.generate(PROMPT, out, config=cfg, fast=True, progress=False, inpainter=FloatInpainter(255.0),
                           depth_estimator=ConstantDepth(2.0))
    assert (out / STAGING).is_dir()  # the unfinished run stays, for the user to look at
    res = text2room.generate(PROMPT, out, config=cfg, fast=True, progress=False, overwrite=True)
    assert res.mesh.n_faces > 0


# ---------------------------------------------------------------------------------------- 3. checks before work
def test_a_trajectory_entry_with_a_huge_n_images_is_refused_at_once(tmp_path, run_cli):
    traj = tmp_path / "t.json"
    traj.write_text(json.dumps([{"fn_name": "rot_left", "n_images": 10**12}]))
    for fast in (["--fast"], []):
        code, _, err = run_cli(["generate", PROMPT, "--trajectory", str(traj), "--out", str(tmp_path / "o")] + fast)
        assert_one_line(code, err, "field 'n_images': must be a positive int, at most 1000")
        assert not (tmp_path / "o").exists()


def test_trajectory_entry_values_are_range_checked():
    from text2room.trajectories import TrajectoryError, load_trajectory

    for entry, needle in [({"fn_name": "forward", "surface_normal_threshold": 5}, "in -1..1"),
                          ({"fn_name": "forward", "fn_args": {"distance": 1e300}}, "fn_args.distance"),
                          ({"fn_name": "sphere_rot", "adaptive": [{"arg": "radius", "delta": 1e9}]}, "delta")]:
        with pytest.raises(TrajectoryError, match=needle.replace(".", r"\.")):
            load_trajectory([entry])


def test_a_big_trajectory_file_is_refused_before_its_entries_are_read(tmp_path, run_cli):
    many = tmp_path / "many.json"
    many.write_text(json.dumps([{"fn_name": "forward"}] * 5000))
    code, _, err = run_cli(["generate", PROMPT, "--trajectory", str(many), "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "at most 1000 entries, this one 5000")
    huge = tmp_path / "huge.json"
    huge.write_text("[" + " " * (5 << 20) + "]")
    code, _, err = run_cli(["generate", PROMPT, "--trajectory", str(huge), "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "MB")
    assert not (tmp_path / "o").exists()


def test_only_regular_files_are_read(tmp_path, run_cli):
    code, _, err = run_cli(["generate", PROMPT, "--config", "/dev/null", "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "is not a regular file")
    code, _, err = run_cli(["generate", PROMPT, "--trajectory", "/dev/null", "--out", str(tmp_path / "o")])
    assert_one_line(code, err, "is not a regular file")
    assert not (tmp_path / "o").exists()


def test_a_port_without_its_method_is_refused_before_the_folder_is_touched(tmp_path):
    out = tmp_path / "o"
    with pytest.raises(PortContractError, match=r"inpainter has no inpaint\(\) method"):
        text2room.generate(PROMPT, out, config=update(default_config(), TINY), fast=True, progress=False,
                           inpainter=object(), depth_estimator=ConstantDepth(2.0))
    assert not out.exists()  # so that a rerun is not refused as "an unfinished run"


def test_a_backend_that_fails_to_load_leaves_out_untouched(tmp_path, monkeypatch):
    from text2room.models import StartImageError

    def failing(prompt, config, first_camera_center=None):
        raise StartImageError("cannot read start image 'missing.png': no such file")

    monkeypatch.setitem(BACKENDS, "failing", failing)
    out = tmp_path / "o"
    with pytest.raises(StartImageError):
        text2room.generate(PROMPT, out, backend="failing", config=update(default_config(), TINY), fast=True,
                           progress=False)
    assert not out.exists()


def test_an_input_the_backend_does_not_use_gets_a_warning(tmp_path, run_cli, caplog):
    (tmp_path / "f").write_text("x")  # --out a file: refused right after the warning, before any work
    caplog.set_level("INFO", logger="text2room")
    code, _, err = run_cli(["generate", PROMPT, "--start-image", str(tmp_path / "corrupt.png"), "--steps", "20",
                            "--out", str(tmp_path / "f")])
    assert code == 2
    warnings = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert len(warnings) == 1 and "--start-image, --steps not used by the synthetic backend" in warnings[0]


class FloatInpainter:
    def __init__(self, scale):
        self.scale = scale

    def inpaint(self, image, mask, prompt, negative_prompt, view):
        return np.full(image.shape, 0.5 * self.scale, np.float32)


class ConstantDepth:
    def __init__(self, value, dtype=np.float32):
        self.value, self.dtype = value, dtype

    def predict(self, image, view, known_depth):
        return np.full(image.shape[:2], self.value, self.dtype)


def test_an_inpainter_returning_floats_in_0_255_is_refused(tmp_path):
    with pytest.raises(PortContractError, match="float pixels from 127.5 to 127.5"):
        text2room.generate("a room", None, config=update(default_config(), TINY), fast=True, progress=False,
                           inpainter=FloatInpainter(255.0), depth_estimator=ConstantDepth(2.0))
    res = text2room.generate("a room", None, config=update(default_config(), TINY), fast=True, progress=False,
                             inpainter=FloatInpainter(1.0), depth_estimator=ConstantDepth(2.0))
    assert np.allclose(res.mesh.colors, 0.5, atol=1 / 255)


# ---------------------------------------------------------------------------------------- 4. an empty mesh
def _synthetic_ports(scale=1.0, dtype=None):
    cfg = update(default_config(), {"trajectory": {"max_trajectories": 2}, "completion": {"max_poses": 4}})
    prompt, resolved, frames = resolve_run("a bedroom", cfg, fast=True)
    be = synthetic_backend(prompt, resolved, np.linalg.inv(frames[0].world_to_camera)[:3, 3])

    class Depth:
        def predict(self, image, view, known_depth):
            d = be.depth_estimator.predict(image, view, known_depth) * scale
            return d.astype(dtype) if dtype is not None else d

    return cfg, be.inpainter, Depth()


@pytest.mark.parametrize("scale,dtype,needle", [
    (1e-30, None, "median 2.5"),
    (1000.0, np.uint16, "uint16 millimetres must be divided by 1000"),
])
def test_unusable_depth_gives_one_line_and_leaves_nothing(tmp_path, scale, dtype, needle):
    cfg, inpainter, depth = _synthetic_ports(scale, dtype)
    out = tmp_path / "o"
    with pytest.raises(EmptyMeshError, match="the mesh is empty after") as info:
        text2room.generate("a bedroom", out, config=cfg, fast=True, progress=False, inpainter=inpainter,
                           depth_estimator=depth)
    assert needle in str(info.value) and "depth is unusable" in str(info.value) and "\n" not in str(info.value)
    assert info.value.exit_code == 2
    assert not out.exists()  # the staging folder of a run that cannot succeed is not left behind


def test_an_empty_mesh_names_small_frames():
    from text2room.mesh import Mesh
    from text2room.run.run import check_mesh

    cfg = update(default_config(), {"camera": {"width": 16, "height": 16}})
    with pytest.raises(EmptyMeshError, match=r"frames are too small \(16x16 px: use --resolution 64"):
        check_mesh(Mesh(), "stage 1", cfg, [2.0, 2.1])


# ---------------------------------------------------------------------------------------- 5. the API's arguments
@pytest.mark.parametrize("kwargs,name", [
    ({"trajectory": {}}, "trajectory"),
    ({"trajectory": 5}, "trajectory"),
    ({"config": {"seed": 1}}, "config"),
    ({"seed": "1"}, "seed"),
    ({"seed": True}, "seed"),
    ({"backend": 3}, "backend"),
    ({"backend_options": ["steps", 3]}, "backend_options"),
    ({"fast": "yes"}, "fast"),
    ({"resume": 1}, "resume"),
    ({"progress": None}, "progress"),
    ({"out_dir": 5}, "out_dir"),
])
def test_generate_checks_its_arguments_types(tmp_path, kwargs, name):
    kwargs = {"out_dir": tmp_path / "o", **kwargs}
    with pytest.raises(ArgumentError, match=rf"generate\({name}=\.\.\.\) must be") as info:
        text2room.generate(PROMPT, **kwargs)
    assert isinstance(info.value, Text2RoomError) and isinstance(info.value, TypeError)
    assert not (tmp_path / "o").exists()
    with pytest.raises(ArgumentError, match=r"generate\(prompt=\.\.\.\)"):
        text2room.generate(5)  # type: ignore[arg-type]
