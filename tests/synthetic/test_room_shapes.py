"""Synthetic rooms that are not boxes (angled and curved walls, columns, sloped and gabled ceilings) and the
wall-straightness metric against their true planes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from text2room.geometry import inside_polygon
from text2room.mesh import Mesh
from text2room.method.render import MeshRenderer
from text2room.synthetic import build_room
from text2room.synthetic.prompt import asks_for_shape, room_shape

ATTIC = "an attic bedroom with a bed and a wardrobe"
TRAPEZOID = "a trapezoid living room with a sofa, a table and a round column"
GABLED = "a gabled living room with a sofa"
BAY = "a bedroom with a bay window and a bed"
PENTAGON = "a pentagonal office with a desk"
CURVED = "a living room with a curved wall and a sofa"


@pytest.fixture(scope="module")
def rooms():
    return {p: build_room(p, 0) for p in (ATTIC, TRAPEZOID, GABLED, BAY, PENTAGON, CURVED)}


def _interior_angles(poly: np.ndarray) -> np.ndarray:
    a, b = np.roll(poly, 1, axis=0) - poly, np.roll(poly, -1, axis=0) - poly
    cos = (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


# ---------------------------------------------------------------------------------------------------------
# Prompt words
# ---------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("prompt,key,value", [
    ("an attic bedroom", "ceiling", "sloped"), ("a room with a sloped ceiling", "ceiling", "sloped"),
    ("a mono-pitch studio", "ceiling", "sloped"), ("a gabled living room", "ceiling", "gabled"),
    ("a kitchen with a pitched ceiling", "ceiling", "gabled"), ("a trapezoid office", "footprint", "trapezoid"),
    ("a room with an angled wall", "footprint", "trapezoid"), ("a pentagonal library", "footprint", "pentagon"),
    ("a bedroom with a bay window", "footprint", "bay"), ("a hall with a curved wall", "curved_wall", True),
    ("a lounge with a round column", "columns", 1), ("a lobby with two pillars", "columns", 2),
])
def test_shape_words_are_read(prompt, key, value):
    assert room_shape(prompt)[key] == value


@pytest.mark.parametrize("prompt", [
    "a bedroom with a bed and a wardrobe", "a living room", "a kitchen", "an L-shaped living room",
    "a living room with a sofa, a table and a lamp", "an office with a desk, a chair and a bookshelf",
    "a dining room with a round table", "a bedroom with a rounded sofa and an angled lamp",
])
def test_box_prompts_ask_for_no_shape(prompt):
    # these take the box / L code path, whose random draws are unchanged (their rooms stay byte-identical)
    assert not asks_for_shape(room_shape(prompt))


# ---------------------------------------------------------------------------------------------------------
# The rooms
# ---------------------------------------------------------------------------------------------------------

def test_footprints_have_walls_at_other_than_right_angles(rooms):
    for prompt in (TRAPEZOID, BAY, PENTAGON):
        angles = _interior_angles(rooms[prompt].footprint)
        assert (np.abs(angles - 90) > 5).any(), prompt
    assert len(rooms[BAY].footprint) == 8 and len(rooms[PENTAGON].footprint) == 5
    assert np.allclose(np.sort(_interior_angles(rooms[BAY].footprint))[-4:], 135, atol=1e-6)  # 45-degree bay
    assert "window" in rooms[BAY].fixtures


def test_curved_wall_lies_on_a_circle(rooms):
    room = rooms[CURVED]
    assert room.curved is not None and room.curved.sum() >= 5
    k = np.flatnonzero(room.curved)
    pts = np.concatenate([room.footprint[k], room.footprint[(k + 1) % len(room.footprint)]])
    # the circle through three of its points holds them all
    A = np.c_[2 * pts, np.ones(len(pts))]
    sol = np.linalg.lstsq(A, (pts ** 2).sum(1), rcond=None)[0]
    centre, r = sol[:2], np.sqrt(sol[2] + sol[:2] @ sol[:2])
    assert np.abs(np.linalg.norm(pts - centre, axis=1) - r).max() < 1e-6
    assert 1.0 < r < 20.0
    assert all(not p["name"].endswith(tuple(f"_{i}" for i in k)) for p in room.planes() if p["name"].startswith("wall"))


@pytest.mark.parametrize("prompt", [ATTIC, TRAPEZOID, GABLED, BAY, PENTAGON, CURVED])
def test_shell_is_closed_and_faces_point_into_the_room(rooms, prompt):
    room = rooms[prompt]
    renderer = MeshRenderer(room.mesh)
    rng = np.random.default_rng(0)
    pts = room.sample_free_points(400, rng, margin=0.15)
    dirs = rng.standard_normal((len(pts), 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hit = renderer.cast(pts, dirs)
    assert np.isfinite(hit["t_hit"]).all() and (hit["primitive_ids"] >= 0).all()
    normals = room.mesh.face_normals()[hit["primitive_ids"]]
    assert ((normals * dirs).sum(1) < 0).all()
    # the first camera has its clearance, headroom and no column near it
    assert room.inside_footprint(np.zeros((1, 2)))[0] and room.wall_distance(np.zeros((1, 2)))[0] >= 1.4
    assert room.ceiling_height(np.zeros((1, 2)))[0] >= 0.75


def test_attic_ceiling_is_one_sloped_plane(rooms):
    room = rooms[ATTIC]
    (a, b, c), = room.ceiling_planes
    assert (a == 0) != (b == 0)  # slopes along x or along z
    v = room.mesh.vertices.astype(np.float64)
    on = np.abs(v[:, 1] - (a * v[:, 0] + b * v[:, 2] + c)) < 1e-5
    fit = np.linalg.lstsq(np.c_[v[on][:, [0, 2]], np.ones(on.sum())], v[on, 1], rcond=None)[0]
    np.testing.assert_allclose(fit, [a, b, c], atol=1e-5)
    h = room.ceiling_height(room.footprint) - room.floor_y
    assert 1.6 - 1e-9 <= h.min() <= 2.4 and 2.9 <= h.max() <= 3.3 + 1e-9
    span = np.ptp(room.footprint[:, 0 if a else 1])
    assert np.hypot(a, b) == pytest.approx((h.max() - h.min()) / span)
    (ceiling,) = [p for p in room.planes() if p["name"] == "ceiling"]
    assert np.allclose(ceiling["polygon"] @ np.asarray(ceiling["normal"]), ceiling["offset"])
    assert ceiling["normal"][1] < -0.9  # faces down into the room
    assert room.ceiling_y == pytest.approx(room.floor_y + h.max())


def test_gabled_ceiling_has_two_planes_meeting_at_the_ridge(rooms):
    room = rooms[GABLED]
    assert room.ceiling_planes is not None and len(room.ceiling_planes) == 2
    p0, p1 = room.ceiling_planes
    assert np.sign(p0[:2].sum()) == -np.sign(p1[:2].sum())  # one rises, the other falls
    v = room.mesh.vertices.astype(np.float64)
    ceil_faces = (room.mesh.face_normals()[:, 1] < -0.5) & (room.face_object == 0)  # the shell, not furniture
    cv = v[np.unique(room.mesh.faces[ceil_faces])]
    heights = np.stack([cv[:, [0, 2]] @ p[:2] + p[2] for p in (p0, p1)], 1)
    assert np.abs(heights.min(1) - cv[:, 1]).max() < 1e-5
    assert (np.abs(heights - cv[:, 1:2]) < 1e-5).any(0).all()  # both planes are meshed
    assert cv[:, 1].max() == pytest.approx(room.ceiling_y)
    names = [p["name"] for p in room.planes()]
    assert "ceiling_0" in names and "ceiling_1" in names


def test_column_surface_lies_at_its_radius(rooms):
    room = rooms[TRAPEZOID]
    assert len(room.columns) == 1
    (c, r), = room.columns
    assert 0.15 <= r <= 0.25 and np.linalg.norm(c) >= 1.6 + r
    v = room.mesh.vertices.astype(np.float64)
    rad = np.linalg.norm(v[:, [0, 2]] - c, axis=1)
    on = np.abs(rad - r) < 1e-6
    assert on.sum() > 100
    assert v[on, 1].min() == pytest.approx(room.floor_y) and v[on, 1].max() > room.floor_y + 2.3
    # every face of the column's side: its corners on the circle, its centre within the flats' depth
    tri = v[room.mesh.faces]
    side = (np.abs(np.linalg.norm(tri[..., [0, 2]] - c, axis=-1) - r) < 1e-6).all(1)
    mid = np.linalg.norm(tri[side].mean(1)[:, [0, 2]] - c, axis=1)
    assert (mid <= r + 1e-9).all() and (mid >= r * np.cos(np.pi / 48) - 1e-6).all()
    # nothing of the floor inside it, and the free space stays out of it
    centres = tri.mean(1)
    floor = np.abs(centres[:, 1] - room.floor_y) < 1e-6
    assert (np.linalg.norm(centres[floor][:, [0, 2]] - c, axis=1) > r - 1e-6).all()
    assert not room.contains(np.array([[c[0], 0.0, c[1]]]), margin=0.0)[0]


@pytest.mark.parametrize("prompt", [ATTIC, TRAPEZOID, GABLED, BAY, PENTAGON, CURVED])
def test_furniture_stays_inside_the_walls_under_the_ceiling_and_off_the_columns(rooms, prompt):
    room = rooms[prompt]
    parts = [k != "baseboard" for k in room.box_kinds]
    boxes = room.boxes[parts]
    lo, hi = boxes[:, 0], boxes[:, 1]
    t = np.linspace(0, 1, 11)
    # points along the edges of each box's footprint, and its top corners
    edge = [np.stack([lo[:, 0] + s * (hi[:, 0] - lo[:, 0]), z], -1) for s in t for z in (lo[:, 2] + 0.002,
                                                                                        hi[:, 2] - 0.002)]
    edge += [np.stack([x, lo[:, 2] + s * (hi[:, 2] - lo[:, 2])], -1) for s in t for x in (lo[:, 0] + 0.002,
                                                                                        hi[:, 0] - 0.002)]
    xz = np.concatenate(edge)
    assert inside_polygon(xz, room.footprint).all()
    for c, r in room.columns:
        assert (np.linalg.norm(xz - c, axis=1) > r).all()
    corners = np.concatenate([lo[:, [0, 2]], hi[:, [0, 2]], np.c_[lo[:, 0], hi[:, 2]], np.c_[hi[:, 0], lo[:, 2]]])
    top = np.tile(hi[:, 1], 4)
    assert (top + 0.1 <= room.ceiling_height(corners) + 1e-9).all()


@pytest.mark.parametrize("prompt", [ATTIC, TRAPEZOID, GABLED, BAY, CURVED])
def test_preset_cameras_stay_inside_and_below_the_ceiling(prompt):
    from text2room.trajectories import list_presets, load_preset

    pos = []
    # our own presets (the original Text2Room's, original/*, were made for its generated scenes, which grow with
    # the inpainter's content: their camera paths leave a room of the synthetic world's size)
    for name in (n for n in list_presets() if not n.startswith("original/")):
        for entry in load_preset(name):
            variants = [entry] + [dataclasses.replace(entry, fn_args={**entry.fn_args, a.arg: a.max})
                                  for a in entry.adaptive if a.max is not None]  # adaptive args at their limit
            for v in variants:
                pos += [np.linalg.inv(v.pose(i, v.n_images))[:3, 3] for i in range(v.n_images)]
    pos = np.array(pos)
    for seed in range(3):
        room = build_room(prompt, seed)
        xz = pos[:, [0, 2]]
        assert room.inside_footprint(xz).all() and room.wall_distance(xz).min() > 0.3
        assert (room.ceiling_height(xz) - pos[:, 1]).min() > 0.3
        assert (pos[:, 1] - room.floor_y).min() > 0.3


def test_room_sampler_keeps_below_a_sloped_ceiling_and_off_columns(rooms):
    from text2room.evaluate import room_free_point_sampler, room_sampler

    for prompt in (ATTIC, TRAPEZOID, GABLED):
        room = rooms[prompt]
        info = room.shell_info()
        pts = room_sampler(info, margin=0.3)(2000, np.random.default_rng(0))
        assert len(pts) == 2000
        assert (pts[:, 1] <= room.ceiling_height(pts[:, [0, 2]]) - 0.3 + 1e-9).all()
        assert (room.wall_distance(pts[:, [0, 2]]) > 0.3).all() and room.inside_footprint(pts[:, [0, 2]]).all()
    # a flat room: the same points as before (no new draws)
    box = build_room("a bedroom with a bed and a wardrobe", 0)
    info = box.shell_info()
    a = room_sampler(info)(500, np.random.default_rng(3))
    b = room_free_point_sampler(box.floor_y, box.ceiling_y, box.footprint)(500, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------------------------------------------------
# Wall straightness
# ---------------------------------------------------------------------------------------------------------

def _moved(room, name: str, by: float) -> Mesh:
    """The room's mesh with plane ``name``'s vertices moved ``by`` metres along its normal."""
    (pl,) = [p for p in room.planes() if p["name"] == name]
    n = np.asarray(pl["normal"])
    v = room.mesh.vertices.astype(np.float64)
    on = np.abs(v @ n - pl["offset"]) < 1e-5
    v[on] += by * n
    return Mesh(v, room.mesh.colors, room.mesh.faces)


@pytest.mark.parametrize("prompt", ["a bedroom with a bed and a wardrobe", ATTIC, GABLED])
def test_wall_straightness_is_zero_for_the_truth_and_the_offset_of_a_moved_wall(prompt):
    from text2room.evaluate import wall_straightness

    room = build_room(prompt, 0)
    planes = room.planes()
    exact = wall_straightness(room.mesh, room.mesh, planes, n_points=60_000)
    assert exact["max_rms"] < 1e-6 and min(exact["n"].values()) > 500
    moved = wall_straightness(_moved(room, "wall_1", 0.05), room.mesh, planes, n_points=60_000)
    assert moved["rms"]["wall_1"] == pytest.approx(0.05, abs=1e-5)
    assert moved["mean"]["wall_1"] == pytest.approx(0.05, abs=1e-5)  # moved into the room: positive
    assert moved["missing"] == []
    others = [v for k, v in moved["rms"].items() if k != "wall_1" and v is not None]
    assert max(others) < 0.01  # only the corner strips (nearer to the next plane than 5 cm) spill over
    ceiling = [p["name"] for p in planes if p["name"].startswith("ceiling")][-1]
    lowered = wall_straightness(_moved(room, ceiling, 0.03), room.mesh, planes, n_points=60_000)
    assert lowered["rms"][ceiling] == pytest.approx(0.03, abs=1e-5)
    # a wall the result lacks (nothing of it within the capture distance) is reported missing, not straight
    (pl,) = [p for p in planes if p["name"] == "wall_1"]
    v = room.mesh.vertices.astype(np.float64)
    on = (np.abs(v @ np.asarray(pl["normal"]) - pl["offset"]) < 1e-5)[room.mesh.faces].all(1)
    without = Mesh(room.mesh.vertices, room.mesh.colors, room.mesh.faces[~on])
    far = wall_straightness(without, room.mesh, planes, n_points=60_000)
    assert far["rms"]["wall_1"] is None and far["missing"] == ["wall_1"] and far["max_rms"] < 1e-6


def test_wall_straightness_undoes_the_scale_about_the_first_camera():
    from text2room.evaluate import wall_straightness

    room = build_room(ATTIC, 0)
    c = np.array([0.0, 0.0, 0.0])
    grown = Mesh(c + 1.25 * (room.mesh.vertices.astype(np.float64) - c), room.mesh.colors, room.mesh.faces)
    raw = wall_straightness(grown, room.mesh, room.planes(), n_points=30_000)
    fixed = wall_straightness(grown, room.mesh, room.planes(), n_points=30_000, scale=0.8, center=c)
    assert fixed["max_rms"] < 1e-5 < raw["median_rms"] or raw["median_rms"] is None


def test_wall_straightness_needs_planes():
    from text2room.evaluate import wall_straightness

    room = build_room(ATTIC, 0)
    with pytest.raises(ValueError, match="no planes"):
        wall_straightness(room.mesh, room.mesh, [])


def test_part_fscores_tell_the_shell_from_the_furniture():
    from text2room.evaluate import part_fscores, shell_faces

    room = build_room("a bedroom with a bed and a wardrobe", 0)
    planes = room.planes()
    on = shell_faces(room.mesh, planes)
    assert 0.3 < on.mean() < 1.0  # the floor, ceiling and walls; the furniture, baseboards and fixtures are not
    exact = part_fscores(room.mesh, room.mesh, planes, n_points=40_000)
    assert exact["shell"]["fscore"] == pytest.approx(1.0) and exact["rest"]["fscore"] == pytest.approx(1.0)
    assert exact["shell"]["area_fraction"] + exact["rest"]["area_fraction"] == pytest.approx(1.0)
    # the furniture 20 cm to the side: the shell is untouched, the rest misses most of its surface
    v = room.mesh.vertices.astype(np.float64)
    rest = np.unique(room.mesh.faces[~on])
    rest = rest[~np.isin(rest, room.mesh.faces[on])]  # (vertices that no shell face shares)
    v[rest, 0] += 0.2
    moved = part_fscores(Mesh(v, room.mesh.colors, room.mesh.faces), room.mesh, planes, n_points=40_000)
    assert moved["shell"]["recall"] > 0.99  # (its precision counts the furniture pushed into a wall)
    assert moved["rest"]["recall"] < 0.8 and moved["rest"]["fscore"] < 0.8  # its top and side faces still overlap)
    # the scale about the first camera is undone before scoring
    c = np.zeros(3)
    grown = Mesh(c + 1.25 * (room.mesh.vertices.astype(np.float64) - c), room.mesh.colors, room.mesh.faces)
    fixed = part_fscores(grown, room.mesh, planes, n_points=40_000, scale=0.8, center=c)
    assert fixed["shell"]["fscore"] == pytest.approx(1.0) and fixed["rest"]["fscore"] == pytest.approx(1.0)


@pytest.mark.slow
def test_fast_generate_of_an_attic_runs_end_to_end_and_eval_reports_the_walls(tmp_path):
    import json

    from text2room.api import generate
    from text2room.evaluate import evaluate_run, format_table

    out = tmp_path / "attic"
    generate("an attic bedroom", out, fast=True, progress=False)
    info = json.loads((out / "run.json").read_text())
    assert len(info["room"]["ceiling_planes"]) == 1 and info["room"]["ceiling_planes"][0][:2] != [0.0, 0.0]
    metrics = evaluate_run(out, n_views=4, clip_model=None, n_points=20_000, resolution=64, save_views=False)
    walls = metrics["geometry"]["walls"]
    assert set(walls["rms"]) == {p["name"] for p in info["room"]["planes"]}
    assert 0 <= walls["median_rms"] <= walls["max_rms"] < 0.6
    assert "walls_fused" in metrics["geometry"]
    assert "geometry.walls.rms.ceiling (m)" in format_table(metrics)
    parts = metrics["geometry"]["parts"]
    assert parts["tau"] == 0.05 and 0 <= parts["shell"]["fscore"] <= 1 and 0 <= parts["rest"]["fscore"] <= 1
    assert parts["shell"]["area_fraction"] + parts["rest"]["area_fraction"] == pytest.approx(1.0)
    assert "geometry.parts.shell.fscore" in format_table(metrics)
