"""``text2room batch``: a spec of rooms, here one after another or as Ray tasks.

The reference is a sequential ``--ray local`` run of three small synthetic scenes. The same spec on a local
Ray instance, with the worker of one scene SIGKILLed after its first checkpoint, must retry that scene,
resume it from the checkpoint and give byte-identical meshes; a second invocation skips all three in under
5 s. A bad spec fails before anything is written; a failing scene does not stop the others.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from text2room.batch import BATCH_DIR, SCENES_FAILED, default_name, read_attempts, read_spec
from text2room.cli import main
from text2room.run.folder import CHECKPOINT, STAGING

# --fast, then smaller still: 64x64 frames, 2 trajectories of 3 frames, 2 completion poses, Poisson depth 6
SMALL = {"camera": {"width": 64, "height": 64}, "trajectory": {"max_trajectories": 2, "n_images": 3},
         "completion": {"max_poses": 2, "score_resolution": 32}, "postprocess": {"poisson_depth": 6},
         "output": {"glb": False, "transforms_views": 1, "save_frames": False}}
# the scene that is killed: more trajectories, so that it is still running well after its first checkpoint
LONG = {**SMALL, "trajectory": {"max_trajectories": 8, "n_images": 3}}
SCENES = [
    {"prompt": "a bedroom with a bed and a wardrobe", "config": SMALL, "name": "bedroom"},
    {"prompt": "a kitchen with a table", "seed": 1, "config": LONG, "name": "kitchen"},
    {"prompt": "an office with a desk", "seed": 2, "config": SMALL},  # named office-with-a-desk... by default
]
KILLED = "kitchen"
MESHES = ("mesh_stage1.ply", "mesh_stage2.ply", "mesh.ply")
HUGE = {"camera": {"width": 4096, "height": 4096}, "trajectory": {"n_images": 1000, "max_trajectories": 1}}  # ~1 TB


def write_spec(path, scenes):
    lines = ["# rooms", ""] + [json.dumps(s) for s in scenes]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


def names():
    return ["bedroom", "kitchen", default_name(SCENES[2]["prompt"], 2)]


def table(out):
    return {r["name"]: r for r in json.loads((out / "batch.json").read_text())["scenes"]}


def assert_one_error(code, err, needle, expected_code=2):
    errors = [ln for ln in err.strip().splitlines() if ln.startswith("text2room: error:")]
    assert code == expected_code, err
    assert "Traceback" not in err
    assert len(errors) == 1 and len(err.strip().splitlines()) == 1, err
    assert needle in errors[0], errors[0]


@pytest.fixture(scope="module")
def spec(tmp_path_factory):
    return write_spec(tmp_path_factory.mktemp("spec") / "rooms.jsonl", SCENES)


@pytest.fixture(scope="module")
def local_run(spec, tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "rooms"
    t0 = time.perf_counter()
    assert main(["batch", spec, "--out", str(out), "--ray", "local", "--fast", "--quiet"]) == 0
    print(f"sequential batch of 3 scenes: {time.perf_counter() - t0:.1f} s")
    return out


def test_sequential_run_writes_each_scene_as_generate_does(local_run):
    rows = table(local_run)
    assert sorted(rows) == sorted(names())
    for name, r in rows.items():
        assert r["status"] == "done" and r["error"] == "" and r["attempts"] == 1, r
        run = json.loads((local_run / name / "run.json").read_text())
        assert r["run_id"] == run["run_id"] and r["frames"] == run["frames"] > 0
        assert r["faces"] == run["faces"]["final"] > 0 and r["wall_s"] > 0
        assert not (local_run / name / STAGING).exists()
        assert all((local_run / name / m).is_file() for m in MESHES)
    assert json.loads((local_run / "kitchen" / "run.json").read_text())["seed"] == 1
    header = (local_run / "batch.csv").read_text().splitlines()[0]
    assert header.startswith("name,prompt,seed,backend,status,error,attempts,frames,faces,wall_s")
    assert len((local_run / "batch.csv").read_text().splitlines()) == 4


def test_a_batch_scene_is_the_run_generate_makes(local_run, tmp_path, assert_same_meshes):
    # its config.json replayed by `text2room generate` gives the same run id and the same bytes
    out = tmp_path / "one"
    cfg = str(local_run / "bedroom" / "config.json")
    assert main(["generate", SCENES[0]["prompt"], "--config", cfg, "--out", str(out), "--quiet"]) == 0
    assert_same_meshes(local_run / "bedroom", out)
    run = json.loads((out / "run.json").read_text())
    assert run["run_id"] == table(local_run)["bedroom"]["run_id"]


def _ray_available():
    try:
        import ray  # noqa: F401
    except ImportError:
        if os.environ.get("TEXT2ROOM_REQUIRE_RAY"):
            pytest.fail("the Ray test needs ray (pip install -e \".[ray]\"; required in CI)")
        pytest.skip("needs ray (pip install -e \".[ray]\")")


@pytest.mark.slow
def test_ray_worker_killed_mid_run_is_retried_and_resumes_byte_identical(spec, local_run, tmp_path,
                                                                         assert_same_meshes):
    _ray_available()
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}  # --ray auto: a new local instance
    out = tmp_path / "ray"
    cmd = [sys.executable, "-m", "text2room.cli", "batch", spec, "--out", str(out), "--ray", "auto", "--fast",
           "--gpus-per-scene", "0", "--max-retries", "2", "--quiet"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    checkpoint = out / KILLED / STAGING / CHECKPOINT
    try:
        deadline = time.time() + 240
        while time.time() < deadline and proc.poll() is None:
            if checkpoint.exists() and read_attempts(out / BATCH_DIR, KILLED):
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the batch ended before the scene could be killed: " + proc.stderr.read()
        assert checkpoint.exists(), "no checkpoint in time"
        victim = read_attempts(out / BATCH_DIR, KILLED)[0]["pid"]
        assert victim != proc.pid  # a Ray worker, not the driver
        os.kill(victim, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    elapsed = time.perf_counter() - t0
    print(f"Ray batch of 3 scenes with one worker killed: {elapsed:.1f} s")
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr
    meta = json.loads((out / "batch.json").read_text())
    assert meta["mode"] == "ray" and meta["counts"] == {"done": 3, "skipped": 0, "failed": 0, "pending": 0}
    rows = table(out)
    attempts = read_attempts(out / BATCH_DIR, KILLED)
    assert rows[KILLED]["attempts"] == 2 and len(attempts) == 2, attempts
    assert attempts[1]["pid"] != victim
    assert attempts[0]["found"] == "new"
    assert attempts[1]["found"] == "unfinished" and attempts[1]["checkpoint"], attempts  # it resumed
    for name in names():
        assert rows[name]["status"] == "done", rows[name]
        if name != KILLED:
            assert rows[name]["attempts"] == 1
        assert_same_meshes(local_run / name, out / name)
    assert not (out / KILLED / STAGING).exists()

    # a second invocation skips all three, without starting Ray
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    elapsed = time.perf_counter() - t0
    print(f"second invocation, 3 scenes skipped: {elapsed:.2f} s")
    assert p.returncode == 0, p.stderr
    assert all(r["status"] == "skipped" for r in table(out).values())
    assert "3 skipped" in p.stdout


def test_ray_refuses_what_the_cluster_cannot_run_before_writing(spec, tmp_path):
    _ray_available()
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    out = tmp_path / "out"
    base = [sys.executable, "-m", "text2room.cli", "batch", spec, "--out", str(out), "--quiet"]
    # a GPU request no node can meet would wait forever in Ray's queue
    p = subprocess.run(base + ["--gpus-per-scene", "1000"], env=env, capture_output=True, text=True, timeout=180)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert "each scene asks for 1000 GPUs but the Ray cluster" in p.stderr and "--gpus-per-scene 0" in p.stderr
    p = subprocess.run(base + ["--ray", "127.0.0.1:1"], env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "cannot reach the Ray cluster at 127.0.0.1:1" in p.stderr, p.stderr
    assert not out.exists()


def test_second_invocation_skips_every_finished_scene(spec, local_run):
    before = {n: (local_run / n / "mesh.ply").stat().st_mtime_ns for n in names()}
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "text2room.cli", "batch", spec, "--out", str(local_run), "--fast"],
                       capture_output=True, text=True, timeout=60)
    elapsed = time.perf_counter() - t0
    print(f"second invocation, 3 scenes skipped: {elapsed:.2f} s")
    assert p.returncode == 0, p.stderr
    rows = table(local_run)
    assert [rows[n]["status"] for n in names()] == ["skipped"] * 3
    assert all(rows[n]["frames"] > 0 and rows[n]["faces"] > 0 for n in names())  # from each run.json
    assert {n: (local_run / n / "mesh.ply").stat().st_mtime_ns for n in names()} == before
    assert "Ray is not installed" not in p.stderr  # nothing to run: Ray is not even looked for
    # the same batch without --fast is another spec: refused up front, nothing touched
    p = subprocess.run([sys.executable, "-m", "text2room.cli", "batch", spec, "--out", str(local_run)],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--overwrite" in p.stderr and "another prompt or settings" in p.stderr, p.stderr
    assert {n: (local_run / n / "mesh.ply").stat().st_mtime_ns for n in names()} == before


def test_a_failing_scene_does_not_stop_the_others(tmp_path, run_cli):
    spec = write_spec(tmp_path / "mixed.jsonl", [
        {"prompt": "a cathedral", "config": HUGE, "name": "huge"},  # passes the spec, fails when it runs
        {"prompt": "a bathroom with a bathtub", "config": SMALL, "name": "bath"},
    ])
    out = tmp_path / "out"
    code, stdout, err = run_cli(["batch", spec, "--out", str(out), "--ray", "local", "--fast", "--quiet"])
    assert code == SCENES_FAILED, err
    assert "Traceback" not in err
    rows = table(out)
    assert rows["huge"]["status"] == "failed" and rows["bath"]["status"] == "done"
    assert "GB" in rows["huge"]["error"] and "\n" not in rows["huge"]["error"]
    assert "1 done, 0 skipped, 1 failed" in stdout
    failed = [ln for ln in err.splitlines() if "failed" in ln]
    assert failed == [f"text2room: scene huge failed: {rows['huge']['error']}"]
    import csv

    with open(out / "batch.csv", newline="") as fh:
        csv_rows = {r["name"]: r for r in csv.DictReader(fh)}
    assert csv_rows["huge"]["status"] == "failed" and csv_rows["huge"]["error"] == rows["huge"]["error"]
    assert csv_rows["bath"]["status"] == "done" and int(csv_rows["bath"]["faces"]) > 0
    # run again: the finished scene is skipped, the failed one is tried (and fails) again
    code, stdout, err = run_cli(["batch", spec, "--out", str(out), "--ray", "local", "--fast", "--quiet"])
    assert code == SCENES_FAILED and "0 done, 1 skipped, 1 failed" in stdout


def test_a_bug_in_one_scene_is_its_row(tmp_path, run_cli, monkeypatch):
    from text2room.batch import scene

    def broken(*a, **k):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(scene, "generate", broken)
    spec = tmp_path / "s.txt"
    spec.write_text("a bedroom\n# a comment\n\na kitchen\n")
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", str(spec), "--out", str(out), "--ray", "local", "--quiet"])
    assert code == SCENES_FAILED and "Traceback" not in err
    rows = table(out)
    assert sorted(rows) == ["a-bedroom-0", "a-kitchen-0"]
    assert all(r["error"] == "internal error: RuntimeError: boom" for r in rows.values())


def test_without_ray_auto_runs_here_with_one_line(tmp_path, run_cli, caplog, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    spec = write_spec(tmp_path / "s.jsonl", [{"prompt": "a cathedral", "config": HUGE}])
    with caplog.at_level("INFO", logger="text2room"):
        code, _, err = run_cli(["batch", spec, "--out", str(tmp_path / "out"), "--quiet"])
    assert code == SCENES_FAILED
    notes = [r.getMessage() for r in caplog.records if "Ray is not installed" in r.getMessage()]
    assert len(notes) == 1 and "one after another" in notes[0]
    assert json.loads((tmp_path / "out" / "batch.json").read_text())["mode"] == "local"
    # an explicit cluster address without Ray is an error, before anything is written
    code, _, err = run_cli(["batch", spec, "--out", str(tmp_path / "out2"), "--ray", "10.0.0.1:6379"])
    assert_one_error(code, err, "needs Ray")
    assert not (tmp_path / "out2").exists()


def test_eval_puts_the_metrics_in_the_tables(local_run, tmp_path, run_cli, monkeypatch):
    from text2room import evaluate

    real, calls = evaluate.evaluate_run, []

    def light(run_dir, **kw):  # the real evaluation, with fewer samples and no CLIP download attempt
        calls.append(run_dir)
        return real(run_dir, n_views=kw.get("n_views", 2), n_points=5000, clip_model=None)

    monkeypatch.setattr(evaluate, "evaluate_run", light)
    out = tmp_path / "out"
    out.mkdir()
    shutil.copytree(local_run / "bedroom", out / "bedroom")  # finished, no metrics yet: only eval runs
    spec = write_spec(tmp_path / "s.jsonl", SCENES[:1])
    args = ["batch", spec, "--out", str(out), "--ray", "local", "--fast", "--eval", "--eval-views", "2", "--quiet"]
    code, _, err = run_cli(args)
    assert code == 0, err
    assert len(calls) == 1
    row = table(out)["bedroom"]
    assert row["status"] == "skipped"
    on_disk = json.loads((out / "bedroom" / "metrics.json").read_text())  # what eval wrote, flattened
    assert row["metrics"]["hole_ratio"] == on_disk["hole_ratio"]
    assert row["metrics"]["geometry.chamfer_l1"] == on_disk["geometry"]["chamfer_l1"] > 0
    header = (out / "batch.csv").read_text().splitlines()[0].split(",")
    assert "geometry.chamfer_l1" in header and "hole_ratio" in header
    code, _, err = run_cli(args)  # its metrics.json is read, not recomputed
    assert code == 0 and len(calls) == 1
    assert table(out)["bedroom"]["metrics"] == row["metrics"]


def test_overwrite_redoes_a_scene_of_another_spec(local_run, tmp_path, run_cli):
    out = tmp_path / "out"
    out.mkdir()
    shutil.copytree(local_run / "bedroom", out / "bedroom")
    spec = write_spec(tmp_path / "s.jsonl", [{**SCENES[0], "seed": 5}])
    code, _, err = run_cli(["batch", spec, "--out", str(out), "--ray", "local", "--fast", "--quiet"])
    assert_one_error(code, err, "holds a finished run of another prompt or settings: --overwrite redoes it")
    assert not (out / "batch.json").exists()
    code, _, err = run_cli(["batch", spec, "--out", str(out), "--ray", "local", "--fast", "--quiet", "--overwrite"])
    assert code == 0, err
    assert json.loads((out / "bedroom" / "run.json").read_text())["seed"] == 5
    assert table(out)["bedroom"]["status"] == "done"


def test_a_folder_that_is_not_a_run_is_never_touched(tmp_path, run_cli):
    out = tmp_path / "out"
    (out / "bedroom").mkdir(parents=True)
    (out / "bedroom" / "thesis.tex").write_text("precious")
    spec = write_spec(tmp_path / "s.jsonl", SCENES[:1])
    for extra in ([], ["--overwrite"]):
        code, _, err = run_cli(["batch", spec, "--out", str(out), "--ray", "local", "--quiet"] + extra)
        assert_one_error(code, err, "holds files that are not a text2room run")
    assert (out / "bedroom" / "thesis.tex").read_text() == "precious"
    assert sorted(p.name for p in out.iterdir()) == ["bedroom"]


# (lines of the spec, text the one error line must contain)
BAD_SPECS = [
    (['{"prompt": "a bedroom"}', '{"prompt": "a kitchen"}', '{"prompt": "a bathroom",'], "s.jsonl:3: not valid JSON"),
    (['{"prompt": "a bedroom"}', 'a kitchen'], "s.jsonl:2: not valid JSON"),
    (['{"prompt": "a bedroom", "seeds": 3}'], "s.jsonl:1: unknown field 'seeds' (fields: prompt, seed, trajectory"),
    (['{"prompt": "a bedroom", "seed": "7"}'], "s.jsonl:1: \"seed\" must be an integer in 0..4294967295, got \"7\""),
    (['{"prompt": "a bedroom", "seed": -1}'], "\"seed\" must be an integer"),
    (['{"prompt": "a bedroom", "seed": true}'], "\"seed\" must be an integer"),
    (['{"seed": 3}'], "s.jsonl:1: \"prompt\" is missing"),
    (['{"prompt": "   "}'], "\"prompt\" must be a non-empty string"),
    (['["a bedroom"]'], "a line must be a JSON object"),
    (['{"prompt": "a bedroom", "config": "missing.json"}'], "config file not found:"),
    (['{"prompt": "a bedroom", "config": 3}'], "\"config\" must be an object of settings or the path"),
    (['{"prompt": "a bedroom", "config": {"camera": {"width": 2}}}'], "s.jsonl:1: config: camera.width = 2, must be"),
    (['{"prompt": "a bedroom", "config": {"lighting": {}}}'], "unknown setting 'lighting'"),
    (['{"prompt": "a bedroom", "trajectory": "spaceship"}'], "trajectory file not found"),
    (['{"prompt": "a bedroom", "trajectory": 5}'], "\"trajectory\" must be a preset name"),
    (['{"prompt": "a bedroom", "backend": "magic"}'], "\"backend\" must be one of synthetic, diffusers"),
    (['{"prompt": "a bedroom", "name": "../up"}'], "\"name\" must be a folder name"),
    (['{"prompt": "a bedroom", "name": "batch.csv"}'], "\"name\" must be a folder name"),
    (['{"prompt": "a bedroom", "name": "x"}', '{"prompt": "a kitchen", "name": "x"}'],
     "s.jsonl:2: scene name 'x' is also line 1's"),
    (['{"prompt": "a bedroom"}', '{"prompt": "a bedroom"}'], "scene name 'a-bedroom-0' is also line 1's"),
    (['{"prompt": "a bedroom", "name": "Room"}', '', '{"prompt": "a kitchen", "name": "room"}'],
     "s.jsonl:3: scene name 'room' is also line 1's"),
    (["# only a comment", ""], "has no scenes"),
    (['{"seed": 1}', '{"prompt": "ok"}', '{"prompt": 3}', '{"prompt": "a", "bad": 1}'],
     "s.jsonl:1: \"prompt\" is missing (and 2 more bad lines)"),
]


@pytest.mark.parametrize("lines,needle", BAD_SPECS, ids=[n.split(": ", 1)[-1][:40] for _, n in BAD_SPECS])
def test_bad_spec_exits_2_naming_the_line_and_writes_nothing(lines, needle, tmp_path, run_cli):
    spec = tmp_path / "s.jsonl"
    spec.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", str(spec), "--out", str(out), "--ray", "local"])
    assert_one_error(code, err, needle)
    assert not out.exists()


@pytest.mark.parametrize("args,needle", [
    (["--max-retries", "-1"], "--max-retries must be an integer in 0..100"),
    (["--cpus-per-scene", "0"], "--cpus-per-scene must be more than 0"),
    (["--gpus-per-scene", "-1"], "--gpus-per-scene must be 0 or more"),
    (["--eval-views", "0"], "--eval-views must be at least 1"),
    (["--config", "nope.json"], "config file not found"),
])
def test_bad_option_exits_2_and_writes_nothing(args, needle, tmp_path, run_cli):
    spec = write_spec(tmp_path / "s.jsonl", SCENES[:1])
    out = tmp_path / "out"
    code, _, err = run_cli(["batch", spec, "--out", str(out)] + args)
    assert_one_error(code, err, needle)
    assert not out.exists()


def test_missing_spec_and_spec_paths(tmp_path, run_cli):
    code, _, err = run_cli(["batch", str(tmp_path / "nope.txt"), "--out", str(tmp_path / "out")])
    assert_one_error(code, err, "spec file not found")
    # a line's config and trajectory files are relative to the spec file, not to the current folder
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "small.json").write_text(json.dumps(SMALL))
    (tmp_path / "sub" / "traj.json").write_text(json.dumps([{"fn_name": "rot_left", "n_images": 2}]))
    spec = tmp_path / "sub" / "rooms.jsonl"
    spec.write_text(json.dumps({"prompt": "a hall", "config": "small.json", "trajectory": "traj.json"}) + "\n")
    (scene,) = read_spec(spec)
    assert scene.name == "a-hall-0" and scene.config.camera.width == 64
    assert [t["fn_name"] for t in scene.config.trajectory.trajectory] == ["rot_left"]


def test_text_spec_and_default_names(tmp_path):
    spec = tmp_path / "prompts.txt"
    spec.write_text("# rooms\n\nA Bedroom, with a BED!\n  {not json in a .txt}  \n")
    a, b = read_spec(spec, fast=True)
    assert (a.line, a.prompt, a.name) == (3, "A Bedroom, with a BED!", "a-bedroom-with-a-bed-0")
    assert (b.line, b.prompt, b.name) == (4, "{not json in a .txt}", "not-json-in-a-txt-0")
    assert a.config.camera.width == 128  # --fast
    assert default_name("日本の部屋", 3).startswith("room-") and default_name("日本の部屋", 3).endswith("-3")
    assert len(default_name("a " * 100, 0)) <= 42


def test_a_scene_backend_comes_from_the_line_the_flag_or_the_config(tmp_path):
    """defaults < --config (or a line's config) < --backend < a line's "backend": the config's backend is not
    overridden by a default of the batch command (reading the spec loads no model)."""
    from text2room.config import default_config, update

    spec = tmp_path / "rooms.jsonl"
    spec.write_text("\n".join(json.dumps(x) for x in (
        {"prompt": "a hall"}, {"prompt": "a den", "backend": "synthetic"},
        {"prompt": "a loft", "config": {"backend": "synthetic"}})) + "\n")
    real = update(default_config(), {"backend": "diffusers"})
    assert [s.backend for s in read_spec(spec)] == ["synthetic", "synthetic", "synthetic"]
    assert [s.backend for s in read_spec(spec, config=real)] == ["diffusers", "synthetic", "synthetic"]
    assert [s.backend for s in read_spec(spec, config=real, backend="synthetic")] == ["synthetic"] * 3
    assert [s.backend for s in read_spec(spec, backend="diffusers")] == ["diffusers", "synthetic", "diffusers"]
    assert all(s.config.backend == s.backend for s in read_spec(spec, config=real))
