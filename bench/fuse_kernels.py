"""The fusion step's two per-pixel functions, old against new, on real frames: ``fusion.fuse_frame`` and
``consensus.observation_weights`` (median ms per call), each in its own process on the same inputs.

1. ``capture``: run the synthetic bedroom (``--fast`` trajectories, at ``--resolution``, default 512²) in this
   process and pickle the inputs of ``fuse_frame`` and of both ``observation_weights`` calls (the pipeline's
   and the one inside ``refine_from_frame``) of ``--frames`` frames, one every ``--every`` from the second on,
   then stop.
2. ``time``: load them and time both functions of the ``text2room`` on ``sys.path`` (``--repeat`` calls per
   input, median over all); print the medians and a hash of every output (equal hashes: byte-identical).
3. ``step``: the pipeline itself, stage 1 of the first ``--step-frames`` frames of that run; prints the median
   of the step's "fuse" timing (``# 6. fuse``: both weight maps, the consensus update, fuse_frame, the append)
   and a hash of the fused mesh.
4. default: capture, then ``time`` and ``step`` with ``--baseline-src`` (e.g. ``/work/main/src``) and with this
   checkout's ``src``, one after the other, and print both and whether the outputs agree.

    python bench/fuse_kernels.py --baseline-src /path/to/baseline/src
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


class _Enough(Exception):
    pass


def capture(path: str, resolution: int, frames: int, every: int) -> None:
    import numpy as np

    import text2room
    from text2room.config import fast_config, update
    from text2room.mesh import Mesh
    from text2room.method.fusion import consensus
    from text2room.method.render import Render
    from text2room.run import pipeline

    fuse_in, weights_in = [], []
    seen = {"frames": 0}

    def copy_render(r):
        return Render(*(np.array(getattr(r, k)) for k in ("rgb", "depth", "mask", "face_ids", "nearest_vertex")))

    def wrap_method(name):
        fuse = original_method(name)

        def recording(mesh, render, view, image, depth, mask, config, **kw):
            seen["frames"] += 1
            take = seen["frames"] > 1 and (seen["frames"] - 2) % every == 0  # the first frame's mesh is empty
            if take:
                kw = {k: (np.array(v) if isinstance(v, np.ndarray) else v) for k, v in kw.items()}
                m = Mesh.trusted(mesh.vertices.copy(), mesh.colors.copy(), mesh.faces.copy())
                fuse_in.append((m, copy_render(render), view, np.array(image), np.array(depth), np.array(mask),
                                config, kw))
            result = fuse(mesh, render, view, image, depth, mask, config, **kw)
            if len(fuse_in) >= frames and take:
                raise _Enough
            return result
        return recording

    def wrap_weights(fn):
        def recording(depth, view, edge_radius=0.02):
            if seen["frames"] >= 1 and (seen["frames"] - 1) % every == 0:  # (before the frame's fuse_frame)
                weights_in.append((np.array(depth), view, edge_radius))
            return fn(depth, view, edge_radius)
        return recording

    original_method = pipeline.fusion_method
    pipeline.fusion_method = wrap_method
    pipeline.observation_weights = wrap_weights(pipeline.observation_weights)
    consensus.observation_weights = wrap_weights(consensus.observation_weights)
    cfg = update(fast_config(), {"camera": {"width": resolution, "height": resolution}})  # --fast, then the size
    try:
        text2room.generate("a bedroom with a bed and a wardrobe", None, config=cfg, progress=False)
    except _Enough:
        pass
    with open(path, "wb") as f:
        pickle.dump({"fuse": fuse_in, "weights": weights_in}, f, protocol=pickle.HIGHEST_PROTOCOL)
    print(f"captured {len(fuse_in)} fuse_frame and {len(weights_in)} observation_weights inputs at "
          f"{resolution}² -> {path}")


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        if a is None:
            h.update(b"None")
            continue
        h.update(str((a.dtype, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def time_calls(path: str, repeat: int) -> None:
    import numpy as np

    from text2room.method.fusion.consensus import observation_weights
    from text2room.method.fusion.mesh import fuse_frame

    with open(path, "rb") as f:
        data = pickle.load(f)
    out = {"fuse_frame": [], "observation_weights": [], "digests": []}
    for args in data["fuse"][:1]:  # warm-up (compilation, caches)
        m, r, v, im, d, mask, cfg, kw = args
        fuse_frame(m, r, v, im, d, mask, config=cfg, **kw)
    for d, v, e in data["weights"][:1]:
        observation_weights(d, v, e)
    for m, r, v, im, d, mask, cfg, kw in data["fuse"]:
        for _ in range(repeat):
            t0 = time.perf_counter()
            res = fuse_frame(m, r, v, im, d, mask, config=cfg, **kw)
            out["fuse_frame"].append(time.perf_counter() - t0)
        out["digests"].append(_digest(res.new_vertex_pixels, res.new_vertices, res.new_colors, res.new_faces,
                                      res.replaced, np.array([res.n_new_faces, res.n_new_vertices,
                                                              res.n_removed_faces, res.n_filtered_faces])))
    for d, v, e in data["weights"]:
        for _ in range(repeat):
            t0 = time.perf_counter()
            w = observation_weights(d, v, e)
            out["observation_weights"].append(time.perf_counter() - t0)
        out["digests"].append(_digest(w))
    print("RESULT " + json.dumps({"fuse_frame_ms": 1000 * float(np.median(out["fuse_frame"])),
                                  "observation_weights_ms": 1000 * float(np.median(out["observation_weights"])),
                                  "calls": [len(data["fuse"]), len(data["weights"])], "digests": out["digests"]}))


def step_timing(resolution: int, frames: int) -> None:
    import numpy as np

    from text2room.api import make_backend, resolve_run
    from text2room.config import fast_config, update
    from text2room.run.pipeline import Text2RoomPipeline

    cfg = update(fast_config(), {"camera": {"width": resolution, "height": resolution}})
    prompt, cfg, all_frames = resolve_run("a bedroom with a bed and a wardrobe", cfg)
    be = make_backend(cfg.backend, prompt, cfg, np.linalg.inv(all_frames[0].world_to_camera)[:3, 3])
    pipe = Text2RoomPipeline(cfg, be.inpainter, be.depth_estimator, progress=False)  # type: ignore[arg-type]
    pipe.run_generation(all_frames[:frames])
    fuse = pipe.state.timings["fuse"]
    m = pipe.state.mesh
    print("RESULT " + json.dumps({"fuse_ms": 1000 * float(np.median(fuse)), "frames": len(fuse),
                                  "digest": _digest(m.vertices, m.colors, m.faces, pipe.state.weights)}))


def run_in(src: str, path: str, repeat: int, baseline: bool = False, mode: str = "time",
           extra: tuple = ()) -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    if baseline:  # write nothing into the baseline's tree
        env.update(PYTHONDONTWRITEBYTECODE="1", NUMBA_CACHE_DIR=str(Path(path).with_suffix(".numba")))
    proc = subprocess.run([sys.executable, __file__, mode, "--inputs", path, "--repeat", str(repeat), *extra],
                          env=env, capture_output=True, text=True)
    if proc.returncode:
        sys.exit(f"bench/fuse_kernels.py: timing with {src} failed:\n{proc.stderr[-3000:]}")
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mode", nargs="?", default="both", choices=["both", "capture", "time", "step"])
    ap.add_argument("--inputs", default="/tmp/text2room_fuse_inputs.pkl")
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--frames", type=int, default=6, help="frames to capture")
    ap.add_argument("--every", type=int, default=5, help="capture every so many frames")
    ap.add_argument("--repeat", type=int, default=3, help="calls per captured input")
    ap.add_argument("--step-frames", type=int, default=12, help="frames of the pipeline run of 'step' (0: none)")
    ap.add_argument("--baseline-src", default=None, help="the baseline's src folder (old code)")
    ap.add_argument("--recapture", action="store_true", help="capture even if --inputs exists")
    args = ap.parse_args()
    if args.mode == "capture":
        return capture(args.inputs, args.resolution, args.frames, args.every)
    if args.mode == "time":
        return time_calls(args.inputs, args.repeat)
    if args.mode == "step":
        return step_timing(args.resolution, args.step_frames)
    if args.recapture or not Path(args.inputs).exists():
        subprocess.run([sys.executable, __file__, "capture", "--inputs", args.inputs, "--resolution",
                        str(args.resolution), "--frames", str(args.frames), "--every", str(args.every)], check=True,
                       env=dict(os.environ, PYTHONPATH=str(HERE / "src")))
    rows = []
    step_args = ("--resolution", str(args.resolution), "--step-frames", str(args.step_frames))
    for name, src, baseline in (("baseline", args.baseline_src, True), ("this checkout", str(HERE / "src"), False)):
        if src is None:
            continue
        r = run_in(src, args.inputs, args.repeat, baseline)
        if args.step_frames:
            r.update(run_in(src, args.inputs, args.repeat, baseline, "step", step_args))
        rows.append((name, r))
    print("\n| code | fuse_frame (median ms/call) | observation_weights (median ms/call) | pipeline step 'fuse' "
          "(median ms/frame) |\n|---|---|---|---|")
    for name, r in rows:
        step = f"{r['fuse_ms']:.1f}" if "fuse_ms" in r else "-"
        print(f"| {name} | {r['fuse_frame_ms']:.1f} | {r['observation_weights_ms']:.1f} | {step} |")
    print(f"calls: {rows[-1][1]['calls'][0]} fuse_frame, {rows[-1][1]['calls'][1]} observation_weights inputs, "
          f"{args.repeat} times each; the pipeline: {rows[-1][1].get('frames', 0)} frames at {args.resolution}²")
    if len(rows) == 2:
        same = rows[0][1]["digests"] == rows[1][1]["digests"]
        print("outputs of the calls byte-identical to the baseline's:", "yes" if same else "NO")
        if args.step_frames:
            print("fused mesh byte-identical to the baseline's:", "yes" if rows[0][1]["digest"] == rows[1][1]["digest"]
                  else "NO")


if __name__ == "__main__":
    main()
