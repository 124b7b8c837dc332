"""The frames' own views of the walls (structure.wall_views): a frame's raw prediction, scaled by one number,
places a wall by its own proportions; the median of many frames' views is where the mesh correction puts it."""
import json

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, camera_rays, pose_from_yaw_pitch
from text2room.config import StructureConfig
from text2room.method.structure import (
    Plane,
    StructureStage,
    crease_heights,
    oriented_points,
    wall_offsets,
    wall_traces,
    wall_views,
)
from text2room.run.pipeline import PipelineState

from .test_gravity import assert_damaged_entry_refused
from .test_structure import join, patch

FLOOR_Y, CEILING_Y = -1.4, 1.1


def depth_of(view, wall_z):
    """Exact z-depth of a camera in a room of the floor y = -1.4, the ceiling y = 1.1 and a wall z = ``wall_z``
    (normal +z, in front of the camera at yaw 0): along each ray, the nearest of the three."""
    d = camera_rays(view.intrinsics) @ view.camera_to_world[:3, :3].T
    c = view.camera_to_world[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.minimum.reduce([np.where(d[..., 1] < 0, (FLOOR_Y - c[1]) / d[..., 1], np.inf),
                               np.where(d[..., 1] > 0, (CEILING_Y - c[1]) / d[..., 1], np.inf),
                               np.where(d[..., 2] < 0, (wall_z - c[2]) / d[..., 2], np.inf)])
    return t


WALL = Plane(np.array([0.0, 0.0, 1.0]), -4.8)  # where the mesh has the wall: 20 cm in front of the true z = -5
FLOOR = Plane(np.array([0.0, 1.0, 0.0]), FLOOR_Y)


def frame(size=64):
    view = View(Intrinsics.from_fov(75.0, size, size), pose_from_yaw_pitch([0.0, 0.0, 0.0], 0.0, 0.0))
    mesh = depth_of(view, WALL.offset)  # what the frame observes: the mesh, its wall 20 cm off
    raw = 1.3 * depth_of(view, -5.0)  # the frame's own prediction: the true room, in its own units
    return view, mesh, raw


@pytest.mark.parametrize("gauge", ["observed", "floor"])
def test_a_frame_places_a_wall_by_its_own_proportions_not_the_meshs(gauge):
    """The wall covers a third of the frame, the floor and the ceiling (right on the mesh) the rest: one scale
    about the camera, from the observed pixels' median ratio or from the floor, puts the raw prediction back in
    the mesh's units, and the wall where the frame sees it (z = -5), not where the mesh has it (-4.8)."""
    view, mesh, raw = frame()
    observed = np.ones(mesh.shape, bool)
    cfg = StructureConfig(enabled=True, wall_views=True, wall_gauge=gauge)
    views = wall_views(raw, oriented_points(mesh, view), observed, view, [FLOOR, WALL], cfg, floor_y=FLOOR_Y)
    assert len(views) == 1  # the floor is gravity's, not a wall view
    n, d_mesh, d_frame = views[0][:3], views[0][3], views[0][4]
    assert n == [0.0, 0.0, 1.0] and d_mesh == -4.8
    assert d_frame == pytest.approx(-5.0, abs=1e-6)


def test_a_wall_seen_by_too_few_pixels_or_a_scale_out_of_range_gives_no_view():
    view, mesh, raw = frame()
    observed = np.ones(mesh.shape, bool)
    points = oriented_points(mesh, view)
    cfg = StructureConfig(enabled=True, wall_gauge="observed")
    assert wall_views(raw, points, observed, view, [WALL], StructureConfig(enabled=True, wall_gauge="observed",
                                                                           wall_min_fraction=0.9)) == []
    assert wall_views(raw, points, observed, view, [WALL], cfg)  # (a view, but for each of the following)
    assert wall_views(3.0 * raw, points, observed, view, [WALL], cfg) == []  # scale 0.26
    assert wall_views(raw, points, ~observed, view, [WALL], cfg) == []  # nothing observed
    # the floor gauge without a floor height: nothing to scale by
    assert wall_views(raw, points, observed, view, [WALL], StructureConfig(enabled=True, wall_gauge="floor")) == []


def test_a_plane_takes_the_median_of_its_own_views_only():
    cfg = StructureConfig(enabled=True, wall_views=True)  # merge_deg 15, wall_match 0.3 m, wall_min_frames 5
    side = Plane(np.array([1.0, 0.0, 0.0]), -2.0)
    views = [[0.0, 0.0, 1.0, -4.8, d] for d in (-5.0, -5.1, -4.9, -5.02, -4.98)]
    views += [[0.0, 0.0, 1.0, -3.8, -3.9]] * 3  # a wardrobe's front, 1 m before the wall: another plane
    views += [[0.0, 0.0, -1.0, 4.8, 5.0]] * 3  # the opposite wall (its normal faces the other way)
    views += [[np.sin(0.5), 0.0, np.cos(0.5), -4.8, -7.0]] * 3  # 29 degrees off: another plane
    views += [[1.0, 0.0, 0.0, -2.0, -2.2]] * 4  # four frames saw the side wall: too few
    assert wall_offsets([WALL, side], views, cfg) == [pytest.approx(-5.0), None]
    assert wall_offsets([WALL], [], cfg) == [None]


def test_with_wall_sigmas_a_plane_where_the_frames_see_it_within_their_scatter_stays():
    """Five views scattered by 10 cm about a median 2 cm from the mesh's wall: within three standard errors of the
    median (1.253 x 1.483 x 5 cm / sqrt 5 = 4 cm each), so with wall_sigmas = 3 the wall keeps its sheet's mean;
    with the default 0 it moves."""
    views = [[0.0, 0.0, 1.0, -4.8, d] for d in (-4.7, -4.9, -4.75, -4.85, -4.82)]
    assert wall_offsets([WALL], views, StructureConfig(enabled=True, wall_sigmas=3.0)) == [None]
    assert wall_offsets([WALL], views, StructureConfig(enabled=True)) == [pytest.approx(-4.82)]


def room_mesh():
    """A floor y = 0 (4 x 6 m) and a wall z = 0.2 (4 x 2.5 m, normal +z), the wall 20 cm in front of the true z = 0
    that five frames saw."""
    return join([patch([0, 0, 0], [0, 0, 6], [4, 0, 0]), patch([0, 0, 0.2], [4, 0, 0], [0, 2.5, 0])])


@pytest.mark.parametrize("on", [True, False])
def test_the_mesh_correction_moves_a_wall_to_its_views_median(on):
    m = room_mesh()
    n_floor = len(patch([0, 0, 0], [0, 0, 6], [4, 0, 0])[0])
    state = PipelineState(m)
    state.wall_views = [[0.0, 0.0, 1.0, 0.2, d] for d in (0.0, -0.03, 0.02, 0.01, -0.01)]
    figures = StructureStage(StructureConfig(enabled=True, wall_views=on)).after_trajectory(state)  # (off: default)
    wall = state.fused.view().vertices[n_floor:].astype(np.float64)
    floor = state.fused.view().vertices[:n_floor].astype(np.float64)
    assert figures["planes"] == 2
    if on:
        assert figures["walls_moved"] == 1
        assert np.median(wall[:, 2]) == pytest.approx(0.0, abs=0.01)
    else:
        assert "walls_moved" not in figures
        np.testing.assert_allclose(wall[:, 2], 0.2, atol=0.005)
    # the floor stays where it is, near the wall too (the field is smooth, and the floor is held on its plane)
    assert np.abs(floor[:, 1]).max() < 0.02


def test_a_checkpoint_keeps_the_wall_views_and_refuses_damaged_ones_in_one_line(tmp_path):
    from text2room.mesh import Mesh
    from text2room.run.checkpoint import load_checkpoint, save_checkpoint

    state = PipelineState(Mesh(np.eye(3, dtype=np.float32), np.zeros((3, 3), np.float32), np.array([[0, 1, 2]])),
                          next_frame=1)
    state.wall_views = [[0.0, 0.0, 1.0, -4.8, -5.000000000000001], [1.0, 0.0, 0.0, -2.0, -2.1]]
    save_checkpoint(tmp_path, state, "fp")
    back = load_checkpoint(tmp_path, "fp")
    assert back is not None and back.wall_views == state.wall_views
    assert_damaged_entry_refused(tmp_path, "wall_views", [[0.0, 0.0, 1.0, -4.8]])  # one number short


def test_a_synthetic_run_takes_wall_views_and_run_json_says_so(tmp_path):
    import text2room
    from text2room.config import default_config, update

    cfg = update(default_config(), {
        "camera": {"width": 48, "height": 48}, "trajectory": {"n_images": 3, "max_trajectories": 2},
        "completion": {"enabled": False}, "postprocess": {"poisson_depth": 6},
        "output": {"save_frames": False, "texture_size": 256},
        "structure": {"enabled": True, "every_frames": 2, "wall_views": True, "wall_gauge": "observed"}})
    # (48-pixel frames that look straight ahead see no floor, so no wall's foot: the observed gauge gives views)
    text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "run", config=cfg, trajectory="bedroom",
                       progress=False)
    rec = json.loads((tmp_path / "run" / "run.json").read_text())["structure"]
    assert StructureConfig().wall_views is True and StructureConfig().wall_gauge == "contact"  # (the defaults)
    assert rec["walls"]["views"] > 0
    assert len(rec["walls"]["moved"]) == len(rec["seconds"])


def test_wall_views_without_gravity_or_the_mesh_correction_does_nothing(tmp_path):
    """The views are taken as frames are pinned, of the mesh correction's planes: without either there are none,
    and the setting (on by default) is no error."""
    import text2room
    from text2room.config import check_config, default_config, update

    for off in ({"gravity": False}, {"correct_mesh": False}):
        cfg = update(default_config(), {
            "camera": {"width": 48, "height": 48}, "trajectory": {"n_images": 3, "max_trajectories": 2},
            "completion": {"enabled": False}, "postprocess": {"poisson_depth": 6},
            "output": {"save_frames": False, "texture_size": 256},
            "structure": {"enabled": True, "every_frames": 2, **off}})
        check_config(cfg)
        out = tmp_path / next(iter(off))
        text2room.generate("a bedroom with a bed and a wardrobe", out, config=cfg, trajectory="bedroom",
                           progress=False)
        assert "walls" not in json.loads((out / "run.json").read_text())["structure"]


def contact_frame(size=192, wall_true=-3.0, wall_mesh=-2.8, pitch=-20.0, fov=75.0):
    """A camera 1.4 m over the floor looking down at a wall: the mesh has the wall at ``wall_mesh``, the frame's
    raw prediction shows the true room (wall at ``wall_true``)."""
    view = View(Intrinsics.from_fov(fov, size, size), pose_from_yaw_pitch([0.0, 0.0, 0.0], 0.0, pitch))
    return view, depth_of(view, wall_mesh), depth_of(view, wall_true)


def foot_views(raw, aligned, view, planes, **heights):
    """:func:`wall_views` with the wall's foot as the gauge, every pixel of the frame observed (``aligned``: its
    aligned depth, here the mesh's)."""
    cfg = StructureConfig(enabled=True, wall_views=True, wall_gauge="contact")
    return wall_views(raw, oriented_points(aligned, view), np.ones(aligned.shape, bool), view, planes, cfg, **heights)


@pytest.mark.parametrize("scale, bend", [(1.0, 0.0), (1.3, 0.0), (0.8, 0.25)])
def test_a_wall_is_placed_at_its_foot_whatever_the_predictions_scale_and_bend(scale, bend):
    """The crease between the wall and the floor lies where it lies in the image, whatever the prediction's scale
    or a smooth bend of it; the ray through it meets the floor's plane at the wall's foot (z = -3), not where
    the mesh has the wall (-2.8). The observed gauge on the bent prediction does not find it."""
    view, mesh, true = contact_frame()
    v = np.linspace(-1.0, 1.0, true.shape[0])[:, None]
    raw = scale * true * (1.0 + bend * v ** 2)  # a smooth error of scale and shape, in the model's own units
    wall = Plane(np.array([0.0, 0.0, 1.0]), -2.8)
    views = foot_views(raw, mesh, view, [FLOOR, wall], floor_y=FLOOR_Y)
    assert len(views) == 1 and views[0][3] == -2.8
    assert views[0][4] == pytest.approx(-3.0, abs=0.03)
    if bend:
        gauge = StructureConfig(enabled=True, wall_views=True, wall_gauge="observed")
        observed = wall_views(raw, oriented_points(mesh, view), np.ones(mesh.shape, bool), view, [FLOOR, wall],
                              gauge, floor_y=FLOOR_Y)
        assert abs(observed[0][4] + 3.0) > 0.1


def test_a_wall_is_placed_at_a_flat_ceiling_too_and_not_without_a_level_or_a_crease():
    view, mesh, true = contact_frame(pitch=20.0)  # looking up: the crease with the ceiling
    wall = Plane(np.array([0.0, 0.0, 1.0]), -2.8)
    up = foot_views(1.2 * true, mesh, view, [wall], ceiling_y=CEILING_Y)
    assert len(up) == 1 and up[0][4] == pytest.approx(-3.0, abs=0.03)
    assert foot_views(1.2 * true, mesh, view, [wall]) == []  # no floor or ceiling height known
    # the floor's height is known, but this frame sees no floor: no crease, no view
    assert foot_views(1.2 * true, mesh, view, [wall], floor_y=FLOOR_Y) == []
    # a plane the frame does not see near where the mesh has it (beyond max_jump): no view
    far = Plane(np.array([0.0, 0.0, 1.0]), -2.0)
    assert foot_views(1.2 * true, mesh, view, [far], ceiling_y=CEILING_Y) == []


def test_a_skirting_boards_front_is_not_taken_for_the_wall():
    """An 8 cm high board 1.5 cm before the wall (as the synthetic rooms have): the crease with the floor is the
    board's, but the wall's plane is fitted above it (``gravity.SKIRTING``) and without the residuals that the
    board's pixels leave, so the foot is the wall's own (z = -3), not 1.5 cm in front of it. Here either keeps the
    board out; with neither, the foot lands 4 mm in front."""
    view, mesh, _ = contact_frame(size=128, wall_mesh=-2.9, fov=55.0)
    d = camera_rays(view.intrinsics) @ view.camera_to_world[:3, :3].T
    c = view.camera_to_world[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_board = np.where(d[..., 2] < 0, (-3.0 + 0.015 - c[2]) / d[..., 2], np.inf)
        t_board = np.where(c[1] + t_board * d[..., 1] < FLOOR_Y + 0.08, t_board, np.inf)
    true = np.minimum(depth_of(view, -3.0), t_board)
    views = foot_views(1.1 * true, mesh, view, [Plane(np.array([0.0, 0.0, 1.0]), -2.9)], floor_y=FLOOR_Y)
    assert views[0][4] == pytest.approx(-3.0, abs=0.002)


def test_a_door_set_back_in_the_wall_is_not_the_walls_foot():
    """A door 1.2 m wide and 2 m high set back 28 cm in its frame (as in the synthetic living room): its crease
    with the floor is 28 cm behind the wall. Its pixels are a jump from the mesh's wall (``max_jump``), so the
    view is the wall's own foot; within ``wall_match`` (30 cm) they would be taken for the wall."""
    view, _, _ = contact_frame(size=128, fov=55.0, pitch=-25.0)
    d = camera_rays(view.intrinsics) @ view.camera_to_world[:3, :3].T
    c = view.camera_to_world[:3, 3]
    room = depth_of(view, -3.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_wall = (-3.0 - c[2]) / d[..., 2]
        at_wall = c + t_wall[..., None] * d
        doorway = (room >= t_wall - 1e-9) & (np.abs(at_wall[..., 0]) < 0.6) & (at_wall[..., 1] < FLOOR_Y + 2.0)
        t_floor = np.where(d[..., 1] < 0, (FLOOR_Y - c[1]) / d[..., 1], np.inf)
        t_door = (-3.28 - c[2]) / d[..., 2]
    true = np.where(doorway, np.minimum(t_floor, t_door), room)
    views = foot_views(1.2 * true, true, view, [Plane(np.array([0.0, 0.0, 1.0]), -3.0)], floor_y=FLOOR_Y)
    assert views[0][4] == pytest.approx(-3.0, abs=0.01)


def test_a_pinned_frame_gives_its_view_of_a_walls_foot_by_default():
    """The stage as it ships: a frame pinned with the floor's height known (three frames saw it) adds its view of
    the mesh's wall from the wall's foot, whatever its raw prediction's scale."""
    from text2room.mesh import Mesh

    view, mesh, true = contact_frame()
    state = PipelineState(Mesh(np.eye(3, dtype=np.float32), np.zeros((3, 3), np.float32), np.array([[0, 1, 2]])))
    state.gravity_views = {"floor": [FLOOR_Y] * 3}
    state.planes = [FLOOR, Plane(np.array([0.0, 0.0, 1.0]), -2.8)]
    new = np.zeros(mesh.shape, bool)
    new[:, -8:] = True
    StructureStage(StructureConfig(enabled=True)).pin_frame(state, mesh.astype(np.float32), new, view, True,
                                                            0.7 * true)
    assert len(state.wall_views) == 1
    assert state.wall_views[0][3] == -2.8 and state.wall_views[0][4] == pytest.approx(-3.0, abs=0.03)


CAMERAS = [([0.0, 0.0, 0.0], -20.0), ([0.3, 0.3, 0.6], -25.0), ([-0.3, -0.3, -0.5], -15.0), ([0.5, 0.2, 1.0], -22.0),
           ([-0.4, -0.2, 0.4], -18.0), ([0.0, 0.35, -0.8], -30.0)]
"""Camera centres and pitches (yaw 0: looking at the wall z = -3) at other places and heights, as trajectories
move: 2.0 to 4.0 m from the wall, 1.1 to 1.75 m over the floor."""


def views_from_places(floor_y, scale=1.2):
    """Each camera's view of the wall z = -3 from its foot, taken with the floor at ``floor_y`` (the true floor:
    y = -1.4); the raw predictions are the true room times ``scale``."""
    wall = Plane(np.array([0.0, 0.0, 1.0]), -2.95)
    out = []
    for centre, pitch in CAMERAS:
        view = View(Intrinsics.from_fov(75.0, 160, 160), pose_from_yaw_pitch(centre, 0.0, pitch))
        true = depth_of(view, -3.0)
        out += foot_views(scale * true, true, view, [FLOOR, wall], floor_y=floor_y)
    return wall, out


def test_a_view_from_a_walls_foot_moves_along_its_ray_with_the_floor():
    """A view records the floor's height it was taken at and how its offset moves with it (the slope
    (n . r) / r_y of its rays): the view at another height is the slope's line through it."""
    _, at = views_from_places(FLOOR_Y)
    _, up = views_from_places(FLOOR_Y + 0.05)
    assert len(at) == len(up) == len(CAMERAS)
    for a, b in zip(at, up, strict=True):
        assert a[5] == FLOOR_Y and a[7] == 1.0  # taken at this height, of the floor's crease
        assert a[4] == pytest.approx(-3.0, abs=0.02)
        assert b[4] - a[4] == pytest.approx(0.05 * a[6], abs=0.005)
        assert 0.3 < a[6] < 3.0  # the wall is 2 to 4 m away, 1.1 to 1.75 m down: n . r < 0 and r_y < 0


def test_the_floors_height_is_solved_from_the_walls_feet_seen_from_other_places():
    """The floor taken 8 cm too high (as a chain of fits drifts): every view puts the wall off, each by its own
    slope, so the views disagree; the one height at which they agree is the floor's (y = -1.4), and at it the
    wall is where it is (z = -3)."""
    cfg = StructureConfig(enabled=True)
    wall, views = views_from_places(FLOOR_Y + 0.08)
    assert np.ptp([v[4] for v in views]) > 0.05  # the wrong floor: the views spread
    solved = crease_heights([FLOOR, wall], views, cfg, {"floor": FLOOR_Y + 0.08})
    assert solved["floor"] == pytest.approx(FLOOR_Y, abs=0.01)
    assert wall_offsets([wall], views, cfg, solved) == [pytest.approx(-3.0, abs=0.01)]
    assert abs(wall_offsets([wall], views, cfg)[0] + 3.0) > 0.05  # at the height they were taken at: off
    # a height outside gravity_window of the gravity views' estimate is not given
    assert crease_heights([FLOOR, wall], views, cfg, {"floor": FLOOR_Y + 0.5}) == {}


def test_no_height_is_solved_from_one_place_too_few_views_or_no_estimate():
    """Views from one place all move alike with the floor: the height and the wall trade off, nothing is
    solved; fewer than wall_min_frames views, or no gravity estimate to check it against, neither."""
    cfg = StructureConfig(enabled=True)
    wall, views = views_from_places(FLOOR_Y + 0.08)
    assert crease_heights([FLOOR, wall], [views[0]] * 6, cfg, {"floor": FLOOR_Y}) == {}
    assert crease_heights([FLOOR, wall], views[:4], cfg, {"floor": FLOOR_Y}) == {}
    assert crease_heights([FLOOR, wall], views, cfg, {}) == {}
    assert crease_heights([FLOOR, wall], views, cfg, {"ceiling": 1.1}) == {}


@pytest.mark.parametrize("on", [True, False])
def test_the_mesh_correction_moves_the_floor_to_the_height_the_walls_feet_give(on):
    """The mesh's floor and the gravity views 5 cm over the true floor (y = 0); the walls' feet, seen from six
    places, give y = 0: with ``crease_heights`` (off by default; with ``wall_traces`` other than 'floor') the floor
    goes there and the stage pins frames to it."""
    floor_patch = patch([0, 0.05, 0], [0, 0, 6], [4, 0, 0])
    m = join([floor_patch, patch([0, 0, 0.2], [4, 0, 0], [0, 2.5, 0])])
    state = PipelineState(m)
    state.gravity_views = {"floor": [0.05] * 3}
    slopes = [0.8, 1.1, 1.4, 1.7, 2.0, 2.3]
    state.wall_views = [[0.0, 0.0, 1.0, 0.2, 0.0 + s * 0.05, 0.05, s, 1.0] for s in slopes]
    StructureStage(StructureConfig(enabled=True, crease_heights=on, wall_traces="lines")).after_trajectory(state)
    floor = state.fused.view().vertices[: len(floor_patch[0])].astype(np.float64)
    assert np.median(floor[:, 1]) == pytest.approx(0.0 if on else 0.05, abs=0.01)
    assert state.crease_heights == ({"floor": pytest.approx(0.0, abs=1e-6)} if on else {})


def test_a_checkpoint_keeps_the_crease_heights_and_refuses_damaged_ones(tmp_path):
    from text2room.mesh import Mesh
    from text2room.run.checkpoint import load_checkpoint, save_checkpoint

    state = PipelineState(Mesh(np.eye(3, dtype=np.float32), np.zeros((3, 3), np.float32), np.array([[0, 1, 2]])),
                          next_frame=1)
    state.crease_heights = {"floor": -1.3999999999999997}
    state.wall_views = [[0.0, 0.0, 1.0, -2.9, -3.0, -1.4, 1.2, 1.0], [0.0, 0.0, 1.0, -2.9, -3.0, -1.4, 1.2, 1.0,
                                                                      0.0, 0.0, 0.0, -0.5, -3.0, 0.5, -3.0]]
    save_checkpoint(tmp_path, state, "fp")
    back = load_checkpoint(tmp_path, "fp")
    assert back is not None and back.crease_heights == state.crease_heights and back.wall_views == state.wall_views
    assert_damaged_entry_refused(tmp_path, "crease_heights", [1, 2])


def turned(rows, degrees):
    """Views (:data:`~text2room.method.structure.gravity.ROW` numbers each) of the room turned by ``degrees`` about
    the vertical axis through the origin: the normal, the camera's centre and the feet turned, offsets unchanged."""
    t = np.radians(degrees)
    c, s = np.cos(t), np.sin(t)
    out = []
    for r in rows:
        r = list(r)
        r[0], r[2] = c * r[0] + s * r[2], -s * r[0] + c * r[2]
        r[8], r[10] = c * r[8] + s * r[10], -s * r[8] + c * r[10]
        for i in (11, 13):
            r[i], r[i + 1] = c * r[i] + s * r[i + 1], -s * r[i] + c * r[i + 1]
        out.append(r)
    return out


def test_a_walls_trace_on_the_floor_gives_its_direction_and_the_floors_height():
    """The mesh's wall 3 degrees off the true one and the floor taken 8 cm too high: the feet that the six frames
    see, moved along their rays with the floor, are collinear only at the true floor (y = -1.4), and their line is
    the true wall's (normal +z, z = -3), not the mesh's. The floor's height takes two walls' traces (the room turned
    by 90 degrees gives the second): one wall's alone gives no floor."""
    cfg = StructureConfig(enabled=True)
    t = np.radians(3.0)
    wall = Plane(np.array([np.sin(t), 0.0, np.cos(t)]), -2.95)
    views = []
    for centre, pitch in CAMERAS:
        view = View(Intrinsics.from_fov(75.0, 160, 160), pose_from_yaw_pitch(centre, 0.0, pitch))
        true = depth_of(view, -3.0)
        views += foot_views(1.2 * true, true, view, [FLOOR, wall], floor_y=FLOOR_Y + 0.08)
    side = Plane(np.array(turned([[*wall.normal, *[0.0] * 12]], 90.0)[0][:3]), wall.offset)
    traces, floor = wall_traces([FLOOR, wall, side], views + turned(views, 90.0), cfg, {"floor": FLOOR_Y + 0.08})
    assert floor == pytest.approx(FLOOR_Y, abs=0.005)
    assert traces[0] is None  # the floor is no wall
    true_side = np.array(turned([[0.0, 0.0, 1.0, *[0.0] * 12]], 90.0)[0][:3])
    for (n, d), true_n in zip(traces[1:], (np.array([0.0, 0.0, 1.0]), true_side), strict=True):
        assert np.degrees(np.arccos(min(n @ true_n, 1.0))) < 0.2
        assert d == pytest.approx(-3.0, abs=0.01)
    assert wall_traces([FLOOR, wall], views, cfg, {"floor": FLOOR_Y + 0.08})[1] is None  # one wall: no floor
    # a third wall's group misled by a wardrobe's feet, 40 cm before it in half its views: the median holds
    wardrobe = [list(r) for r in turned(views, 180.0)]
    for r in wardrobe[::2]:
        r[11], r[12], r[13], r[14] = r[11] * 0.85, r[12] * 0.85, r[13] * 0.85, r[14] * 0.85
    back = Plane(-wall.normal, wall.offset)
    three = wall_traces([FLOOR, wall, side, back], views + turned(views, 90.0) + wardrobe, cfg,
                        {"floor": FLOOR_Y + 0.08})[1]
    assert three == pytest.approx(FLOOR_Y, abs=0.005)
    # one place's views trace a line but say nothing of the floor's height
    traces, floor = wall_traces([FLOOR, wall, side], [views[0]] * 6 + turned([views[0]] * 6, 90.0), cfg,
                                {"floor": FLOOR_Y + 0.08})
    assert floor is None and traces[1] is not None and traces[2] is not None


@pytest.mark.parametrize("traces", ["lines", "floor"])
def test_with_wall_traces_the_mesh_correction_moves_a_wall_onto_its_feet(traces):
    """The mesh's wall at z = 0.2; six frames' feet, from other places, lie on z = 0 (the floor y = 0 as the mesh
    and the gravity views have it; 'lines' takes it, and so does 'floor', the default, from one wall)."""
    m = room_mesh()
    n_floor = len(patch([0, 0, 0], [0, 0, 6], [4, 0, 0])[0])
    state = PipelineState(m)
    state.gravity_views = {"floor": [0.0] * 3}
    cams = [(0.5, 1.2, 2.0), (2.0, 1.5, 3.0), (3.5, 1.0, 1.5), (1.0, 1.4, 4.0), (3.0, 1.6, 2.5), (2.0, 1.1, 5.0)]
    state.wall_views = [[0.0, 0.0, 1.0, 0.2, 0.0, 0.0, 1.0, 1.0, cx, cy, cz, cx - 1.0, 0.0, cx + 1.0, 0.0]
                        for cx, cy, cz in cams]
    figures = StructureStage(StructureConfig(enabled=True, wall_traces=traces)).after_trajectory(state)
    wall = state.fused.view().vertices[n_floor:].astype(np.float64)
    assert figures["walls_moved"] == 1
    assert np.median(wall[:, 2]) == pytest.approx(0.0, abs=0.01)
    assert state.crease_heights == {}  # (one wall's trace solves no floor: 'floor' too takes the gravity views')
    assert StructureConfig().wall_traces == "floor"


@pytest.mark.parametrize("on", [True, False])
def test_level_heights_put_the_meshs_floor_where_the_frames_are_pinned(on):
    """The mesh's floor 6 cm over the height that the gravity views give (y = 0, where the frames are pinned): with
    ``level_heights`` the mesh correction moves it there; without, it stays at its sheet's mean. No wall views."""
    floor_patch = patch([0, 0.06, 0], [0, 0, 6], [4, 0, 0])
    m = join([floor_patch, patch([0, 0, 0.2], [4, 0, 0], [0, 2.5, 0])])
    state = PipelineState(m)
    state.gravity_views = {"floor": [0.0] * 3}
    StructureStage(StructureConfig(enabled=True, level_heights=on, wall_views=False)).after_trajectory(state)
    floor = state.fused.view().vertices[: len(floor_patch[0])].astype(np.float64)
    assert np.median(floor[:, 1]) == pytest.approx(0.0 if on else 0.06, abs=0.01)
