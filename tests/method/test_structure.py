"""World-frame structure priors (method.structure): plane detection, the smooth deformation, the off switch."""
import json

import numpy as np
import pytest

from text2room.config import StructureConfig, default_config, update
from text2room.mesh import Mesh
from text2room.method.structure import (
    Plane,
    StructureStage,
    capture_sheet,
    correct_frame,
    detect_planes,
    plane_targets,
    smoothed_normals,
    vertex_normals,
)
from text2room.run.pipeline import PipelineState


def patch(origin, a, b, step=0.05, bend=None):
    """A grid-triangulated parallelogram origin + s a + t b (s, t in [0, 1]) whose right-hand normal is a x b;
    ``bend(s, t) -> (.., 3)`` adds an offset to each vertex."""
    a, b, o = (np.asarray(x, np.float64) for x in (a, b, origin))
    ns, nt = int(np.ceil(np.linalg.norm(a) / step)) + 1, int(np.ceil(np.linalg.norm(b) / step)) + 1
    s, t = np.meshgrid(np.linspace(0, 1, ns), np.linspace(0, 1, nt), indexing="ij")
    v = o + s[..., None] * a + t[..., None] * b
    if bend is not None:
        v = v + bend(s, t)
    idx = np.arange(ns * nt).reshape(ns, nt)
    q = np.c_[idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()]
    faces = np.concatenate([q[:, [0, 1, 2]], q[:, [1, 3, 2]]])
    return v.reshape(-1, 3), faces


def join(parts):
    vs, fs, n = [], [], 0
    for v, f in parts:
        vs.append(v)
        fs.append(f + n)
        n += len(v)
    v = np.concatenate(vs).astype(np.float32)
    return Mesh(v, np.full((len(v), 3), 0.5, np.float32), np.concatenate(fs).astype(np.int32))


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


# a room 4 m x 5 m: floor y = 0; walls x = 0 and z = 0 and z = 5 (axis-aligned); a wall at 70 degrees to the
# x axis (not a right angle), and an attic ceiling sloped by atan(0.4) = 21.8 degrees. Normals into the room.
SLANT = unit([-np.sin(np.radians(70)), 0.0, -np.cos(np.radians(70))])


def room_parts():
    return [
        patch([0, 0, 0], [0, 0, 5], [4, 0, 0]),                    # floor, normal +y
        patch([0, 0, 0], [0, 2.5, 0], [0, 0, 5]),                  # wall x = 0, normal +x
        patch([0, 0, 0], [4, 0, 0], [0, 2.5, 0]),                  # wall z = 0, normal +z
        patch([0, 0, 5], [0, 2.5, 0], [4, 0, 0]),                  # wall z = 5, normal -z
        patch([4, 0, 0], 5 * np.cross([0, 1, 0], SLANT), [0, 2.5, 0]),  # slanted wall through (4, 0, 0)
        patch([0, 3.0, 0], [4, -1.6, 0], [0, 0, 5]),               # attic ceiling y = 3 - 0.4 x, normal down
    ]


TRUE = [(unit([0, 1, 0]), 0.0), (unit([1, 0, 0]), 0.0), (unit([0, 0, 1]), 0.0), (unit([0, 0, -1]), -5.0),
        (SLANT, float(SLANT @ [4, 0, 0])), (unit([-0.4, -1, 0]), float(unit([-0.4, -1, 0]) @ [0, 3, 0]))]


def test_the_patches_face_into_the_room():
    m = join(room_parts())
    n = vertex_normals(m.vertices, m.faces)
    center = np.array([2.0, 1.2, 2.5])
    assert ((n * (center - m.vertices)).sum(1) > 0).mean() > 0.99


def test_the_kernels_give_the_floats_of_the_plain_array_versions():
    # vertex normals: np.add.at of the cross products over corner 0, 1, then 2; the field: the trilinear sum over
    # _trilinear's corners. Equal, not close: a mesh correction made faster must bend the mesh by the same floats.
    from text2room.method.structure import Displacement
    from text2room.method.structure.deform import _trilinear

    rng = np.random.default_rng(3)
    V = rng.normal(size=(400, 3)).astype(np.float32)
    F = rng.integers(0, 380, size=(900, 3))  # vertices 380..399 belong to no face
    W = V.astype(np.float64)
    cross = np.cross(W[F[:, 1]] - W[F[:, 0]], W[F[:, 2]] - W[F[:, 0]])
    acc = np.zeros((len(V), 3))
    for c in range(3):
        np.add.at(acc, F[:, c], cross)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    want = np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)
    got = vertex_normals(V, F)
    assert np.array_equal(got, want) and not got[380:].any()
    # a fused mesh's slots, dead ones included: only the live faces count, and their corners are marked used
    alive = rng.random(len(F)) < 0.7
    used = np.zeros(len(V), bool)
    got = vertex_normals(V, F.astype(np.int32), alive, used)
    assert np.array_equal(got, vertex_normals(V.astype(np.float64), F[alive]))
    assert np.array_equal(used, np.isin(np.arange(len(V)), F[alive])) and (~used).sum() > 20
    from text2room.method.structure._kernels import kernels

    bounds = kernels().masked_bounds(V, used)  # of the used vertices only
    assert np.array_equal(bounds, np.stack([V[used].min(0), V[used].max(0)]).astype(np.float64))
    far = V.copy()
    far[395] = 9.0  # a vertex of no face, far off: not in the bounds
    assert not used[395] and np.array_equal(kernels().masked_bounds(far, used), bounds)
    shape = np.array([4, 3, 5])
    field = Displacement(np.array([-1.0, -0.5, -2.0]), 0.7, shape, rng.normal(size=(60, 3)))
    P = rng.uniform(-3, 3, size=(5000, 3))  # many beyond the grid: clamped at its border
    idx, w = _trilinear(P, field.origin, field.step, shape)
    assert np.array_equal(field(P), (field.nodes[idx] * w[..., None]).sum(1))
    # applied in place to a float32 mesh (one parallel pass): the floats of V += field(V).astype(float32)
    V32 = P.astype(np.float32)
    want_v = V32 + field(V32.astype(np.float64)).astype(np.float32)
    moved = field.apply(V32)
    assert np.array_equal(V32, want_v)
    assert np.array_equal(moved, np.linalg.norm(field(P.astype(np.float32).astype(np.float64)), axis=1))
    # at a node, the node's own displacement; an affine field is reproduced exactly inside the grid
    node = field.origin + field.step * np.array([2, 1, 3])
    np.testing.assert_allclose(field(node[None])[0], field.nodes[(2 * 3 + 1) * 5 + 3], atol=1e-12)
    g = np.stack(np.meshgrid(*[np.arange(k) for k in shape], indexing="ij"), -1).reshape(-1, 3)
    A = rng.normal(size=(3, 3))
    affine = Displacement(field.origin, field.step, shape, (field.origin + field.step * g) @ A.T)
    inside = rng.uniform(field.origin, field.origin + field.step * (shape - 1), size=(200, 3))
    np.testing.assert_allclose(affine(inside), inside @ A.T, atol=1e-9)


def test_planes_of_a_room_with_a_slanted_wall_and_an_attic_ceiling_are_recovered():
    m = join(room_parts())
    rng = np.random.default_rng(1)
    v = m.vertices + rng.normal(0, 0.003, m.vertices.shape).astype(np.float32)  # a little noise
    planes = detect_planes(v, vertex_normals(v, m.faces), StructureConfig())
    assert len(planes) == len(TRUE)  # no spurious plane
    for n_true, d_true in TRUE:
        angles = [np.degrees(np.arccos(np.clip(p.normal @ n_true, -1, 1))) for p in planes]
        best = planes[int(np.argmin(angles))]
        assert min(angles) < 1.0
        assert abs(best.offset - d_true) < 0.01


def test_a_door_proud_of_its_wall_is_a_step_and_a_bend_is_not():
    """A 4 m x 2.5 m wall (z = 0) at 2 cm spacing, 3 mm of noise (a nearly right mesh), and a door 1 m x 2 m
    standing 3.8 cm proud of it: with the fixed tolerance (``max_jump`` 8 cm between neighbouring cells) the
    wall's sheet takes the door in; with ``step_sigmas`` 4 (a cell must lie where the sheet's trend puts it, within
    4 times the sheet's own second differences, at least 2.5 cm) it keeps the wall and leaves the door out. A wall
    bowed by 20 cm along its length with 1.5 cm of noise (the realistic profile's bend) is captured whole
    either way."""
    rng = np.random.default_rng(0)
    door = lambda s, t: (np.abs(s * 4 - 2) < 0.5) & (t * 2.5 < 2)  # noqa: E731
    v, f = patch([0, 0, 0], [4, 0, 0], [0, 2.5, 0], step=0.02,
                 bend=lambda s, t: np.stack([0 * s, 0 * s, 0.038 * door(s, t)], -1))
    v = v.copy()
    v[:, 2] += rng.normal(0, 0.003, len(v))
    m = join([(v, f)])
    P = m.vertices.astype(np.float64)
    N = smoothed_normals(P, vertex_normals(m.vertices, m.faces), 16)
    wall = Plane(np.array([0.0, 0.0, 1.0]), 0.0)
    on_door = (np.abs(P[:, 0] - 2) < 0.45) & (P[:, 1] < 1.95)
    on_wall = (np.abs(P[:, 0] - 2) > 0.55) | (P[:, 1] > 2.05)
    for sigmas, door_in in ((0.0, True), (4.0, False)):
        sheet = np.zeros(len(P), bool)
        sheet[capture_sheet(P, N, wall, StructureConfig(step_sigmas=sigmas))] = True
        assert sheet[on_wall].mean() > 0.95
        assert (sheet[on_door].mean() > 0.9) if door_in else (sheet[on_door].mean() < 0.1)
    bowed, fb = patch([0, 0, 0], [4, 0, 0], [0, 2.5, 0], step=0.02,
                      bend=lambda s, t: np.stack([0 * s, 0 * s, 0.2 * np.sin(np.pi * s)], -1))
    bowed = bowed.copy()
    bowed[:, 2] += rng.normal(0, 0.015, len(bowed))
    mb = join([(bowed, fb)])
    Pb = mb.vertices.astype(np.float64)
    Nb = smoothed_normals(Pb, vertex_normals(mb.vertices, mb.faces), 16)
    for sigmas in (0.0, 4.0):
        assert len(capture_sheet(Pb, Nb, wall, StructureConfig(step_sigmas=sigmas))) > 0.95 * len(Pb)


def test_a_floor_crumpled_at_the_scale_of_a_pixel_is_captured_by_its_neighbourhoods_normals():
    """A 4 m x 4 m floor at 2 cm spacing with 1.5 cm of per-vertex height noise (a 512 px frame's pixel-scale
    noise over its footprint): its own vertex normals tilt by 26 degrees at the median, so more than half fall
    outside ``normal_deg`` (25) and the floor's sheet keeps less than 60 % of its vertices (``normal_neighbours`` 1);
    the neighbourhood's mean normal (16) is the floor's, and the sheet keeps them all."""
    rng = np.random.default_rng(0)
    v, f = patch([0, 0, 0], [0, 0, 4], [4, 0, 0], step=0.02)
    v = v.copy()
    v[:, 1] += rng.normal(0, 0.015, len(v))
    m = join([(v, f)])
    P, N = m.vertices.astype(np.float64), vertex_normals(m.vertices, m.faces)
    floor = Plane(np.array([0.0, 1.0, 0.0]), 0.0)
    assert smoothed_normals(P, N, 1) is N
    own = capture_sheet(P, N, floor, StructureConfig(normal_neighbours=1))
    Ns = smoothed_normals(P, N, 16)
    assert np.percentile(Ns[:, 1], 10) > np.cos(np.radians(12))
    mean = capture_sheet(P, Ns, floor, StructureConfig(normal_neighbours=16))
    assert len(own) < 0.6 * len(P) and len(mean) > 0.99 * len(P)
    (plane,) = detect_planes(P, N, StructureConfig(normal_neighbours=16))
    assert plane.normal @ [0, 1, 0] > np.cos(np.radians(0.5)) and abs(plane.offset) < 0.005
    # a clean plane's normals are its own
    flat, ff = patch([0, 0, 0], [0, 0, 2], [2, 0, 0], step=0.05)
    fm = join([(flat, ff)])
    Nf = vertex_normals(fm.vertices, fm.faces)
    np.testing.assert_allclose(smoothed_normals(fm.vertices.astype(np.float64), Nf, 16), Nf, atol=1e-6)


def test_nothing_planar_is_no_structure():
    """A sphere of radius 1 m (a round room): no plane has the support (within the
    normal window of 25 degrees a cap of it is 0.55 m^2 < min_area), nothing moves. (A curved wall of a radius
    of several metres is indistinguishable from a bent plane.)"""
    u, w = np.meshgrid(np.linspace(0, np.pi, 60), np.linspace(0, 2 * np.pi, 120), indexing="ij")
    v = 1.0 * np.stack([np.sin(u) * np.cos(w), np.cos(u), np.sin(u) * np.sin(w)], -1).reshape(-1, 3)
    idx = np.arange(60 * 120).reshape(60, 120)
    q = np.c_[idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel()]
    faces = np.concatenate([q[:, [0, 2, 1]], q[:, [1, 2, 3]]])
    m = Mesh(v.astype(np.float32), np.full((len(v), 3), 0.5, np.float32), faces.astype(np.int32))
    state = PipelineState(m)
    figures = StructureStage(StructureConfig(enabled=True)).after_trajectory(state)
    assert figures["planes"] == 0
    np.testing.assert_array_equal(state.fused.view().vertices, m.vertices)


def rms_to_best_plane(p):
    c = p.mean(0)
    _, s, _ = np.linalg.svd(p - c, full_matrices=False)
    return float(s[-1] / np.sqrt(len(p)))


def test_a_smoothly_bent_wall_is_made_planar_and_weights_are_kept():
    bend = 0.2  # metres: the wall x = 0 bows into the room by up to 20 cm along z
    parts = room_parts()
    parts[1] = patch([0, 0, 0], [0, 2.5, 0], [0, 0, 5],
                     bend=lambda s, t: np.stack([bend * np.sin(np.pi * t), 0 * s, 0 * s], -1))
    m = join(parts)
    n_wall = len(parts[1][0])
    start = len(parts[0][0])
    weights = np.linspace(0.0, 5.0, m.n_vertices)
    state = PipelineState(m, weights=weights)
    before = rms_to_best_plane(m.vertices[start:start + n_wall].astype(np.float64))
    figures = StructureStage(StructureConfig(enabled=True)).after_trajectory(state)
    after_v = state.fused.view().vertices
    after = rms_to_best_plane(after_v[start:start + n_wall].astype(np.float64))
    assert figures["planes"] >= 6
    assert before > 0.06
    assert after < 0.25 * before
    np.testing.assert_array_equal(state.weights, weights)  # consensus votes kept
    np.testing.assert_array_equal(state.fused.live_faces(), m.faces)  # only vertices move


def test_a_flat_scene_is_left_unchanged():
    m = join(room_parts())
    state = PipelineState(m)
    StructureStage(StructureConfig(enabled=True)).after_trajectory(state)
    moved = np.linalg.norm(state.fused.view().vertices - m.vertices, axis=1)
    assert moved.max() < 0.005


def test_disabled_the_stage_is_never_called(monkeypatch):
    """structure.enabled = False (the default): the pipeline never runs the stage."""
    from tests.run.test_pipeline import ConstantInpainter, SphereDepth, small_config

    import text2room
    from text2room import trajectories as traj
    from text2room.method import structure

    assert default_config().structure.enabled is False
    calls = []
    monkeypatch.setattr(structure.StructureStage, "after_trajectory",
                        lambda self, state: calls.append(1) or {"seconds": 0.0})
    for enabled in (False, True):
        cfg = update(small_config(), {"structure": {"enabled": enabled, "every_frames": 1}})
        frames = traj.frames_for(traj.resolve_trajectory("living_room", "a room"), "a room",
                                 cfg.negative_prompt, cfg.trajectory.n_images, cfg.trajectory.max_trajectories)
        text2room.Text2RoomPipeline(cfg, ConstantInpainter(), SphereDepth(), progress=False).run_generation(frames)
        n_traj = len({f.trajectory_index for f in frames})
        assert len(calls) == (n_traj if enabled else 0)
        calls.clear()


def test_an_unknown_plane_source_is_a_config_error():
    from text2room.config import check_config
    from text2room.errors import ConfigError

    with pytest.raises(ConfigError, match="structure.planes"):
        check_config(update(default_config(), {"structure": {"planes": "nope"}}))


def test_a_registered_plane_source_feeds_both_halves_of_the_stage_and_the_config_accepts_it():
    """register_plane_source puts the source into the registry the config reads (PLANE_SOURCES of
    text2room.method.structure); after_trajectory and detect call it with the mesh's unit vertex normals."""
    from text2room.config import check_config
    from text2room.errors import ConfigError
    from text2room.method.structure import PLANE_SOURCES, register_plane_source

    m = join(room_parts())
    calls = []

    def oracle(vertices, normals, cfg):
        calls.append((vertices.copy(), normals))
        return [Plane(n, d) for n, d in TRUE]

    register_plane_source("test_oracle", oracle)
    try:
        check_config(update(default_config(), {"structure": {"planes": "test_oracle"}}))
        stage = StructureStage(StructureConfig(enabled=True, planes="test_oracle"))
        state = PipelineState(m)
        figures = stage.after_trajectory(state)
        assert figures["planes"] == len(TRUE) and figures["captured"] > 0
        assert [p.offset for p in state.planes] == [d for _, d in TRUE]
        assert [p.offset for p in stage.detect(state)] == [d for _, d in TRUE]
        assert len(calls) == 2
        np.testing.assert_array_equal(calls[0][0], m.vertices)
        np.testing.assert_allclose(calls[0][1], vertex_normals(m.vertices, m.faces))
    finally:
        PLANE_SOURCES.pop("test_oracle")
    with pytest.raises(ConfigError, match="test_oracle"):  # gone again: the registry is the config's
        check_config(update(default_config(), {"structure": {"planes": "test_oracle"}}))


def test_layers_and_parts_of_one_wall_merge_and_distinct_planes_do_not():
    from text2room.method.structure import Plane, merge_layers

    cfg = StructureConfig(merge_distance=0.35)
    front, _ = patch([0.2, 0, 0], [0, 2.5, 0], [0, 0, 3])       # a layer of the wall x = 0, 20 cm inside
    back, _ = patch([0, 0, 1], [0, 2.5, 0], [0, 0, 3])          # the wall x = 0, overlapping it in z 1..3
    far, _ = patch([0.1, 0, 6], [0, 2.5, 0], [0, 0, 2])         # parallel and near, but apart in the plane
    side, _ = patch([0, 0, 0], [4, 0, 0], [0, 2.5, 0])          # the wall z = 0, at a right angle
    P = np.concatenate([front, back, far, side])
    k = np.cumsum([0, len(front), len(back), len(far), len(side)])
    sheets = [np.arange(k[i], k[i + 1]) for i in range(4)]
    x = unit([1, 0, 0])
    planes = [Plane(x, 0.2), Plane(x, 0.0), Plane(x, 0.1), Plane(unit([0, 0, 1]), 0.0)]
    out = merge_layers(planes, sheets, P, cfg)
    assert len(out) == 3  # front + back merged; far and side stay
    merged = [p for p in out if p.normal @ x > 0.99 and p.seed_tolerance > cfg.inlier_distance]
    assert len(merged) == 1 and 0.0 <= merged[0].offset <= 0.2
    assert len(merge_layers(planes, sheets, P, StructureConfig())) == 4  # merge_distance 0 (default): none


def test_run_json_records_the_stage_when_it_is_on(tmp_path):
    """A round room (the pipeline tests' sphere of radius 2 m): the stage runs, finds no plane, moves nothing,
    and run.json says so."""
    import json

    from tests.run.test_pipeline import ConstantInpainter, SphereDepth, small_config

    import text2room

    cfg = update(small_config(), {"structure": {"enabled": True}})
    text2room.generate("a round room", tmp_path / "run", config=cfg, trajectory="living_room",
                       inpainter=ConstantInpainter(), depth_estimator=SphereDepth(), progress=False)
    rec = json.loads((tmp_path / "run" / "run.json").read_text())["structure"]
    assert len(rec["seconds"]) >= 1 and len(rec["planes"]) == len(rec["seconds"])
    assert rec["median_move_m"] == [0.0] * len(rec["seconds"])


# ---------------------------------------------------------------------------------------------- one frame
def wall_frame(bend=0.08, box=False, size=96):
    """A camera at the origin looking down +z at the wall z = 3 (normal -z, into the room), world = camera
    frame but for OpenCV's y down. The left half is observed (the mesh, exactly on the wall), the right half is
    new and its aligned prediction is bent by exp(bend * x²) (x in [0, 1] across the new half); ``box``: a
    block 0.6 m in front of the wall in the new half (its prediction bent the same way)."""
    from text2room.camera import Intrinsics, View, camera_rays

    K = Intrinsics.from_fov(60.0, size, size)
    view = View(K, np.eye(4))
    rays = camera_rays(K)
    truth = np.full((size, size), 3.0)
    if box:
        truth[30:60, 60:80] = 2.4
    new = np.zeros((size, size), bool)
    new[:, size // 2:] = True
    x = np.clip((np.arange(size) - size // 2) / (size // 2), 0, 1)[None, :].repeat(size, 0)
    aligned = truth * np.exp(bend * x ** 2)
    rendered = np.where(new, 0.0, truth)
    plane = Plane(np.array([0.0, 0.0, -1.0]), -3.0)
    return view, rays, truth, aligned, rendered, new, plane


def test_a_new_frame_bent_away_from_a_known_wall_is_moved_onto_it():
    view, _, truth, aligned, rendered, new, plane = wall_frame()
    cfg = StructureConfig()
    out, figures = correct_frame(aligned, rendered, new, view, [plane], cfg)
    before = np.abs(aligned - truth)[new].mean()
    after = np.abs(out - truth)[new].mean()
    assert figures["pixels"] > 0.8 * new.sum()
    assert before > 0.05 and after < 0.15 * before
    # the observed pixels stay on the mesh
    assert np.abs(out - truth)[~new].max() < 0.02


def test_furniture_in_front_of_a_wall_is_not_taken_for_it_but_moves_with_it():
    view, _, truth, aligned, rendered, new, plane = wall_frame(box=True)
    owner, _ = plane_targets(aligned, rendered, new, view, [plane], StructureConfig())
    assert (owner[32:58, 62:78] == -1).all()  # the block's face (a jump of 0.6 m) is no part of the wall
    out, _ = correct_frame(aligned, rendered, new, view, [plane], StructureConfig())
    err_before = np.abs(aligned - truth)[32:58, 62:78].mean()
    err_after = np.abs(out - truth)[32:58, 62:78].mean()
    assert err_after < 0.5 * err_before  # the field of its wall corrects it too


def test_a_frame_without_known_structure_is_unchanged():
    view, _, truth, aligned, rendered, new, plane = wall_frame()
    cfg = StructureConfig()
    out, figures = correct_frame(aligned, rendered, new, view, [], cfg)
    assert out is aligned and figures["pixels"] == 0
    # a plane the mesh does not lie on (1 m behind the wall) has no seed: nothing moves
    far = Plane(np.array([0.0, 0.0, -1.0]), -4.0)
    out, figures = correct_frame(aligned, rendered, new, view, [far], cfg)
    assert out is aligned and figures["pixels"] == 0
    # a plane the frame does not see the right way (its normal away from the camera) is no seed either
    back = Plane(np.array([0.0, 0.0, 1.0]), 3.0)
    out, _ = correct_frame(aligned, rendered, new, view, [back], cfg)
    assert out is aligned


def test_planes_survive_a_checkpoint_exactly():
    from text2room.run.checkpoint import planes_from_json, planes_json

    rng = np.random.default_rng(3)
    planes = [Plane(unit(rng.standard_normal(3)), float(rng.standard_normal()), 0.05, "plane_0"),
              Plane(unit(rng.standard_normal(3)), float(rng.standard_normal()), 0.6, "plane_1", band=0.17)]
    back = planes_from_json(json.loads(json.dumps(planes_json(planes))))
    for a, b in zip(planes, back, strict=True):
        assert np.array_equal(a.normal, b.normal) and a.offset == b.offset
        assert (a.seed_tolerance, a.name, a.band) == (b.seed_tolerance, b.name, b.band)


@pytest.mark.slow
def test_a_synthetic_room_run_corrects_its_frames_to_the_planes(tmp_path):
    """A --fast synthetic bedroom with the per-frame correction: frames are corrected and run.json says how
    many."""
    import text2room

    cfg = update(default_config(), {"structure": {"enabled": True, "correct_frames": True},
                                    "trajectory": {"max_trajectories": 4}, "completion": {"enabled": False},
                                    "output": {"save_frames": False}})
    text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "run", config=cfg, fast=True,
                       progress=False)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    frames = run["structure"]["frames"]
    assert 0 < frames["corrected"] <= frames["of"] and frames["detections"] >= 1
    assert "structure_frame" in run["per_frame_ms"]


def test_a_checkpoint_keeps_the_planes_and_refuses_damaged_ones_in_one_line(tmp_path):
    from text2room.errors import Text2RoomError
    from text2room.run.checkpoint import load_checkpoint, save_checkpoint
    from text2room.run.folder import CHECKPOINT

    state = PipelineState(Mesh(np.eye(3, dtype=np.float32), np.zeros((3, 3), np.float32), np.array([[0, 1, 2]])),
                          next_frame=1)
    state.planes, state.planes_at = [Plane(np.array([0.0, 1.0, 0.0]), -1.25, 0.05, "floor")], 3
    save_checkpoint(tmp_path, state, "fp")
    back = load_checkpoint(tmp_path, "fp")
    assert back is not None and back.planes_at == 3 and back.planes is not None
    assert np.array_equal(back.planes[0].normal, [0.0, 1.0, 0.0]) and back.planes[0].offset == -1.25
    with np.load(tmp_path / CHECKPOINT) as z:  # the planes' record loses a field
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["state"].tobytes().decode())
    del meta["planes"][0]["offset"]
    arrays["state"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(tmp_path / CHECKPOINT, **arrays)
    with pytest.raises(Text2RoomError, match="is damaged") as err:
        load_checkpoint(tmp_path, "fp")
    assert "\n" not in str(err.value)
