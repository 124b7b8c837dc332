"""mesh.glb: decimated, UV-unwrapped (xatlas), texture baked from the full-resolution mesh; valid glTF 2.0
(Khronos' glTF-Validator: 0 errors, 0 warnings), read back by trimesh and pygltflib, faithful to the
full-resolution mesh in renders (PSNR), and OBJ + MTL + texture for tools that prefer it."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import text2room
from text2room.cli import main
from text2room.evaluate import load_mesh, psnr, random_views_inside, room_free_point_sampler
from text2room.exports.texture import bake_texture, read_glb
from text2room.geometry import sample_texture
from text2room.mesh import Mesh
from text2room.method.render import MeshRenderer

VALIDATOR_JS = Path(__file__).parent / "js" / "validate_gltf.mjs"


def _validator():
    path = os.environ.get("TEXT2ROOM_GLTF_VALIDATOR")
    node = shutil.which("node")
    if node and path and (Path(path) / "gltf-validator").is_dir():
        return node, path
    if os.environ.get("TEXT2ROOM_REQUIRE_VALIDATOR"):
        pytest.fail("glTF-Validator required but not found (TEXT2ROOM_GLTF_VALIDATOR, node)")
    pytest.skip("glTF-Validator not installed: npm install --prefix .ci/validator gltf-validator, then set "
                "TEXT2ROOM_GLTF_VALIDATOR=.ci/validator/node_modules")


@pytest.mark.slow
def test_glb_passes_the_khronos_validator(fast_run):
    node, modules = _validator()
    p = subprocess.run([node, str(VALIDATOR_JS), str(fast_run / "mesh.glb")], capture_output=True, text=True,
                       env={**os.environ, "NODE_PATH": modules}, timeout=120)
    assert p.returncode == 0, p.stderr
    report = json.loads(p.stdout)
    assert report["errors"] == 0 and report["warnings"] == 0, report["messages"]


@pytest.mark.slow
def test_glb_reads_back_with_its_texture_in_trimesh_and_pygltflib(fast_run):
    import pygltflib
    import trimesh

    glb = fast_run / "mesh.glb"
    scene = trimesh.load(str(glb))
    geom = scene.dump(concatenate=True)
    assert 0 < len(geom.faces) <= 20_000  # the --fast face budget
    assert geom.visual.uv.shape == (len(geom.vertices), 2)
    img = geom.visual.material.baseColorTexture
    assert img.size == (512, 512)
    g = pygltflib.GLTF2().load(str(glb))
    assert g.asset.version == "2.0" and len(g.images) == 1 and g.images[0].mimeType == "image/jpeg"
    prim = g.meshes[0].primitives[0]
    assert prim.attributes.TEXCOORD_0 is not None and g.materials[prim.material].pbrMetallicRoughness.baseColorTexture
    # metres, +y up: the same bounding box as the PLY (decimation moves it by millimetres)
    ply = trimesh.load(fast_run / "mesh.ply", process=False)
    np.testing.assert_allclose(geom.bounds, ply.bounds, atol=0.05)
    run = json.loads((fast_run / "run.json").read_text())
    assert "glb" in run["timings_s"]
    steps = run["steps_s"]  # the steps of the final surface and of the GLB, each timed, within their stage
    assert set(steps["postprocess"]) == {"clean", "poisson", "repair"} and set(steps["glb"]) == {
        "simplify", "unwrap", "bake", "write"}
    assert sum(steps["postprocess"].values()) <= run["timings_s"]["postprocess"]
    assert sum(steps["glb"].values()) <= run["timings_s"]["glb"]


@pytest.mark.slow
def test_texture_is_faithful_to_the_full_resolution_mesh(fast_run):
    full = load_mesh(fast_run / "mesh.ply")
    g = read_glb(fast_run / "mesh.glb")
    room = json.loads((fast_run / "run.json").read_text())["room"]
    views = random_views_inside(room_free_point_sampler(room["floor_y"], room["ceiling_y"], room["footprint"]),
                                n=10, intrinsics=text2room.Intrinsics.from_fov(55, 128, 128), seed=0,
                                avoid=load_mesh(fast_run / "ground_truth.ply"))
    textured = MeshRenderer(Mesh(g.vertices, np.zeros_like(g.vertices), g.faces), uvs=g.uvs, texture=g.texture)
    reference = MeshRenderer(full)
    scores = []
    for v in views:
        a, b = reference.render(v), textured.render(v)
        scores.append(psnr(a.rgb, b.rgb, mask=~a.mask & ~b.mask))
    assert np.mean(scores) >= 30.0, np.round(scores, 1)


def test_bake_and_sample_reproduce_a_colour_ramp_analytically():
    # a unit square in the x-y plane coloured by x; its texture must carry the same ramp
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    src = Mesh(v, np.stack([v[:, 0], np.zeros(4), 1 - v[:, 0]], 1).astype(np.float32), f)
    uvs = v[:, :2].copy()
    tex = bake_texture(v, f, uvs, src, 64)
    q = np.random.default_rng(0).uniform(0.05, 0.95, (200, 2))
    got = sample_texture(tex, q)
    np.testing.assert_allclose(got[:, 0], q[:, 0], atol=1.5 / 64)
    np.testing.assert_allclose(got[:, 2], 1 - q[:, 0], atol=1.5 / 64)
    # row 0 of the image is the top: v = 1
    assert abs(tex[0, 32, 0] - 0.5) < 0.05 and tex[0, 0, 0] < 0.05


def test_texels_outside_the_charts_take_a_nearby_charts_colour():
    # the square's UVs fill the left half of the atlas only: the right half is padding, which must repeat the
    # chart's right border (red = x = 1) rather than stay black
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    src = Mesh(v, np.stack([v[:, 0], np.zeros(4), 1 - v[:, 0]], 1).astype(np.float32), f)
    uvs = v[:, :2] * [0.5, 1.0]
    tex = bake_texture(v, f, uvs, src, 64)
    np.testing.assert_allclose(tex[:, 40:, 0], 1.0, atol=2.0 / 64)  # right of the chart: its border colour
    np.testing.assert_allclose(tex[:, 40:, 2], 0.0, atol=2.0 / 64)
    np.testing.assert_allclose(tex[:, 8, 0], 8.5 / 32, atol=1.5 / 64)  # inside: the ramp


def test_bake_kernels_equal_the_numpy_expressions():
    """The bake's compiled steps give the bytes of the numpy expressions they replaced: texel points (float64
    mix, then float32), colours at a scene's primitive uvs, and the fill from a labelled distance transform."""
    from text2room.exports._texture_kernels import kernels

    k = kernels()
    rng = np.random.default_rng(3)
    V = rng.random((40, 3)).astype(np.float32)
    C = rng.random((40, 3)).astype(np.float32)
    F = rng.integers(0, 40, (30, 3))
    n = 500
    face_of = np.where(rng.random(n) < 0.7, rng.integers(0, 30, n), -1)
    bary = rng.random((n, 3))
    hit = np.flatnonzero(face_of >= 0)
    pts = np.empty((len(hit), 3), np.float32)
    k.texel_points(V, F, face_of, bary, hit, pts)
    b, fh = bary[hit], F[face_of[hit]]
    want = (b[:, :1] * V[fh[:, 0]].astype(np.float64) + b[:, 1:2] * V[fh[:, 1]].astype(np.float64)
            + b[:, 2:] * V[fh[:, 2]].astype(np.float64)).astype(np.float32)
    assert pts.tobytes() == want.tobytes()
    ids = rng.integers(0, 30, len(hit)).astype(np.uint32)
    uv = rng.random((len(hit), 2)).astype(np.float32)
    tex = np.zeros((n, 3), np.float32)
    k.texel_colors(C, F, ids, uv, hit, tex)
    su = uv.astype(np.float64)
    w = np.stack([1 - su[:, 0] - su[:, 1], su[:, 0], su[:, 1]], -1)
    fi = F[ids.astype(np.int64)]
    want = np.zeros((n, 3), np.float32)
    want[hit] = (w[:, :1] * C[fi[:, 0]].astype(np.float64) + w[:, 1:2] * C[fi[:, 1]].astype(np.float64)
                 + w[:, 2:] * C[fi[:, 2]].astype(np.float64))
    assert tex.tobytes() == want.tobytes()
    inside = face_of >= 0
    labels = np.zeros(n, np.int32)
    labels[inside] = np.arange(1, inside.sum() + 1)
    labels[~inside] = rng.integers(1, inside.sum() + 1, (~inside).sum())
    k.fill_outside(tex, inside, labels, np.flatnonzero(inside))
    assert tex.tobytes() == want[np.flatnonzero(inside)[labels - 1]].tobytes()


@pytest.mark.slow
def test_export_command_obj_and_ply(fast_run, tmp_path, capsys):
    import trimesh

    assert main(["export", str(fast_run), "--format", "obj", "--faces", "5000", "--texture-size", "256",
                 "--out", str(tmp_path / "room.obj")]) == 0
    assert (tmp_path / "room.mtl").read_text().strip().endswith("map_Kd room_texture.png")
    tm = trimesh.load(tmp_path / "room.obj", process=False)
    assert 0 < len(tm.faces) <= 5000 and tm.visual.uv is not None
    assert tm.visual.material.image.size == (256, 256)
    assert main(["export", str(fast_run), "--format", "ply", "--faces", "3000", "--out", str(tmp_path / "s.ply")]) == 0
    assert 0 < len(trimesh.load(tmp_path / "s.ply", process=False).faces) <= 3000
    capsys.readouterr()
    assert main(["export", str(fast_run), "--format", "glb", "--out", str(tmp_path / "x.obj")]) == 2
    assert "must end in .glb" in capsys.readouterr().err
    assert main(["export", str(fast_run), "--faces", "0"]) == 2
    assert main(["export", str(tmp_path / "nothing")]) == 2
