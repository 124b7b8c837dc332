"""``text2room view``: one self-contained ``viewer.html`` beside a run's ``mesh.glb``.

The page holds everything it needs — three.js (the npm package ``three``, pinned, shipped in ``vendor/`` with
its licence), the GLB and the run's poses — so it opens from ``file://`` with no network: the modules are
``data:`` URLs in an import map and the GLB is base64 text that ``GLTFLoader.parse`` reads. Orbit and walk
(WASD) controls, a ceiling toggle (a clipping plane at 85 % of the room's height, camera above), and the run's
camera frustums.
"""

from __future__ import annotations

import base64
import json
from importlib import resources
from pathlib import Path

from ...errors import Text2RoomError

THREE_VERSION = "0.170.0"
_MODULES = {  # import specifier -> vendored file
    "three": "three.module.min.js",
    "three/addons/loaders/GLTFLoader.js": "GLTFLoader.js",
    "three/addons/controls/OrbitControls.js": "OrbitControls.js",
    "three/addons/utils/BufferGeometryUtils.js": "BufferGeometryUtils.js",
}


def _vendor(name: str) -> str:
    return (resources.files("text2room.exports.viewer") / "vendor" / name).read_text(encoding="utf-8")


def _data_url(source: str) -> str:
    # a module loaded from a data: URL has no base for relative imports: make them bare (import-mapped)
    source = source.replace("from '../utils/BufferGeometryUtils.js'",
                            "from 'three/addons/utils/BufferGeometryUtils.js'")
    return "data:text/javascript;base64," + base64.b64encode(source.encode("utf-8")).decode("ascii")


def viewer_html(glb: bytes, poses: list, title: str) -> str:
    """The page's HTML for a GLB and a run's poses (records of ``poses.json``)."""
    importmap = json.dumps({"imports": {spec: _data_url(_vendor(f)) for spec, f in _MODULES.items()}})
    page = (resources.files("text2room.exports.viewer") / "viewer.html").read_text(encoding="utf-8")
    safe_title = title.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    licence = _vendor("LICENSE-three.txt").replace("--", "- -")
    poses_json = json.dumps([{"camera_to_world_opengl": p["camera_to_world_opengl"]} for p in poses])
    return (page.replace("__IMPORTMAP__", importmap).replace("__THREE_VERSION__", THREE_VERSION)
            .replace("__TITLE__", safe_title).replace("__POSES__", poses_json.replace("</", "<\\/"))
            .replace("__GLB_BASE64__", base64.b64encode(glb).decode("ascii")).replace("__LICENSE__", licence))


def write_viewer(run_dir: str | Path, out: str | Path | None = None) -> Path:
    """Write ``run_dir/viewer.html`` (or ``out``) for ``run_dir/mesh.glb`` and ``run_dir/poses.json``."""
    from ..formats import atomic_path

    run_dir = Path(run_dir)
    glb = run_dir / "mesh.glb"
    if not glb.is_file():
        raise Text2RoomError(f"{glb} not found: make it with `text2room export {run_dir} --format glb --out {glb}`")
    poses = json.loads((run_dir / "poses.json").read_text()) if (run_dir / "poses.json").is_file() else []
    title = run_dir.name
    if (run_dir / "run.json").is_file():
        title = json.loads((run_dir / "run.json").read_text()).get("prompt", title)
    path = Path(out) if out is not None else run_dir / "viewer.html"
    with atomic_path(path) as tmp:
        tmp.write_text(viewer_html(glb.read_bytes(), poses, title), encoding="utf-8")
    return path


def serve(directory: str | Path, port: int = 8000) -> None:  # pragma: no cover - blocks until interrupted
    """Serve ``directory`` on http://127.0.0.1:PORT/ (for browsers that block file:// pages)."""
    import functools
    import http.server

    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(directory))
    with http.server.ThreadingHTTPServer(("127.0.0.1", port), handler) as httpd:
        print(f"text2room: serving {directory} at http://127.0.0.1:{port}/viewer.html (Ctrl-C stops)")
        httpd.serve_forever()
