"""`text2room view`: a self-contained viewer.html, opened from file:// in headless Chromium (WebGL through
SwiftShader), driven by playwright. It must show the room (>= 30 % of the canvas not background, with colour
variance), log no console error, and do the same after the ceiling toggle; walking changes the view."""

import os
import shutil
import time

import numpy as np
import pytest

from text2room.cli import main

BACKGROUND = np.array([0x20, 0x23, 0x2A])
CHROMIUM_ARGS = ["--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--no-sandbox"]


def _browser():
    try:
        from playwright.sync_api import sync_playwright  # noqa: F401
    except ImportError:
        sync_playwright = None
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if sync_playwright is None or exe is None:
        if os.environ.get("TEXT2ROOM_REQUIRE_BROWSER"):
            pytest.fail("the viewer test needs playwright and Debian's chromium (required in CI)")
        pytest.skip("needs playwright (pip) and chromium (apt install chromium)")
    return exe


def _canvas_stats(png_bytes):
    import io

    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png_bytes)).convert("RGB")).astype(np.int64)
    room = np.abs(img - BACKGROUND).sum(-1) > 12
    return room.mean(), img[room].std(axis=0).mean() if room.any() else 0.0, img


@pytest.mark.slow
def test_viewer_shows_the_room_from_file_url(fast_run, capsys):
    exe = _browser()
    from playwright.sync_api import sync_playwright

    assert main(["view", str(fast_run), "--no-open"]) == 0
    page_path = fast_run / "viewer.html"
    assert str(page_path) in capsys.readouterr().out
    html = page_path.read_text()
    assert "http://" not in html.split("<script type=\"importmap\">")[1].split("</script>")[0]  # no network
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 800, "height": 600})
        errors = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(page_path.resolve().as_uri())
        page.wait_for_function("window.text2roomReady === true", timeout=90_000)
        time.sleep(0.5)
        canvas = page.locator("canvas")
        shots = {"inside": canvas.screenshot()}
        page.click("#ceiling")
        time.sleep(0.5)
        shots["from above"] = canvas.screenshot()
        page.click("#ceiling")  # back inside, then walk forward
        page.click("#mode")
        time.sleep(0.3)
        before = canvas.screenshot()
        page.keyboard.down("w")
        time.sleep(0.6)
        page.keyboard.up("w")
        time.sleep(0.3)
        after = canvas.screenshot()
        page.click("#cameras")
        browser.close()
    assert errors == []
    for name, png in shots.items():
        covered, variance, _ = _canvas_stats(png)
        assert covered >= 0.30, f"{name}: {covered:.0%} of the canvas shows the room"
        assert variance > 10, f"{name}: no colour variance"
    _, _, a = _canvas_stats(before)
    _, _, b = _canvas_stats(after)
    assert np.abs(a - b).mean() > 1.0  # W moved the camera


def test_view_without_a_glb_is_one_line(tmp_path, capsys):
    assert main(["view", str(tmp_path), "--no-open"]) == 2
    err = capsys.readouterr().err
    assert "mesh.glb not found" in err and len(err.strip().splitlines()) == 1


def test_viewer_page_embeds_pinned_three_with_its_licence():
    from text2room.exports.viewer import THREE_VERSION, viewer_html

    html = viewer_html(b"glTF", [], "a <room>")
    assert f"three.js {THREE_VERSION}" in html and "The MIT License" in html and "a &lt;room&gt;" in html
    assert "__" not in html.replace("__proto__", "")  # every placeholder filled
