"""Reliability bench (issue 27): bad inputs and faults of five families, each re-run, one line per case.

    PYTHONPATH=src python bench/reliability.py [--keep DIR]

1. the output folder is the user's (``--overwrite``, ``--out`` inside a run, subcommands over a run's outputs);
2. the checkpoint (edited fields, missing frames, a second process on the same folder);
3. checks before work (trajectory values and sizes, non-regular files, ports, unused inputs);
4. an empty or degenerate mesh;
5. the Python API's own arguments.

A case prints ``ok`` when text2room behaves as the issue asks (one line, the right exit code, nothing of the
user's touched), else ``FAIL`` and what happened. Exit status: the number of failed cases (0: all hold).
Takes about two minutes on 2 cores (two tiny runs are made first: a finished one and an interrupted one).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PROMPT = "a bedroom with a bed and a wardrobe"
TINY = {"trajectory": {"max_trajectories": 1, "n_images": 2}, "completion": {"enabled": False}}
SHORT = {"trajectory": {"max_trajectories": 3}, "completion": {"max_poses": 4}}
RESULTS: list[tuple[bool, str, str]] = []


def cli(*args) -> tuple[int, str]:
    """``text2room ARGS`` in this process: (exit code, stderr)."""
    from text2room.cli import main

    err = io.StringIO()
    handler = logging.StreamHandler(err)
    log = logging.getLogger("text2room")
    log.addHandler(handler)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main([str(a) for a in args])
    finally:
        log.removeHandler(handler)
    return code, err.getvalue()


def one_error(err: str) -> str | None:
    lines = [ln for ln in err.splitlines() if ln.startswith("text2room: error:")]
    return lines[0].removeprefix("text2room: error: ") if len(lines) == 1 and "Traceback" not in err else None


def case(family: int, name: str):
    def wrap(fn):
        t0 = time.perf_counter()
        try:
            ok, detail = fn()
        except Exception as err:  # noqa: BLE001 - a case that raises is a failed case, with its reason
            ok, detail = False, f"raised {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        RESULTS.append((ok, f"{family} {name}", detail))
        print(f"{'ok  ' if ok else 'FAIL'}  {family}  {name:<58} {detail[:110]}  ({time.perf_counter() - t0:.1f} s)",
              flush=True)
        return fn
    return wrap


def refused(code: int, err: str, needle: str, expected: int = 2) -> tuple[bool, str]:
    line = one_error(err)
    return (code == expected and line is not None and needle in line), f"exit {code}: {line or err.strip()[-160:]}"


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def edit_checkpoint(path: Path, state: dict | None = None, **arrays) -> None:
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(data["state"].tobytes().decode())
    meta.update(state or {})
    data["state"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    for k, fn in arrays.items():
        data[k] = fn(data[k])
    with open(path, "wb") as fh:
        np.savez(fh, **data)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", default=None, help="work in this folder and keep it (default: a temporary one)")
    args = parser.parse_args()
    root = Path(args.keep or tempfile.mkdtemp(prefix="t2r-reliability-"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        run_cases(root)
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    failed = sum(not ok for ok, _, _ in RESULTS)
    print(f"{len(RESULTS) - failed} of {len(RESULTS)} cases hold" + (f"; failed: {failed}" if failed else ""))
    return failed


def run_cases(root: Path) -> None:  # noqa: C901 - one flat list of cases reads best
    import text2room
    from text2room.api import BACKENDS, resolve_run
    from text2room.config import default_config, update
    from text2room.errors import PortContractError, Text2RoomError
    from text2room.run import pipeline
    from text2room.run.backends import synthetic_backend
    from text2room.run.folder import CHECKPOINT, STAGING

    tiny, short = root / "tiny.json", root / "short.json"
    tiny.write_text(json.dumps(TINY))
    short.write_text(json.dumps(SHORT))
    gen = ("generate", PROMPT, "--fast", "--quiet", "--config")
    finished = root / "finished"
    assert cli(*gen, tiny, "--out", finished)[0] == 0
    interrupted = root / "interrupted"
    real_step, calls = pipeline.Text2RoomPipeline.step, {"n": 0}

    def dying_step(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 7:
            raise KeyboardInterrupt
        return real_step(self, *a, **k)

    pipeline.Text2RoomPipeline.step = dying_step
    try:
        assert cli(*gen, short, "--out", interrupted)[0] == 130
    finally:
        pipeline.Text2RoomPipeline.step = real_step
    n = iter(range(10**6))

    def fresh(src: Path | None = None) -> Path:
        dst = root / f"case{next(n)}"
        shutil.copytree(src, dst, symlinks=True) if src is not None else dst.mkdir()
        return dst

    # ------------------------------------------------------------------------------------------------ 1
    @case(1, "--overwrite: another tool's run.json beside thesis.tex")
    def _():
        out = fresh()
        (out / "run.json").write_text('{"tool": "something else"}')
        (out / "thesis.tex").write_text("precious")
        code, err = cli(*gen, tiny, "--out", out, "--overwrite")
        ok, detail = refused(code, err, "clears only a text2room output folder")
        return ok and (out / "thesis.tex").read_text() == "precious", detail

    @case(1, "--overwrite: our run.json copied, no mesh of that run")
    def _():
        out = fresh()
        shutil.copy(finished / "run.json", out / "run.json")
        (out / "thesis.tex").write_text("precious")
        code, err = cli(*gen, tiny, "--out", out, "--overwrite")
        ok, detail = refused(code, err, "clears only a text2room output folder")
        return ok and (out / "thesis.tex").exists(), detail

    @case(1, "--overwrite: our run beside thesis.tex and frames/notes.txt")
    def _():
        out = fresh(finished)
        (out / "thesis.tex").write_text("precious")
        (out / "frames" / "notes.txt").write_text("mine")
        code, err = cli(*gen, tiny, "--out", out, "--overwrite")
        kept = (out / "thesis.tex").exists() and (out / "frames" / "notes.txt").exists()
        same = (out / "mesh.ply").read_bytes() == (finished / "mesh.ply").read_bytes()
        return code == 0 and kept and same, f"exit {code}, user's files kept: {kept}, same mesh: {same}"

    @case(1, "--overwrite: a symlink named mesh.glb to the user's file")
    def _():
        out = fresh(finished)
        precious = root / "precious.glb"
        precious.write_bytes(b"user's own glb")
        (out / "mesh.glb").unlink()
        (out / "mesh.glb").symlink_to(precious)
        code, err = cli(*gen, tiny, "--out", out, "--overwrite")
        return code == 0 and precious.read_bytes() == b"user's own glb", f"exit {code}, target kept"

    for inside in ("sub", "frames/sub", f"{STAGING}/x"):
        @case(1, f"--out RUN/{inside}")
        def _(inside=inside):
            run = fresh(finished)
            (run / STAGING).mkdir(exist_ok=True) if inside.startswith(STAGING) else None
            before = snapshot(run)
            code, err = cli(*gen, tiny, "--out", run / inside)
            ok, detail = refused(code, err, "is inside the text2room run")
            return ok and snapshot(run) == before, detail

    for sub in (("export", "{r}", "--format", "ply", "--faces", "100", "--out", "{r}/mesh.ply"),
                ("export", "{r}", "--format", "ply", "--out", "{r}/mesh_stage2.ply"),
                ("export", "{r}", "--format", "ply", "--out", "{r}/ground_truth.ply"),
                ("export", "{r}", "--format", "glb", "--out", "{r}/mesh.glb"),
                ("export", "{r}", "--format", "ply", "--out", "{r}/frames/0000_rgb.ply"),
                ("preview", "--out", "{r}/trajectory.png"),
                ("video", "{r}", "--out", "{r}/mesh.ply")):
        @case(1, " ".join(sub).replace("{r}", "RUN")[:58])
        def _(sub=sub):
            run = fresh(finished)
            before = snapshot(run)
            code, err = cli(*(a.format(r=run) for a in sub))
            line = one_error(err)
            return code == 2 and line is not None and snapshot(run) == before, f"exit {code}: {line}"

    @case(1, "export twice to its default file")
    def _():
        run = fresh(finished)
        codes = [cli("export", run, "--format", "ply", "--faces", "100")[0] for _ in range(2)]
        return codes == [0, 0], f"exits {codes}"

    # ------------------------------------------------------------------------------------------------ 2
    resume = (*gen, short, "--resume", "--out")
    edits = {"next_frame 1e6": dict(state={"next_frame": 1_000_000}), "next_frame -3": dict(state={"next_frame": -3}),
             "next_frame 2.5": dict(state={"next_frame": 2.5}), "next_frame 'x'": dict(state={"next_frame": "x"}),
             "weights at half length": dict(weights=lambda w: w[: len(w) // 2]),
             "weights NaN": dict(weights=lambda w: w * np.nan),
             "weights negative": dict(weights=lambda w: w - 1.0),
             "a vertex NaN": dict(vertices=lambda v: np.where(np.arange(len(v))[:, None] == 0, np.nan, v)),
             "colours 0..255": dict(colors=lambda c: c * 255),
             "a face index out of range": dict(faces=lambda f: np.where(f == f.max(), 10**8, f)),
             "records renumbered": dict(state={"records": []}) | {},
             "discarded frame 999": dict(state={"stats": {"discarded_frames": [999]}}),
             "timings not numbers": dict(state={"timings": {"fuse": ["a"]}})}
    for what, edit in edits.items():
        @case(2, f"checkpoint: {what}")
        def _(edit=edit, what=what):
            out = fresh(interrupted)
            if what == "records renumbered":
                with np.load(out / STAGING / CHECKPOINT) as z:
                    meta = json.loads(z["state"].tobytes())
                recs = meta["records"]
                recs[0]["index"], recs[1]["index"] = recs[1]["index"], recs[0]["index"]
                edit = dict(state={"records": recs})
            edit_checkpoint(out / STAGING / CHECKPOINT, **edit)
            code, err = cli(*resume, out)
            return refused(code, err, "is damaged")

    @case(2, "checkpoint: a frame deleted from staging")
    def _():
        out = fresh(interrupted)
        (out / STAGING / "frames" / "0002_rgb.png").unlink()
        return refused(*cli(*resume, out), "0002_rgb.png is missing")

    @case(2, "a second process on the same folder (--resume, --overwrite)")
    def _():
        out = fresh(interrupted)
        code = "import fcntl,os,sys,time;fd=os.open(sys.argv[1],os.O_RDWR|os.O_CREAT);fcntl.flock(fd,fcntl.LOCK_EX);" \
               "print('locked',flush=True);time.sleep(60)"
        holder = subprocess.Popen([sys.executable, "-c", code, str(out / STAGING / ".lock")], stdout=subprocess.PIPE,
                                  text=True)
        try:
            assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
            before = snapshot(out)
            outcomes = [refused(*cli(*gen, short, flag, "--out", out), "another text2room process")
                        for flag in ("--resume", "--overwrite")]
            untouched = snapshot(out) == before
        finally:
            holder.kill()
            holder.wait()
        after = cli(*resume, out)[0]
        ok = all(o[0] for o in outcomes) and untouched and after == 0
        return ok, f"{outcomes[0][1]}; after the holder died: exit {after}"

    # ------------------------------------------------------------------------------------------------ 3
    def traj_file(entries, name="t.json") -> Path:
        p = fresh() / name
        p.write_text(json.dumps(entries))
        return p

    for fast in ((), ("--fast",)):
        @case(3, f"trajectory entry n_images 10**12 {' '.join(fast)}")
        def _(fast=fast):
            t = traj_file([{"fn_name": "rot_left", "n_images": 10**12}])
            return refused(*cli("generate", PROMPT, "--trajectory", t, "--out", t.parent / "o", *fast), "n_images")

    for what, entry, needle in (("surface_normal_threshold 5", {"fn_name": "forward", "surface_normal_threshold": 5},
                                 "-1..1"),
                                ("fn_args distance 1e300", {"fn_name": "forward", "fn_args": {"distance": 1e300}},
                                 "fn_args.distance"),
                                ("adaptive delta 1e9", {"fn_name": "sphere_rot",
                                                        "adaptive": [{"arg": "radius", "delta": 1e9}]}, "delta")):
        @case(3, f"trajectory entry {what}")
        def _(entry=entry, needle=needle):
            t = traj_file([entry])
            return refused(*cli("generate", PROMPT, "--trajectory", t, "--out", t.parent / "o"), needle)

    @case(3, "trajectory of 781k entries (50 MB)")
    def _():
        t = traj_file([{"fn_name": "forward", "fn_args": {"yaw": 0}}] * 781_000)
        t0 = time.perf_counter()
        ok, detail = refused(*cli("generate", PROMPT, "--trajectory", t, "--out", t.parent / "o"), "MB")
        return ok and time.perf_counter() - t0 < 5, detail

    @case(3, "trajectory of 5000 entries (small file)")
    def _():
        t = traj_file([{"fn_name": "forward"}] * 5000)
        return refused(*cli("generate", PROMPT, "--trajectory", t, "--out", t.parent / "o"), "at most 1000 entries")

    for flag in ("--config", "--trajectory"):
        @case(3, f"{flag} /dev/null, {flag} a FIFO")
        def _(flag=flag):
            fifo = fresh() / "fifo.json"
            os.mkfifo(fifo)
            a = refused(*cli("generate", PROMPT, flag, "/dev/null", "--out", fifo.parent / "o"), "not a regular file")
            b = refused(*cli("generate", PROMPT, flag, fifo, "--out", fifo.parent / "o"), "not a regular file")
            return a[0] and b[0] and not (fifo.parent / "o").exists(), b[1]

    cfg = update(default_config(), TINY)

    class Depth:
        def __init__(self, value=2.0, dtype=np.float32):
            self.value, self.dtype = value, dtype

        def predict(self, image, view, known_depth):
            return np.full(image.shape[:2], self.value, self.dtype)

    class Floats:
        def __init__(self, scale):
            self.scale = scale

        def inpaint(self, image, mask, prompt, negative_prompt, view):
            return np.full(image.shape, 0.5 * self.scale, np.float32)

    def api_refuses(error, needle, out=None, **kwargs) -> tuple[bool, str]:
        try:
            text2room.generate(PROMPT, out, config=cfg, fast=True, progress=False, **kwargs)
        except error as err:
            ok = needle in str(err) and "\n" not in str(err) and (out is None or not out.exists())
            return ok, f"{type(err).__name__}: {err}" + ("" if out is None or not out.exists() else "; --out written")
        return False, "no error"

    @case(3, "an inpainter without inpaint(): --out untouched")
    def _():
        return api_refuses(PortContractError, "no inpaint()", fresh() / "o", inpainter=object(),
                           depth_estimator=Depth())

    @case(3, "a depth estimator without predict(): --out untouched")
    def _():
        return api_refuses(PortContractError, "no predict()", fresh() / "o", inpainter=Floats(1.0),
                           depth_estimator=object())

    @case(3, "a backend that fails to load (start image missing): --out untouched")
    def _():
        from text2room.models import StartImageError

        def failing(prompt, config, first_camera_center=None):
            raise StartImageError("cannot read start image 'missing.png': no such file")

        BACKENDS["failing"] = failing
        try:
            return api_refuses(StartImageError, "missing.png", fresh() / "o", backend="failing")
        finally:
            del BACKENDS["failing"]

    @case(3, "--start-image (corrupt) and --steps with the synthetic backend")
    def _():
        d = fresh()
        (d / "corrupt.png").write_bytes(b"not a png")
        (d / "file").write_text("x")
        code, err = cli("generate", PROMPT, "--start-image", d / "corrupt.png", "--steps", "20", "--out", d / "file")
        warn = [ln for ln in err.splitlines() if "warning" in ln]
        return len(warn) == 1 and "--start-image" in warn[0], warn[0] if warn else "no warning"

    @case(3, "an inpainter returning floats in 0..255")
    def _():
        return api_refuses(PortContractError, "float pixels from", inpainter=Floats(255.0), depth_estimator=Depth())

    @case(3, "an inpainter returning floats a little over 1 (clipped)")
    def _():
        res = text2room.generate(PROMPT, None, config=cfg, fast=True, progress=False, inpainter=Floats(2.1),
                                 depth_estimator=Depth())
        return float(res.mesh.colors.max()) <= 1.0, f"colours up to {float(res.mesh.colors.max()):.3f}"

    # ------------------------------------------------------------------------------------------------ 4
    small = update(default_config(), {"trajectory": {"max_trajectories": 2}, "completion": {"max_poses": 4}})
    prompt, resolved, frames = resolve_run("a bedroom", small, fast=True)
    be = synthetic_backend(prompt, resolved, np.linalg.inv(frames[0].world_to_camera)[:3, 3])

    class Scaled:
        def __init__(self, scale, dtype=None):
            self.scale, self.dtype = scale, dtype

        def predict(self, image, view, known_depth):
            d = be.depth_estimator.predict(image, view, known_depth) * self.scale
            return d.astype(self.dtype) if self.dtype is not None else d

    for what, depth in (("depth 1e-30 everywhere", Depth(1e-30)), ("depth x 1e-30", Scaled(1e-30)),
                        ("depth in uint16 millimetres", Scaled(1000.0, np.uint16))):
        @case(4, what)
        def _(depth=depth):
            out = fresh() / "o"
            try:
                text2room.generate("a bedroom", out, config=small, fast=True, progress=False,
                                   inpainter=be.inpainter, depth_estimator=depth)
            except Text2RoomError as err:
                ok = "empty" in str(err) and "depth" in str(err) and err.exit_code == 2 and not out.exists()
                return ok, f"exit {err.exit_code}: {err}"
            return False, "no error"

    @case(4, "--resolution 16 (the documented minimum)")
    def _():
        out = fresh() / "o"
        code, err = cli("generate", "a bedroom", "--fast", "--quiet", "--no-frames", "--resolution", "16",
                        "--out", out)
        if code == 0:
            faces = json.loads((out / "run.json").read_text())["faces"]
            return True, f"exit 0, faces {faces}"
        return refused(code, err, "too small")

    # ------------------------------------------------------------------------------------------------ 5
    from text2room.errors import ArgumentError

    for kwargs in ({"trajectory": {}}, {"trajectory": 5}, {"config": {"seed": 1}}, {"seed": "1"}, {"seed": 1.5},
                   {"backend": 3}, {"backend_options": ["steps"]}, {"fast": "yes"}, {"overwrite": 1},
                   {"progress": None}, {"out_dir": 5}, {"prompt": b"a room"}):
        @case(5, f"generate({', '.join(f'{k}={v!r}' for k, v in kwargs.items())})")
        def _(kwargs=kwargs):
            kwargs = {"prompt": PROMPT, "out_dir": None, **kwargs}
            try:
                text2room.generate(**kwargs)
            except ArgumentError as err:
                name = next(iter(k for k in kwargs if k not in ("prompt", "out_dir")), "prompt")
                name = "out_dir" if "out_dir" in str(err) else name
                return f"{name}=" in str(err), str(err)
            return False, "no ArgumentError"


if __name__ == "__main__":
    sys.exit(main())
