"""World-frame structure priors (``structure``, :mod:`text2room.method.structure`): off, on (detected planes) and the
oracle (the synthetic room's true planes), side by side on the bench rooms.

On the ``--fast`` settings (``--full``: the default ones, 512 px and each prompt's trajectory), the five bench
rooms (bench/robustness.py's ROOMS) x the seeds, at the given synthetic depth profile(s) (default: 'realistic',
AbsRel 4.5 %), one run per room, seed, profile and variant, all in this one process.
The oracle is a plane source registered here (``structure.planes = 'oracle'``) with a backend
wrapper that hands it the true planes, moved into the pipeline's world (the GT room is scaled by the first
frame's scale about the first camera): the pipeline does not know the synthetic backend. Prints, per profile and
variant, the mean over scenes of the fused surface's F@5cm and F@10cm (after the best scale about the first
camera, as bench/robustness.py), the final mesh's F@5cm, the fused surface's F@5cm on the true shell and on the
rest, furniture and fixtures (``evaluate.part_fscores``: where the gap lies), the median wall RMS
(``evaluate.wall_straightness``, cm), the median per-frame non-model ms (of which the gravity pinning's own median
ms), the mesh correction's seconds per run, and on how many scenes each variant beats the default pipeline
(``off``). Asserts nothing.

    nice -n 5 python bench/structure.py                     # realistic profile, seed 0
    nice -n 5 python bench/structure.py --profiles realistic completion --seeds 0 1
    nice -n 5 python bench/structure.py --seeds 0 1 --variants paper off on_mesh gravity on oracle --jobs 2
    nice -n 5 python bench/structure.py --seeds 0 1 --variants on --set structure.denoise=7
    nice -n 5 python bench/structure.py --full --room-indices 0 1 3 4 --variants on_s24 on --profiles completion
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from robustness import ROOMS, run_one  # noqa: E402

VARIANTS = {# the paper's method: first-come mesh fusion, no structure stage
            "paper": {"structure": {"enabled": False}, "fusion": {"method": "mesh"}},
            "off": {"structure": {"enabled": False}},
            # the stage as it ships: each frame pinned to the floor and flat ceiling (gravity), and the mesh bent
            # onto the detected planes (found and captured by the mean normal of each vertex's 16 nearest sampled
            # vertices), each vertical wall moved onto the line that the frames' views of its foot trace on the
            # floor (where the rays through the crease between the wall and the floor, or a flat ceiling, meet the
            # floor's plane), the floor and a flat ceiling at the heights the frames are pinned to
            "on": {"structure": {"enabled": True, "planes": "detected"}},
            # the stage until session 24: each vertex judged by its own normal, the floor and a flat ceiling at
            # their sheet's mean (structure.normal_neighbours = 1, level_heights = false)
            "on_s24": {"structure": {"enabled": True, "planes": "detected", "normal_neighbours": 1,
                                     "level_heights": False}},
            # detection and capture by the neighbourhood's mean normal (structure.normal_neighbours = 16) alone; and
            # with the floor and a flat ceiling of the mesh correction at the gravity views' heights (level_heights:
            # the stage as it ships since session 25)
            "on_normals": {"structure": {"enabled": True, "planes": "detected", "normal_neighbours": 16,
                                         "level_heights": False}},
            "on_level": {"structure": {"enabled": True, "planes": "detected", "normal_neighbours": 16,
                                       "level_heights": True}},
            # a sheet goes on only where its trend puts the next cell, within its own roughness (step_sigmas: a
            # fixture a few cm proud of its wall is a step, not a bend)
            "on_steps": {"structure": {"enabled": True, "planes": "detected", "step_sigmas": 4.0}},
            # the stage with the floor's and the ceiling's heights from the walls' feet (structure.crease_heights)
            "on_crease": {"structure": {"enabled": True, "planes": "detected", "crease_heights": True}},
            # each vertical wall on the line its feet trace on the floor, the floor where the traces are straightest
            "on_lines": {"structure": {"enabled": True, "planes": "detected", "wall_traces": "lines"}},
            # each wall at its views' median offset along the detected normal (the stage before the traces)
            "on_medians": {"structure": {"enabled": True, "planes": "detected", "wall_traces": "off"}},
            # the stage without the wall views (sessions 19-20): each wall stays at its sheet's mean
            "on_nowalls": {"structure": {"enabled": True, "planes": "detected", "wall_views": False}},
            # the wall views from the raw prediction scaled by the mesh at the observed pixels (session 19)
            "on_walls": {"structure": {"enabled": True, "planes": "detected", "wall_views": True,
                                       "wall_gauge": "observed"}},
            # the stage without its depth filter (structure.denoise = 1: the stage of session 16)
            "on_raw": {"structure": {"enabled": True, "planes": "detected", "denoise": 1}},
            # its two halves alone: the gravity pinning; the mesh correction (the stage before gravity existed)
            "gravity": {"structure": {"enabled": True, "correct_mesh": False}},
            "on_mesh": {"structure": {"enabled": True, "planes": "detected", "gravity": False}},
            # the per-frame plane correction (without gravity, as measured): with every plane found every 4
            # frames; with the horizontal planes the mesh was last bent onto only
            "on_frames": {"structure": {"enabled": True, "planes": "detected", "correct_frames": True,
                                        "gravity": False}},
            # the stage as it ships and the per-frame plane correction
            "on_frames_g": {"structure": {"enabled": True, "planes": "detected", "correct_frames": True}},
            "on_frames_h": {"structure": {"enabled": True, "planes": "detected", "correct_frames": True,
                                          "frame_planes": "horizontal", "detect_every": 0, "gravity": False}},
            # the same stage given the synthetic room's true planes (the floor and ceiling heights that gravity
            # pins to are still estimated); without gravity; with the per-frame plane correction
            # (the true planes are where the planes go: not moved to the frames' views of them, nor the level ones to
            # the pinned heights; captured by each vertex's own normal, as the oracle was measured up to session 25)
            "oracle": {"structure": {"enabled": True, "planes": "oracle", "wall_views": False,
                                     "level_heights": False, "normal_neighbours": 1},
                       "backend": "synthetic_oracle"},
            "oracle_mesh": {"structure": {"enabled": True, "planes": "oracle", "gravity": False,
                                          "wall_views": False}, "backend": "synthetic_oracle"},
            "oracle_frames": {"structure": {"enabled": True, "planes": "oracle", "correct_frames": True,
                                            "gravity": False, "wall_views": False}, "backend": "synthetic_oracle"},
            # a diagnostic: the true normals, each offset estimated from the mesh (its vertices that agree with the
            # true normal within the capture window): what detection leaves when it finds the right planes
            "oracle_normals": {"structure": {"enabled": True, "planes": "oracle_normals", "gravity": False,
                                           "wall_views": False},
                               "backend": "synthetic_oracle"}}

_TRUTH: dict = {}  # the current oracle run's true planes and its synthetic world frame


def _oracle_backend(prompt, config, first_camera_center=None):
    from text2room.run.backends import synthetic_backend

    be = synthetic_backend(prompt, config, first_camera_center)
    _TRUTH["planes"] = be.info["room"]["planes"]
    _TRUTH["frame"] = be.depth_estimator.frame
    return be


def _oracle_planes(vertices, normals, cfg):
    """The true planes in the pipeline's world: n . x' = n . a + s (d - n . a) for x' = a + s (x - a)."""
    from text2room.method.structure import Plane

    frame = _TRUTH["frame"]
    a = np.zeros(3) if frame.anchor is None else np.asarray(frame.anchor, np.float64)
    out = []
    for p in _TRUTH["planes"]:
        n = np.asarray(p["normal"], np.float64)
        n /= np.linalg.norm(n)
        out.append(Plane(n, float(n @ a + frame.scale * (p["offset"] - n @ a)), cfg.capture, p["name"]))
    return out


def _oracle_normals(vertices, normals, cfg):
    """The true planes' normals; each offset the median n . x of the mesh's vertices whose normal agrees and that
    lie within the capture window of the true plane."""
    from text2room.method.structure import Plane

    out = []
    for p in _oracle_planes(vertices, normals, cfg):
        d = vertices @ p.normal - p.offset
        near = (np.abs(d) <= cfg.capture) & (normals @ p.normal >= np.cos(np.radians(cfg.normal_deg)))
        if near.sum() >= 100:
            out.append(Plane(p.normal, float(p.offset + np.median(d[near])), cfg.inlier_distance, p.name))
    return out


def register_oracle() -> None:
    from text2room.api import register_backend
    from text2room.method.structure import register_plane_source

    register_backend("synthetic_oracle", _oracle_backend)
    register_plane_source("oracle", _oracle_planes)
    register_plane_source("oracle_normals", _oracle_normals)


def walls(out: Path, seed: int) -> tuple[float, dict]:
    """The fused surface's median wall RMS (m) after the best scale about the first camera, and its F@5cm on the
    shell and on the rest (``evaluate.part_fscores``: ``{"shell": F, "rest": F}``)."""
    from text2room.evaluate import geometry_metrics, load_mesh, part_fscores, wall_straightness

    run = json.loads((out / "run.json").read_text())
    gt, fused = load_mesh(out / "ground_truth.ply"), load_mesh(out / "mesh_stage2.ply")
    c = run["first_camera_center"]
    g = geometry_metrics(fused, gt, n_points=60_000, thresholds=(0.05,), center=c, seed=seed)
    w = wall_straightness(fused, gt, run["room"]["planes"], n_points=100_000, seed=seed, scale=g["scale"], center=c)
    parts = part_fscores(fused, gt, run["room"]["planes"], 0.05, 100_000, seed, scale=g["scale"], center=c)
    rms = float(w["median_rms"]) if w["median_rms"] is not None else float("nan")
    return rms, {k: float("nan") if v["fscore"] is None else v["fscore"] for k, v in parts.items()}


def merged(base: dict, changes: dict) -> dict:
    """``base`` with the nested ``changes`` laid over it (dicts merged key by key, anything else replaced)."""
    out = dict(base)
    for key, value in changes.items():
        out[key] = merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def one_scene(job: tuple) -> dict:
    """One run of the bench: (profile, prompt, seed, variant, AbsRel level, tmp folder, --set changes, full?)."""
    profile, prompt, seed, variant, level, tmp, changes, full = job
    extra = merged({**VARIANTS[variant], "synthetic": {"profile": profile}}, changes)
    r = run_one((prompt, seed, level, "consensus", full, 20, tmp, extra))
    key = (prompt, seed, level, "consensus", json.dumps(extra, sort_keys=True))
    out = Path(tmp) / f"{abs(hash(key))}"  # (run_one's folder)
    run = json.loads((out / "run.json").read_text())
    g = run.get("structure", {}).get("gravity", {})
    rms, parts = walls(out, seed)
    r.update(profile=profile, variant=variant, wall_rms=rms, shell_F=parts["shell"], rest_F=parts["rest"],
             structure_s=float(sum(run.get("structure", {}).get("seconds", []))),
             non_model_ms=float(run["per_frame_ms"]["non_model"]),
             gravity_ms=float(run["per_frame_ms"].get("structure_gravity", 0.0)),
             pinned=g["pinned"] / g["of"] if g.get("of") else 0.0)
    return r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--profiles", nargs="+", default=["realistic"], choices=["realistic", "completion", "mild"])
    ap.add_argument("--rooms", type=int, default=len(ROOMS), help="the first N bench rooms (default all)")
    ap.add_argument("--room-indices", type=int, nargs="+", default=None,
                    help="these bench rooms (0-based indices into ROOMS) instead of --rooms")
    ap.add_argument("--variants", nargs="+", default=["off", "on", "oracle"], choices=list(VARIANTS))
    ap.add_argument("--level", type=float, default=0.045, help="AbsRel level (fraction; 0.045: the profile as is)")
    ap.add_argument("--json", default=None, help="also write the per-run figures here")
    ap.add_argument("--full", action="store_true",
                    help="the default settings (512 px, the prompt's trajectory), not --fast's: about 4 min a run")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (one run each at a time)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="a config setting over every variant's, as text2room generate's --set")
    args = ap.parse_args()
    from text2room.config import apply_overrides, default_config
    from text2room.config.tree import nested, parse_assignment
    from text2room.errors import ConfigError

    try:
        apply_overrides(default_config(), args.set)
    except ConfigError as err:
        raise SystemExit(f"error: {err}") from None
    changes: dict = {}
    for item in args.set:
        changes = merged(changes, nested(*parse_assignment(item)))
    register_oracle()
    rooms = [ROOMS[i] for i in args.room_indices] if args.room_indices else ROOMS[: args.rooms]
    t_start = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(profile, prompt, seed, variant, args.level, tmp, changes, args.full) for profile in args.profiles
                for prompt in rooms for seed in args.seeds for variant in args.variants]
        with ProcessPoolExecutor(args.jobs, initializer=register_oracle) as pool:
            for r in pool.map(one_scene, jobs):
                rows.append(r)
                print(f"  {r['profile']:<10} {r['prompt'][:30]:<30} seed {r['seed']} {r['variant']:<9} F@5cm "
                      f"{r['F@5cm']:.3f} F@10cm {r['F@10cm']:.3f} final {r['final_F@5cm']:.3f} walls "
                      f"{100 * r['wall_rms']:.1f} cm shell {r['shell_F']:.3f} rest {r['rest_F']:.3f} structure "
                      f"{r['structure_s']:.1f} s pinned {r['pinned']:.2f}",
                      flush=True)
    n = len(rooms) * len(args.seeds)
    settings = "full" if args.full else "--fast"
    print(f"\nStructure priors, {settings} settings, {n} scenes per cell (mean over scenes; walls: median over scenes "
          f"of the median wall RMS), {time.perf_counter() - t_start:.0f} s")
    cols = ["F@5cm", "F@10cm", "final_F@5cm", "shell_F", "rest_F"]
    print(f"{'profile':<11}{'variant':<15}" + "".join(f"{c:>12}" for c in cols)
          + f"{'walls cm':>10}{'non-model ms':>14}{'gravity ms':>12}{'stage s':>9}{'vs off':>12}")
    for profile in args.profiles:
        base = {(r["prompt"], r["seed"]): r["F@5cm"] for r in rows if r["profile"] == profile and r["variant"] == "off"}
        for variant in args.variants:
            rs = [r for r in rows if r["profile"] == profile and r["variant"] == variant]
            d = [r["F@5cm"] - base[(r["prompt"], r["seed"])] for r in rs if (r["prompt"], r["seed"]) in base]
            vs = f"+{sum(x > 0 for x in d)} ={sum(x == 0 for x in d)} -{sum(x < 0 for x in d)}" if base else ""
            print(f"{profile:<11}{variant:<15}" + "".join(f"{np.mean([r[c] for r in rs]):>12.4f}" for c in cols)
                  + f"{100 * np.nanmedian([r['wall_rms'] for r in rs]):>10.1f}"
                  + f"{np.median([r['non_model_ms'] for r in rs]):>14.0f}"
                  + f"{np.median([r['gravity_ms'] for r in rs]):>12.1f}"
                  + f"{np.mean([r['structure_s'] for r in rs]):>9.1f}{vs:>12}")
    print("vs off: scenes where the variant's fused F@5cm is above (+), equal to (=) or below (-) the default "
          "pipeline's (structure off)")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
