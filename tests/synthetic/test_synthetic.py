"""The synthetic world: procedural GT rooms, the oracle inpainter and the corrupted monocular depth."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, look_at, pose_from_yaw_pitch
from text2room.config import SyntheticConfig
from text2room.method.render import MeshRenderer, RasterRenderer
from text2room.models.ports import DepthEstimator, Inpainter, check_depth, check_inpainted
from text2room.synthetic import (
    FURNITURE_KINDS,
    OracleInpainter,
    SyntheticDepth,
    build_room,
    detect_room_type,
    furniture_in_prompt,
    synthetic_world,
)
from text2room.synthetic.room import TALL_KINDS

BEDROOM = "a bedroom with a bed and a wardrobe"
ALL_KINDS_PROMPT = (
    "a room with a bed, a wardrobe, a couch, a dining table, a chair, a desk, a bookshelf, a lamp, a bathtub, "
    "a shower, a television, a kitchen counter, a toilet, a sink, a fireplace, a nightstand, a rug, a plant, "
    "a fridge, a crib, a dresser, an armchair and a coffee table"
)
K64 = Intrinsics.from_fov(55.0, 64, 64)


def _random_dirs(n, rng):
    d = rng.standard_normal((n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _view(yaw, pitch=-10.0, pos=(0.0, 0.0, 0.0), K=K64):
    return View(K, pose_from_yaw_pitch(np.asarray(pos, float), yaw, pitch))


# ---------------------------------------------------------------------------------------------------------
# Rooms
# ---------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("prompt,seed", [(BEDROOM, 0), (BEDROOM, 1), ("a kitchen", 2), ("an office", 3),
                                         ("an L-shaped living room", 4),
                                         pytest.param(ALL_KINDS_PROMPT, 5, marks=pytest.mark.slow)])
def test_origin_inside_room_with_clearance(prompt, seed):
    room = build_room(prompt, seed)
    origin = np.zeros((1, 2))
    assert room.inside_footprint(origin)[0]
    assert room.wall_distance(origin)[0] >= 1.4
    assert 1.3 <= room.camera_height <= 1.6 and np.isclose(room.floor_y, -room.camera_height)
    assert 2.5 <= room.ceiling_y - room.floor_y <= 2.9
    extent = room.footprint.max(0) - room.footprint.min(0)
    assert (extent >= 3.6).all() and (extent <= 6.0).all()
    assert room.contains(np.zeros((1, 3)))[0]

    # no furniture or fixture inside the clear cylinder; heights below 2 m except wardrobes/shelves (<= 2.2 m)
    parts = np.array([k != "baseboard" for k in room.box_kinds])
    boxes = room.boxes[parts]
    dx = np.maximum(0, np.maximum(boxes[:, 0, 0], -boxes[:, 1, 0]))
    dz = np.maximum(0, np.maximum(boxes[:, 0, 2], -boxes[:, 1, 2]))
    assert np.hypot(dx, dz).min() >= 1.1
    height = boxes[:, 1, 1] - room.floor_y
    tall = np.array([k in TALL_KINDS for k in np.array(room.box_kinds)[parts]])
    assert height[~tall].max() < 2.0
    assert height.max() <= 2.2 + 1e-9


def test_l_shaped_prompt_gives_l_shaped_footprint():
    room = build_room("an L-shaped living room", 0)
    assert len(room.footprint) == 6


def test_room_type_detection():
    assert detect_room_type("a cozy bedroom with a bed") == "bedroom"
    assert detect_room_type("A living room with a couch") == "living room"
    assert detect_room_type("modern kitchen, marble countertops") == "kitchen"
    assert detect_room_type("a bathroom with a tub") == "bathroom"
    assert detect_room_type("a home office") == "office"
    assert detect_room_type("an old library full of books") == "library"
    assert detect_room_type("a baby room with a crib") == "nursery"
    assert detect_room_type("a nursery") == "nursery"
    assert detect_room_type("a room full of sunlight") == "generic"
    assert build_room("a bathroom", 0).room_type == "bathroom"


def test_furniture_words_are_recognised():
    found = furniture_in_prompt(ALL_KINDS_PROMPT)
    assert len(found) >= 12
    assert set(found) == set(FURNITURE_KINDS)
    assert set(furniture_in_prompt("a couch, a television, a furnace, a tub, an oven and a bookcase")) == {
        "sofa", "tv", "fireplace", "bathtub", "counter", "shelf"}
    assert furniture_in_prompt("a table with two chairs") == {"table": 1, "chair": 2}
    assert furniture_in_prompt("a bed room") == {}  # 'bed room' is a room word, not a bed
    assert furniture_in_prompt("a bedside table and a coffee table") == {"nightstand": 1, "coffee_table": 1}


@pytest.mark.slow
def test_named_furniture_is_placed(bedroom):
    assert bedroom.room_type == "bedroom"
    assert sorted(bedroom.furniture) == ["bed", "wardrobe"]
    room = build_room("a living room with a sofa, a coffee table, a lamp and a tv", 3)
    assert sorted(room.furniture) == ["coffee_table", "lamp", "sofa", "tv"]
    big = build_room(ALL_KINDS_PROMPT, 0)
    assert len(set(big.furniture)) >= 12


def test_room_type_defaults_without_furniture_words():
    bath = build_room("a bathroom", 1)
    assert {"bathtub", "sink", "toilet"} <= set(bath.furniture)
    assert "counter" in build_room("a kitchen", 1).furniture
    assert "bed" in build_room("a bedroom", 1).furniture
    assert len(build_room("a room full of sunlight", 1).furniture) >= 2


def test_seeds_change_the_room_and_same_seed_repeats(bedroom):
    again = build_room(BEDROOM, seed=0)
    np.testing.assert_array_equal(again.mesh.vertices, bedroom.mesh.vertices)
    np.testing.assert_array_equal(again.mesh.colors, bedroom.mesh.colors)
    np.testing.assert_array_equal(again.mesh.faces, bedroom.mesh.faces)
    other = build_room(BEDROOM, seed=1)
    assert other.mesh.n_vertices != bedroom.mesh.n_vertices or not np.array_equal(
        other.mesh.vertices, bedroom.mesh.vertices)
    assert other.floor_y != bedroom.floor_y


def test_mesh_is_dense_and_textured(bedroom):
    mesh = bedroom.mesh
    assert 100_000 <= mesh.n_faces <= 600_000
    assert mesh.colors.dtype == np.float32 and mesh.colors.min() >= 0 and mesh.colors.max() <= 1
    lengths = np.linalg.norm(mesh.vertices[mesh.faces[:, 1]] - mesh.vertices[mesh.faces[:, 0]], axis=1)
    assert np.median(lengths) < 0.06
    floor = np.abs(mesh.vertices[:, 1] - bedroom.floor_y) < 1e-5
    assert mesh.colors[floor].std(0).max() > 0.03  # a pattern, not a flat colour


def test_shell_is_closed_and_faces_point_into_the_room(bedroom, bedroom_gt):
    rng = np.random.default_rng(0)
    lr = build_room("an L-shaped living room", 0)
    for room, renderer in ((bedroom, bedroom_gt.renderer), (lr, MeshRenderer(lr.mesh))):
        dirs = _random_dirs(2000, rng)
        hit = renderer.cast(np.zeros_like(dirs), dirs)
        assert np.isfinite(hit["t_hit"]).all() and (hit["primitive_ids"] >= 0).all()
        normals = room.mesh.face_normals()[hit["primitive_ids"]]
        assert ((normals * dirs).sum(1) < 0).all()


def test_furniture_boxes_are_closed_with_outward_normals():
    import trimesh

    from text2room.synthetic.geometry import _Geometry

    geo = _Geometry(cell=0.04, seed=0)
    lo, hi = np.array([0.1, -1.2, 0.3]), np.array([0.23, -0.4, 1.0])
    geo.box(lo, hi, "wood", (0.5, 0.4, 0.3), pid=1)
    mesh = geo.build()
    assert mesh.n_faces > 12  # subdivided
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)  # merges the faces' shared edge vertices
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume == pytest.approx(np.prod(hi - lo), rel=1e-4)  # > 0: normals point outward


def test_furniture_is_closed_seen_from_outside(bedroom, bedroom_gt):
    # rays from the room's free space hit furniture on faces that point back at them
    pts = bedroom.sample_free_points(200, np.random.default_rng(2), margin=0.2)
    rng = np.random.default_rng(3)
    dirs = _random_dirs(len(pts), rng)
    hit = bedroom_gt.renderer.cast(pts, dirs)
    assert (hit["primitive_ids"] >= 0).all()
    normals = bedroom.mesh.face_normals()[hit["primitive_ids"]]
    assert ((normals * dirs).sum(1) < 0).all()


@pytest.mark.parametrize("prompt,seed", [(BEDROOM, 0), ("an L-shaped living room with a sofa and a tv", 1)])
def test_no_face_faces_the_shell_from_touching_distance(prompt, seed):
    # the ground truth is the union of the solids' surface: a part's face resting on the floor or flush
    # against a wall (a wardrobe's back, a plinth's bottom) is hidden, so every face looks into the room
    from text2room.synthetic.room import HIDDEN_TOLERANCE

    room = build_room(prompt, seed)
    m = room.mesh
    ahead = (m.vertices[m.faces] + HIDDEN_TOLERANCE * m.face_normals()[:, None]).reshape(-1, 3)
    inside = room.inside_footprint(ahead[:, [0, 2]]) & (ahead[:, 1] > room.floor_y) & (ahead[:, 1] < room.ceiling_y)
    v = m.vertices[m.faces].reshape(-1, 3)
    on_shell = (np.isclose(v[:, 1], room.floor_y) | np.isclose(v[:, 1], room.ceiling_y)
                | (room.wall_distance(v[:, [0, 2]]) < 1e-6)).reshape(-1, 3).all(1)
    assert 0.5 < on_shell.mean() < 0.95
    facing_shell = ~on_shell & ~inside.reshape(-1, 3).any(1)  # a part's face whose corners, a tolerance ahead, are out
    assert not facing_shell.any(), f"{facing_shell.sum()} faces face the shell at touching distance"


def test_hidden_faces_against_the_shell_are_culled_analytically():
    # a 0.5 x 0.5 x 0.3 m box standing on the floor 5 mm off a wall: its back and bottom go (and the wall
    # and floor behind it), its front, top and two sides stay
    from text2room.synthetic.geometry import _cull_hidden_faces, _Geometry

    geo = _Geometry(cell=0.05, seed=0)
    geo.grid([0, 0, 0], [0, 0, 1], [1, 0, 0], np.linspace(0, 2, 41), np.linspace(-1, 1, 41), "paint",
             c1=(1, 1, 1), pid=1)
    geo.grid([-1, 0, 0], [1, 0, 0], [0, 1, 0], np.linspace(0, 2, 41), np.linspace(0, 2, 41), "paint",
             c1=(1, 1, 1), pid=3)
    lo, hi = np.array([-0.25, 0.0, 0.005]), np.array([0.25, 0.5, 0.305])
    geo.box(lo, hi, "wood", (0.5, 0.4, 0.3), pid=10)
    mesh = geo.build()
    footprint = np.array([[-1.0, 0.0], [1.0, 0.0], [1.0, 2.0], [-1.0, 2.0]])
    out = _cull_hidden_faces(mesh, geo.face_pid, [np.stack([lo, hi])], [10], shell=(footprint, 0.0, 2.0))
    tri = out.vertices[out.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    c, n = tri.mean(1), out.face_normals()

    def face_area(axis, sign, at):  # area of the faces in the plane x[axis] = at with normal sign * e_axis
        return area[np.isclose(n[:, axis], sign) & np.isclose(c[:, axis], at)].sum()

    assert face_area(2, -1, lo[2]) == 0 and face_area(1, -1, lo[1]) == 0  # back, bottom
    assert face_area(2, 1, hi[2]) == pytest.approx(0.25) and face_area(1, 1, hi[1]) == pytest.approx(0.15)
    assert face_area(0, 1, hi[0]) == pytest.approx(0.15) and face_area(0, -1, lo[0]) == pytest.approx(0.15)
    # what is left of floor and wall: all but their 5 cm cells wholly behind the box (floor z in [0.05, 0.3])
    assert area.sum() == pytest.approx(4.0 - 0.5 * 0.25 + 4.0 - 0.5 * 0.5 + 0.25 + 3 * 0.15)


def test_hidden_faces_are_those_whose_corners_all_lie_in_another_parts_box():
    """The cull tests box by box over the faces sorted by their minimum x: it must hide exactly the faces that
    the plain test, every corner against every box, hides (random faces and boxes, corners on the boxes' bounds
    and a tolerance's width off them included)."""
    from text2room.mesh import Mesh
    from text2room.synthetic.geometry import HIDDEN_TOLERANCE, _cull_hidden_faces

    rng = np.random.default_rng(0)
    lo = rng.uniform(-2, 2, (40, 3)).round(1)  # boxes that overlap, their bounds on a 10 cm grid
    boxes = [np.stack([a, a + rng.uniform(0.1, 1.5, 3).round(1)]) for a in lo]
    pids = list(rng.integers(1, 8, len(boxes)))
    near = np.stack(boxes)[np.repeat(rng.integers(0, len(boxes), 4000), 3)]  # a face's corners near one box
    corners = rng.uniform(near[:, 0] - 0.05, near[:, 1] + 0.05)
    snap = rng.random(corners.shape) < 0.3  # coordinates on a box bound, or a tolerance off it
    bound = np.where(rng.random(corners.shape) < 0.5, near[:, 0], near[:, 1])
    off = rng.choice([0.0, HIDDEN_TOLERANCE, -HIDDEN_TOLERANCE, 1e-6, -1e-6], corners.shape)
    corners = np.where(snap, bound + off, corners)
    faces = np.arange(12000).reshape(4000, 3)
    mesh = Mesh(corners.astype(np.float32), np.zeros_like(corners, np.float32), faces)
    face_pid = rng.integers(1, 8, len(faces))
    _, kept = _cull_hidden_faces(mesh, face_pid, boxes, pids, return_kept=True)

    tri = mesh.vertices[mesh.faces][:, :, None, :]
    normals = mesh.face_normals()
    tol = np.where(face_pid <= 3, HIDDEN_TOLERANCE, 0.0)[:, None] * np.eye(3)[np.abs(normals).argmax(1)]
    B, e = np.stack(boxes), tol[:, None, None, :]
    inside = ((tri > B[None, None, :, 0] - e - 1e-6) & (tri < B[None, None, :, 1] + e + 1e-6)).all(-1).all(1)
    want = (inside & (face_pid[:, None] != np.asarray(pids)[None, :])).any(1)
    assert 50 < want.sum() < len(faces) - 50  # the case is not trivial
    np.testing.assert_array_equal(~kept, want)


def test_colour_words_colour_the_walls():
    room = build_room("a bedroom with blue walls and a bed", 0)
    v = room.mesh.vertices
    on_wall = ((room.wall_distance(v[:, [0, 2]]) < 1e-4) & (v[:, 1] > room.floor_y + 0.3)
               & (v[:, 1] < room.ceiling_y - 0.2))
    mean = room.mesh.colors[on_wall].mean(0)
    assert mean[2] > mean[0] + 0.15


def test_contains_and_free_point_sampling(bedroom, bedroom_gt):
    assert bedroom.contains(np.zeros((1, 3)))[0]
    lo, hi = bedroom.bounds
    outside = np.array([[hi[0] + 0.5, 0, 0], [0, bedroom.floor_y - 0.1, 0], [0, bedroom.ceiling_y + 0.1, 0]])
    assert not bedroom.contains(outside).any()
    in_furniture = bedroom.boxes[[k == "bed" for k in bedroom.box_kinds]].mean(1)
    assert not bedroom.contains(in_furniture).any()
    pts = bedroom.sample_free_points(300, np.random.default_rng(0), margin=0.3)
    assert pts.shape == (300, 3)
    assert bedroom.contains(pts, margin=0.3).all()
    assert bedroom_gt.renderer.distance_to_surface(pts).min() >= 0.3 - 1e-3
    again = bedroom.sample_free_points(300, np.random.default_rng(0), margin=0.3)
    np.testing.assert_array_equal(pts, again)




# ---------------------------------------------------------------------------------------------------------
# Oracle inpainter
# ---------------------------------------------------------------------------------------------------------

def test_oracle_inpainter_keeps_unmasked_pixels_and_fills_with_gt(bedroom, bedroom_gt):
    inpainter = OracleInpainter(bedroom, bedroom_gt)
    assert isinstance(inpainter, Inpainter)
    view = _view(30.0)
    rng = np.random.default_rng(0)
    image = rng.random((64, 64, 3)).astype(np.float32)
    mask = np.zeros((64, 64), bool)
    mask[10:40, 20:50] = True
    out = inpainter.inpaint(image, mask, "a bedroom", "blurry", view)
    assert out.dtype == np.float32 and out.shape == image.shape
    np.testing.assert_array_equal(out[~mask], image[~mask])
    ref = RasterRenderer(bedroom.mesh).render(view).rgb  # the GT renderer's (the ray caster's up to ties)
    np.testing.assert_array_equal(out[mask], ref[mask])
    full = inpainter.inpaint(np.zeros_like(image), np.ones((64, 64), bool), "a bedroom", "", view)
    np.testing.assert_array_equal(full, ref)
    ray = MeshRenderer(bedroom.mesh).render(view).rgb
    assert np.mean(np.abs(full - ray).max(-1) < 1e-5) > 0.995
    check_inpainted(full, image)


def test_oracle_inpainter_renders_at_the_image_resolution(bedroom, bedroom_gt):
    inpainter = OracleInpainter(bedroom, bedroom_gt)
    view = View(Intrinsics.from_fov(55.0, 128, 128), pose_from_yaw_pitch(np.zeros(3), 100.0, 0.0))
    out = inpainter.inpaint(np.zeros((32, 32, 3), np.float32), np.ones((32, 32), bool), "", "", view)
    ref = RasterRenderer(bedroom.mesh).render(View(K64.scaled(32, 32), view.world_to_camera)).rgb
    np.testing.assert_array_equal(out, ref)


# ---------------------------------------------------------------------------------------------------------
# Synthetic depth
# ---------------------------------------------------------------------------------------------------------

def _gt_depth(room, view):
    return RasterRenderer(room.mesh).render(view).depth


def test_depth_with_severity_zero_is_the_gt(bedroom, bedroom_gt):
    cfg = SyntheticConfig(severity=0.0)
    depth = SyntheticDepth(bedroom, cfg, seed=3, renderer=bedroom_gt)
    assert isinstance(depth, DepthEstimator)
    image = np.zeros((64, 64, 3), np.float32)
    for k, yaw in enumerate((0.0, 80.0, 200.0)):
        view = _view(yaw)
        ref = _gt_depth(bedroom, view)
        known = np.zeros((64, 64), np.float32)
        if k:  # the image shows existing geometry (here: the true one) on its left half
            known[:, :32] = ref[:, :32]
        out = depth.predict(image, view, known)
        assert out.dtype == np.float32
        np.testing.assert_array_equal(out, ref)


def test_depth_follows_what_the_image_shows(bedroom, bedroom_gt):
    # mild profile: where the image shows the existing mesh (known depth), the model sees that surface, not
    # the truth (the realistic profile's rule is tested in test_depth_profiles.py)
    cfg = SyntheticConfig(profile="mild", severity=0.0)
    depth = SyntheticDepth(bedroom, cfg, seed=0, renderer=bedroom_gt)
    image = np.zeros((64, 64, 3), np.float32)
    depth.predict(image, _view(0.0), np.zeros((64, 64)))
    known = np.zeros((64, 64), np.float32)
    known[:, :20] = 1.234
    out = depth.predict(image, _view(0.0), known)
    np.testing.assert_allclose(out[:, :20], 1.234, rtol=1e-6)
    np.testing.assert_array_equal(out[:, 20:], _gt_depth(bedroom, _view(0.0))[:, 20:])


def test_first_frame_has_an_absolute_scale_error(bedroom, bedroom_gt):
    cfg = SyntheticConfig(profile="mild").resolved()
    image = np.zeros((64, 64, 3), np.float32)
    view = _view(45.0)
    ref = _gt_depth(bedroom, view).astype(np.float64)
    signs = set()
    for seed in range(6):
        out = SyntheticDepth(bedroom, cfg, seed=seed, renderer=bedroom_gt).predict(image, view, np.zeros((64, 64)))
        ratio = float(np.median(out / ref))
        assert abs(ratio - 1.0) > 0.05  # the scale is off ...
        assert abs(abs(ratio - 1.0) - cfg.first_frame_scale_error) < 0.03  # ... by about 10 %
        signs.add(np.sign(ratio - 1.0))
    assert signs == {-1.0, 1.0}


def _disparity_fit_error(pred, ref):
    A = np.stack([1.0 / pred.ravel(), np.ones(pred.size)], 1)
    coef, *_ = np.linalg.lstsq(A, 1.0 / ref.ravel(), rcond=None)
    fitted = 1.0 / (A @ coef)
    return float(np.median(np.abs(fitted / ref.ravel() - 1.0)))


def test_later_frames_need_a_disparity_alignment(bedroom, bedroom_gt):
    depth = SyntheticDepth(bedroom, SyntheticConfig(profile="mild"), seed=0, renderer=bedroom_gt)
    image = np.zeros((64, 64, 3), np.float32)
    depth.predict(image, _view(0.0), np.zeros((64, 64)))
    raw, fitted = [], []
    for yaw in (60.0, 130.0, 210.0, 290.0):
        view = _view(yaw, pos=(0.2, 0.1, -0.3))
        ref = _gt_depth(bedroom, view).astype(np.float64)
        known = np.zeros((64, 64))
        known[:, :16] = ref[:, :16] * depth.first_frame_scale  # existing geometry in the model's units
        out = depth.predict(image, view, known).astype(np.float64)
        assert np.isfinite(out).all() and (out > 0).all()
        raw.append(float(np.median(np.abs(out / ref - 1.0))))
        fitted.append(_disparity_fit_error(out, ref))
    assert np.mean(raw) > 0.05  # not explainable by the identity
    assert np.mean(fitted) < 0.02 and max(fitted) < 0.03  # a scale/shift in disparity explains most of it
    assert np.mean(fitted) < 0.3 * np.mean(raw)


def test_depth_is_deterministic_per_seed_and_call(bedroom, bedroom_gt):
    image = np.zeros((64, 64, 3), np.float32)
    views = [_view(10.0), _view(100.0)]
    known = [np.zeros((64, 64)), np.ones((64, 64))]

    def run(seed):
        d = SyntheticDepth(bedroom, SyntheticConfig(), seed=seed, renderer=bedroom_gt)
        return [d.predict(image, v, k) for v, k in zip(views, known, strict=True)]

    a, b, c = run(5), run(5), run(6)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[1], c[1])


def test_depth_stays_positive_and_finite_outside_the_room(bedroom, bedroom_gt):
    cfg = dataclasses.replace(SyntheticConfig(), severity=3.0)
    depth = SyntheticDepth(bedroom, cfg, seed=1, renderer=bedroom_gt)
    lo, hi = bedroom.bounds
    outside = np.array([hi[0] + 3.0, 0.0, 0.0])
    views = [View(K64, look_at(outside, np.zeros(3))), View(K64, look_at(outside, outside + [1.0, 0, 0])),
             _view(0.0, pitch=-80.0), _view(0.0, pitch=80.0)]
    image = np.zeros((64, 64, 3), np.float32)
    for k, view in enumerate(views):
        out = depth.predict(image, view, np.zeros((64, 64)) if k == 0 else np.ones((64, 64)))
        check_depth(out, (64, 64))


def test_synthetic_world_shares_one_renderer():
    room, inpainter, depth = synthetic_world("a kitchen", SyntheticConfig(), seed=0)
    assert inpainter.gt is depth.gt and room.room_type == "kitchen"


def test_the_world_takes_the_first_frames_scale(bedroom, bedroom_gt):
    """What the oracle paints and the depth it predicts at a moved camera are those of the GT room scaled by
    the first frame's scale about the first camera: the scene the first frame committed to."""
    from text2room.mesh import Mesh

    depth = SyntheticDepth(bedroom, SyntheticConfig(profile="mild"), seed=0, renderer=bedroom_gt)
    s = depth.first_frame_scale
    assert abs(s - 1.0) > 0.05
    c0 = np.array([0.1, 0.0, -0.2])
    image = np.zeros((64, 64, 3), np.float32)
    first = depth.predict(image, _view(30.0, pos=c0), np.zeros((64, 64)))
    np.testing.assert_allclose(depth.frame.anchor, c0, atol=1e-12)
    # the first frame sees the scaled room: its depth is the GT's times s (up to the warp, smear, noise)
    assert abs(np.median(first / _gt_depth(bedroom, _view(30.0, pos=c0))) - s) < 0.02
    scaled = Mesh(c0 + s * (bedroom.mesh.vertices - c0), bedroom.mesh.colors, bedroom.mesh.faces)
    oracle = OracleInpainter(bedroom, bedroom_gt, frame=depth.frame)
    moved = _view(100.0, pitch=5.0, pos=(0.6, 0.2, 0.4))
    want = MeshRenderer(scaled).render(moved)
    ok = ~want.mask
    # the GT camera that sees the same picture in the GT room
    got = bedroom_gt.render(depth.frame.gt_view(moved))
    np.testing.assert_allclose(got.depth[ok] * s, want.depth[ok], rtol=1e-4)
    painted = oracle.inpaint(image, np.ones((64, 64), bool), "", "", moved)
    assert np.mean(np.abs(painted[ok] - want.rgb[ok]) < 1e-4) > 0.98  # same texture cells (but for ties)
    # the depth model predicts the picture's depth (GT metres); with severity 0 it is exact
    exact = SyntheticDepth(bedroom, SyntheticConfig(severity=0.0), seed=0, renderer=bedroom_gt, anchor=c0)
    exact.frame.scale = s
    out = exact.predict(image, moved, np.zeros((64, 64)))
    np.testing.assert_allclose(out[ok] * s, want.depth[ok], rtol=1e-4)


def test_world_frame_is_the_identity_before_the_first_frame():
    from text2room.synthetic import WorldFrame

    view = _view(10.0, pos=(0.3, 0.0, 0.1))
    np.testing.assert_array_equal(WorldFrame(1.1).gt_view(view).world_to_camera, view.world_to_camera)
    at_anchor = WorldFrame(1.1, view.center).gt_view(view)
    np.testing.assert_allclose(at_anchor.world_to_camera, view.world_to_camera, atol=1e-12)
    moved = WorldFrame(0.5, np.zeros(3)).gt_view(view)
    np.testing.assert_allclose(moved.center, 2.0 * view.center)
    np.testing.assert_allclose(moved.world_to_camera[:3, :3], view.world_to_camera[:3, :3])


def test_a_run_with_only_the_first_frames_scale_error_is_exact_up_to_that_scale():
    """The first frame's scale error alone must cost nothing but the scale: the mesh is the ground truth
    scaled about the first camera (before the world took the first frame's scale, moving cameras saw
    painted content with the wrong parallax and the geometry doubled up)."""
    import text2room
    from text2room.config import default_config, update
    from text2room.evaluate import geometry_metrics

    cfg = update(default_config(), {
        "camera": {"width": 64, "height": 64},
        "trajectory": {"n_images": 3, "max_trajectories": 4},
        "completion": {"enabled": False}, "postprocess": {"poisson": False},
        "output": {"save_frames": False, "texture_size": 256},
        "synthetic": {"smear_pixels": 0.0, "noise": 0.0, "warp_amplitude": 0.0, "scale_range": 0.0,
                      "shift_range": 0.0, "warp_multiscale": 0.0, "object_offset": 0.0, "smear_fraction": 0.0},
    })
    room, inpainter, depth = synthetic_world(BEDROOM, cfg.synthetic, seed=0)
    assert abs(depth.first_frame_scale - 1.0) > 0.05
    res = text2room.generate(BEDROOM, None, config=cfg, trajectory="bedroom", inpainter=inpainter,
                             depth_estimator=depth, progress=False)
    assert res.n_frames >= 10
    mesh = res.mesh
    c0 = depth.frame.anchor
    g = geometry_metrics(mesh, room.mesh, n_points=20_000, center=c0)
    assert g["scale"] == pytest.approx(1.0 / depth.first_frame_scale, rel=0.005)
    assert g["precision@0.05_scaled"] > 0.99 and g["accuracy_scaled"] < 0.01
