"""Make the pictures of the README and docs/: a trajectory preview, frames of a synthetic run, and viewer screenshots.

    python scripts/make_figures.py                 # a fresh --fast bedroom run in a temp folder
    python scripts/make_figures.py --run RUN_DIR   # pictures of an existing run (needs mesh.glb; frames/ for
                                                   # frames.png, which a run with --no-frames lacks: skipped)

Writes docs/trajectory_bedroom.png, docs/frames.png and docs/viewer.png. The viewer screenshots need
playwright and Debian's chromium (WebGL through SwiftShader).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from PIL import Image

DOCS = Path(__file__).resolve().parent.parent / "docs"
PROMPT = "a bedroom with a bed and a wardrobe"


def frames_montage(run: Path, out: Path, n: int = 4) -> None:
    from text2room.exports.formats import read_depth

    rgbs = sorted((run / "frames").glob("*_rgb.png"))
    if not rgbs:
        raise SystemExit(f"{run}/frames holds no frames (run without --no-frames)")
    pick = [rgbs[int(k)] for k in np.linspace(0, len(rgbs) - 1, n).round()]
    tiles = []
    for p in pick:
        rgb = np.asarray(Image.open(p).convert("RGB"))
        depth = read_depth(str(p).replace("_rgb", "_depth"))
        valid = depth > 0
        d = np.zeros_like(depth)
        if valid.any():
            lo, hi = np.percentile(depth[valid], [2, 98])
            d = np.clip((depth - lo) / max(hi - lo, 1e-6), 0, 1)
        grey = (255 * (1 - d)).astype(np.uint8)
        mask = np.asarray(Image.open(str(p).replace("_rgb", "_mask")))
        tiles.append(np.concatenate([rgb, np.repeat(grey[..., None], 3, -1), np.repeat(mask[..., None], 3, -1)], 0))
    Image.fromarray(np.concatenate(tiles, 1)).resize((256 * n, 256 * 3 * 1), Image.NEAREST).save(out)


def viewer_shots(run: Path, out: Path) -> None:
    from playwright.sync_api import sync_playwright

    from text2room.exports.viewer import write_viewer

    page_path = write_viewer(run)
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--enable-unsafe-swiftshader",
                                                               "--use-angle=swiftshader", "--no-sandbox"])
        page = browser.new_page(viewport={"width": 640, "height": 480})
        page.goto(page_path.resolve().as_uri())
        page.wait_for_function("window.text2roomReady === true", timeout=90_000)
        time.sleep(0.5)
        inside = page.screenshot()
        page.click("#ceiling")
        page.click("#cameras")
        time.sleep(0.5)
        above = page.screenshot()
        browser.close()
    import io

    a, b = (Image.open(io.BytesIO(x)).convert("RGB") for x in (inside, above))
    sheet = Image.new("RGB", (a.width + b.width, a.height))
    sheet.paste(a, (0, 0))
    sheet.paste(b, (a.width, 0))
    sheet.save(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", default=None, help="an existing run folder (default: a fresh --fast run)")
    args = ap.parse_args()
    import text2room
    from text2room.exports.preview import preview

    DOCS.mkdir(exist_ok=True)
    preview("bedroom", PROMPT, DOCS / "trajectory_bedroom.png")
    (DOCS / "trajectory_bedroom_cameras.json").unlink(missing_ok=True)
    tmp = None
    run = Path(args.run) if args.run else None
    if run is None:
        tmp = tempfile.TemporaryDirectory()
        run = Path(tmp.name) / "bedroom"
        text2room.generate(PROMPT, run, fast=True, progress=False)
    written = ["trajectory_bedroom.png", "viewer.png"]
    if any((run / "frames").glob("*_rgb.png")):
        frames_montage(run, DOCS / "frames.png")
        written.insert(1, "frames.png")
    else:
        print(f"{run} has no frames/ (a run with --no-frames): docs/frames.png left as it is")
    viewer_shots(run, DOCS / "viewer.png")
    for name in written:
        print(f"wrote {DOCS / name}")


if __name__ == "__main__":
    main()
