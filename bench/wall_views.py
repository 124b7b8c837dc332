"""Where a wall's offset comes from: each frame's own view of each true wall, against the mesh's.

One synthetic run (``--fast`` unless ``--full``) with the structure stage as ``--set`` says. For each fused frame
and each true plane of the room that the frame sees (pixels whose true point lies within 2 cm of the plane), in the
pipeline's world (the GT room scaled by the first frame's scale about the first camera), the median signed offset
(cm, + into the room) of
  * ``mesh``: the rendered mesh at the frame's observed pixels on the plane (what the scene already says);
  * ``fitted``: the frame's prediction on all its pixels on the plane, after its least-squares fit to the mesh (a
    scale and a shift in disparity);
  * ``new``: the frame's aligned depth on its new pixels on the plane (what it fuses);
  * ``raw*floor``: the raw prediction scaled about the camera by one number that puts its true-floor pixels on the
    *true* floor (what the floor could tell at best); ``raw aff``: the same with a scale and a shift in disparity;
    ``fit*floor``: the fitted prediction, then scaled so;
  * ``raw*obs``: the raw prediction scaled about the camera by the median ratio of the mesh's depth to it at the
    observed pixels (``structure.wall_gauge = 'observed'``);
  * ``contact``: the wall's foot (``structure.wall_gauge = 'contact'``,
    :func:`text2room.method.structure.contact_views` of the true plane): where the ray through the crease between
    the wall and the true floor (or the true flat ceiling) in the raw prediction meets that floor; ``n``, the
    frames that gave one, and their IQR.
Per plane it prints the medians over the frames of each, the spread (IQR) of ``fitted`` and ``raw*floor``, and
the fused mesh's mean offset and RMS at the end (``text2room eval``'s wall report, after the best scale about the
first camera: the per-frame columns are not scaled so, and share one error of scale). If a frame's own view sits
nearer 0 than ``mesh``, the frames hold the information that the mesh lost. Asserts nothing.

    python bench/wall_views.py --set structure.enabled=true
    python bench/wall_views.py --set structure.enabled=true --set structure.wall_views=false
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--prompt", default="a bedroom with a bed and a wardrobe")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--full", action="store_true", help="default settings instead of --fast")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    args = ap.parse_args()

    import structure as bench_structure

    import text2room
    from text2room.config import apply_overrides, default_config, update
    from text2room.evaluate import geometry_metrics, load_mesh, wall_straightness
    from text2room.method.structure.gravity import contact_views, oriented_points
    from text2room.run import pipeline as pipeline_module
    from text2room.run import run as run_module

    bench_structure.register_oracle()
    rows: dict[str, list[tuple[float, ...]]] = {}
    contact: dict[str, list[float]] = {}
    last = {}
    align = pipeline_module.align_depth

    def align_depth(predicted, rendered, new_region, c):
        out = align(predicted, rendered, new_region, c)
        last.update(predicted=np.asarray(predicted, np.float64), rendered=np.asarray(rendered, np.float64),
                    scale=out.scale, shift=out.shift, fitted=out.fitted)
        return out

    pipeline_module.align_depth = align_depth
    make_pipeline = run_module.Run.pipeline

    def pipeline(self, be):
        pipe = make_pipeline(self, be)
        de = be.depth_estimator

        def measure(record, image, mask, depth):
            if record.index == 0 or not last.get("fitted"):
                return
            planes = bench_structure._oracle_planes(np.zeros((0, 3)), np.zeros((0, 3)), pipe.config.structure)
            true = de.gt.render(de.frame.gt_view(record.view), *depth.shape).depth.astype(np.float64) * de.frame.scale
            X_true = oriented_points(true, record.view)[0]
            disp = last["scale"] / np.maximum(last["predicted"], 1e-6) + last["shift"]
            X_frame = oriented_points(1.0 / np.maximum(disp, 1e-3), record.view)[0]
            X_mesh = oriented_points(last["rendered"], record.view)[0]
            X_new = oriented_points(depth.astype(np.float64), record.view)[0]
            observed = (last["rendered"] > 0) & ~mask
            # the prediction scaled so that its floor pixels land on the true floor: one scale (a median ratio of
            # the ray's depth to the floor) and an affine fit in disparity
            floor = next(p for p in planes if p.name == "floor")
            pred = last["predicted"]
            on_floor = (true > 0) & (np.abs(X_true @ floor.normal - floor.offset) < 0.02)
            X_pred = oriented_points(pred, record.view)[0]
            C = record.view.camera_to_world[:3, 3]
            h_pred = (X_pred - C) @ floor.normal
            h_true = floor.offset - C @ floor.normal
            X_floor = X_aff = X_ff = None
            if on_floor.sum() >= 200:
                s1 = np.median(h_true / h_pred[on_floor])
                X_floor = oriented_points(pred * s1, record.view)[0]
                t = pred * (h_true / np.where(np.abs(h_pred) > 1e-6, h_pred, 1e-6))  # each floor pixel's true depth
                A = np.stack([1 / pred[on_floor], np.ones(on_floor.sum())], 1)
                (ga, gb), *_ = np.linalg.lstsq(A, 1 / t[on_floor], rcond=None)
                X_aff = oriented_points(1 / np.maximum(ga / pred + gb, 1e-3), record.view)[0]
                h_fit = (X_frame - C) @ floor.normal
                X_ff = C + np.median(h_true / h_fit[on_floor]) * (X_frame - C)
            z_mesh, seen = last["rendered"], observed & (last["rendered"] > 0) & (pred > 0)
            X_obs = oriented_points(pred * np.median(z_mesh[seen] / pred[seen]), record.view)[0] \
                if seen.sum() >= 100 else None
            # the wall's foot where the crease with the true floor (a flat ceiling) meets it (wall_gauge 'contact')
            ceiling = [q for q in planes if q.name.startswith("ceiling") and abs(q.normal[1]) > 0.999]
            heights = {"floor_y": floor.offset, "ceiling_y": -ceiling[0].offset if len(ceiling) == 1 else None}
            aligned_points = oriented_points(depth.astype(np.float64), record.view)
            for p in planes:
                on = (true > 0) & (np.abs(X_true @ p.normal - p.offset) < 0.02)
                if on.sum() < 200:
                    continue
                foot = contact_views(pred, aligned_points, record.view, [p], contact_cfg, **heights)
                contact.setdefault(p.name, []).append(foot[0][4] - p.offset if foot else np.nan)
                vals = []
                for X, sel in ((X_mesh, on & observed), (X_frame, on), (X_new, on & mask), (X_floor, on),
                               (X_aff, on), (X_ff, on), (X_obs, on)):
                    ok = X is not None and sel.sum() >= 100
                    vals.append(float(np.median(X[sel] @ p.normal - p.offset)) if ok else np.nan)
                rows.setdefault(p.name, []).append(tuple(vals))

        pipe.on_frame.append(measure)
        return pipe

    run_module.Run.pipeline = pipeline
    from text2room.config import StructureConfig

    contact_cfg = StructureConfig(enabled=True, wall_views=True, wall_gauge="contact")
    settings = {"output": {"save_frames": False, "transforms_views": 1}, "backend": "synthetic_oracle"}
    cfg = apply_overrides(update(default_config(), settings), args.set)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        text2room.generate(args.prompt, out, config=cfg, seed=args.seed, fast=not args.full, progress=False)
        run = json.loads((out / "run.json").read_text())
        gt, fused = load_mesh(out / "ground_truth.ply"), load_mesh(out / "mesh_stage2.ply")
        g = geometry_metrics(fused, gt, n_points=60_000, thresholds=(0.05,), center=run["first_camera_center"],
                             seed=args.seed)
        w = wall_straightness(fused, gt, run["room"]["planes"], n_points=100_000, seed=args.seed, scale=g["scale"],
                              center=run["first_camera_center"])
    print(f"'{args.prompt}', seed {args.seed}, {' '.join(args.set) or 'defaults'}; "
          f"fused F@5cm {g['fscore@0.05_scaled']:.3f} (after the best scale)")
    print(f"{'plane':10s} {'frames':>6s} {'mesh':>7s} {'fitted':>7s} {'new':>7s} {'IQR':>5s} {'raw*floor':>9s} "
          f"{'IQR':>5s} {'raw aff':>7s} {'fit*floor':>9s} {'raw*obs':>7s} {'contact':>7s} {'n':>3s} {'IQR':>5s}  "
          f"{'fused mesh, end':>15s}")
    for name, vals in rows.items():
        a = np.array(vals) * 100
        med = np.nanmedian(a, axis=0)
        spread = np.nanpercentile(a[:, 1], 75) - np.nanpercentile(a[:, 1], 25)
        mean, rms = (100 * (v if v is not None else np.nan) for v in (w["mean"].get(name), w["rms"].get(name)))
        floor_spread = np.nanpercentile(a[:, 3], 75) - np.nanpercentile(a[:, 3], 25)
        c = np.array(contact.get(name, [np.nan])) * 100
        c = c[np.isfinite(c)]
        c_med, c_iqr = (np.median(c), np.subtract(*np.percentile(c, [75, 25]))) if len(c) else (np.nan, np.nan)
        print(f"{name:10s} {len(a):6d} {med[0]:+7.1f} {med[1]:+7.1f} {med[2]:+7.1f} {spread:5.1f} {med[3]:+9.1f} "
              f"{floor_spread:5.1f} {med[4]:+7.1f} {med[5]:+9.1f} {med[6]:+7.1f} {c_med:+7.1f} {len(c):3d} "
              f"{c_iqr:5.1f}  {mean:+6.1f} (rms {rms:.1f})")


if __name__ == "__main__":
    main()
