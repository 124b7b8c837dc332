"""Byte-identity sweep: run a fixed set of synthetic generations with the package found at ``--src`` and write the
sha256 of every output file (``run.json`` hashed without its timing sections), so that two trees can be compared.

    python bench/identity_sweep.py --src src --out /tmp/sweep_a            # runs, then writes /tmp/sweep_a/hashes.json
    python bench/identity_sweep.py --compare /tmp/sweep_a /tmp/sweep_b    # prints the runs/files that differ

The set: three prompts x two seeds x both fusions (``--fast``), every trajectory preset (``--fast``, seed 0), and one
default run (the README's main job). ``--skip-default`` leaves out the default run; ``--only NAME`` runs one.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

PROMPTS = (
    "a bedroom with a king-size bed and a large wardrobe",
    "a living room with a sofa and a bookshelf",
    "an attic bedroom",
)
TIMING_KEYS = ("timings_s", "per_frame_ms", "steps_s")


def runs(src: Path) -> list[tuple[str, list[str]]]:
    """(name, generate arguments) of every run of the sweep."""
    out: list[tuple[str, list[str]]] = []
    for p, prompt in enumerate(PROMPTS):
        for seed in (0, 1):
            for fusion in ("consensus", "mesh"):
                out.append((f"prompt{p}_seed{seed}_{fusion}",
                            [prompt, "--fast", "--seed", str(seed), "--set", f"fusion.method={fusion}"]))
    env = dict(os.environ, PYTHONPATH=str(src))
    names = subprocess.run([sys.executable, "-m", "text2room", "presets"], env=env, check=True,
                           capture_output=True, text=True).stdout.split()
    for name in names:
        out.append((f"preset_{name.replace('/', '_')}", [PROMPTS[0], "--fast", "--trajectory", name]))
    out.append(("default", [PROMPTS[0]]))
    return out


def digest(path: Path) -> str:
    if path.name == "run.json":
        record = json.loads(path.read_text())
        for key in TIMING_KEYS:
            record.pop(key, None)
        return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()
    return hashlib.sha256(path.read_bytes()).hexdigest()


def hashes(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): digest(p) for p in sorted(folder.rglob("*")) if p.is_file()}


def sweep(src: Path, out: Path, skip_default: bool, only: str | None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(src.resolve()))
    result_path = out / "hashes.json"
    result = json.loads(result_path.read_text()) if result_path.exists() else {}
    for name, args in runs(src.resolve()):
        if (skip_default and name == "default") or (only and name != only) or name in result:
            continue
        folder = out / name
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "text2room", "generate", *args, "--out", str(folder), "--quiet",
                        "--overwrite"], env=env, check=True, stdout=subprocess.DEVNULL)
        result[name] = hashes(folder)
        result_path.write_text(json.dumps(result, indent=1, sort_keys=True))
        print(f"{name}: {len(result[name])} files, {time.perf_counter() - t0:.0f} s", flush=True)


def compare(a: Path, b: Path) -> int:
    ha, hb = (json.loads((p / "hashes.json").read_text()) for p in (a, b))
    differ = 0
    for name in sorted(set(ha) | set(hb)):
        fa, fb = ha.get(name), hb.get(name)
        if fa is None or fb is None:
            print(f"{name}: only in {'b' if fa is None else 'a'}")
            continue
        bad = sorted(f for f in set(fa) | set(fb) if fa.get(f) != fb.get(f))
        differ += bool(bad)
        whole = hashlib.sha256(json.dumps(fa, sort_keys=True).encode()).hexdigest()[:16]
        print(f"{name}: {'SAME' if not bad else 'DIFFER ' + ', '.join(bad[:5])}  {len(fa)} files  {whole}")
    print(f"{differ} run(s) differ of {len(set(ha) & set(hb))} in both")
    return int(differ > 0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--src", type=Path, default=Path(__file__).resolve().parents[1] / "src")
    parser.add_argument("--out", type=Path)
    parser.add_argument("--skip-default", action="store_true")
    parser.add_argument("--only")
    parser.add_argument("--compare", nargs=2, type=Path)
    args = parser.parse_args()
    if args.compare:
        return compare(*args.compare)
    if args.out is None:
        parser.error("--out is required unless --compare")
    sweep(args.src, args.out, args.skip_default, args.only)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
