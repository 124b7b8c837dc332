"""The gravity planes of the structure stage (method.structure.gravity): the floor's and a flat ceiling's heights
from a frame, their estimate over many frames, the per-frame pin, and the pipeline's use of them."""
import json

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, camera_rays, pose_from_yaw_pitch
from text2room.config import StructureConfig, default_config, update
from text2room.method.structure import estimate_heights, gravity_fit, gravity_heights, oriented_points
from text2room.method.structure.gravity import level_areas

FLOOR_Y, CEILING_Y, WALL_Z = -1.4, 1.1, -3.0


def room_depth(view, slope=0.0):
    """Exact z-depth of a view in a room with the floor y = -1.4, a wall z = -3 (normal +z, in front of a camera
    at yaw 0) and a ceiling y = 1.1 - slope * z (flat for slope 0; rising towards the wall): along each ray, the
    nearest of the three."""
    rays = camera_rays(view.intrinsics)
    c2w = view.camera_to_world
    d = rays @ c2w[:3, :3].T  # world direction per unit z-depth
    c = c2w[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 1] < 0, (FLOOR_Y - c[1]) / d[..., 1], np.inf)
        # ceiling: c_y + t d_y = 1.1 - slope (c_z + t d_z)
        den = d[..., 1] + slope * d[..., 2]
        t_ceil = np.where(den > 0, (CEILING_Y - slope * c[2] - c[1]) / den, np.inf)
        t_wall = np.where(d[..., 2] < 0, (WALL_Z - c[2]) / d[..., 2], np.inf)
    t = np.minimum(np.minimum(t_floor, t_ceil), t_wall)
    t[t <= 0] = np.inf
    return t


def level_view(size=96, pitch=0.0):
    return View(Intrinsics.from_fov(75.0, size, size), pose_from_yaw_pitch([0.0, 0.0, 0.0], 0.0, pitch))


def test_a_frame_shows_the_floor_and_the_flat_ceiling_at_their_heights():
    view = level_view()
    depth = room_depth(view)
    assert np.isfinite(depth).all()
    h = gravity_heights(oriented_points(depth, view), depth > 0, view, StructureConfig())
    assert h["floor"] == pytest.approx(FLOOR_Y, abs=0.01)
    assert h["ceiling"] == pytest.approx(CEILING_Y, abs=0.01)


def test_a_sloped_ceiling_is_not_taken_for_a_level_one():
    """An attic ceiling rising 16 degrees (slope 0.29) lies within the 20-degree tolerance of the normals, but
    the plane through its pixels is not level: only the floor is found."""
    view = level_view()
    depth = room_depth(view, slope=0.29)
    h = gravity_heights(oriented_points(depth, view), depth > 0, view, StructureConfig())
    assert "ceiling" not in h
    assert h["floor"] == pytest.approx(FLOOR_Y, abs=0.01)


def box_depth(view, faces):
    """Exact z-depth of a view of axis-aligned rectangles: ``faces`` are (axis, value, {axis: (lo, hi)}), each
    the plane x[axis] = value within those bounds; along each ray, the nearest."""
    rays = camera_rays(view.intrinsics)
    c2w = view.camera_to_world
    d = rays @ c2w[:3, :3].T
    c = c2w[:3, 3]
    hits = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis, value, bounds in faces:
            t = (value - c[axis]) / d[..., axis]
            p = c + t[..., None] * d
            inside = np.ones(t.shape, bool)
            for a, (lo, hi) in bounds.items():
                inside &= (p[..., a] > lo) & (p[..., a] < hi)
            hits.append(np.where((t > 0) & inside, t, np.inf))
    return np.min(hits, axis=0)


SOFA = [(1, -0.9, {0: (-2.5, 2.5), 2: (-1.1, -0.5)}),   # the seat, 0.5 m above the floor
        (2, -0.5, {0: (-2.5, 2.5), 1: (FLOOR_Y, -0.9)}),  # its front, down to the floor
        (2, -1.1, {0: (-2.5, 2.5), 1: (-0.9, -0.4)}),     # the back
        (1, -0.4, {0: (-2.5, 2.5), 2: (-1.3, -1.1)}),     # the back's top
        (1, FLOOR_Y, {2: (WALL_Z, 10.0)}),
        (2, WALL_Z, {1: (FLOOR_Y, 5.0)})]


def test_a_seat_whose_front_goes_on_down_is_not_the_floor():
    """A frame pitched down over a sofa sees its level seat (1.1 m² of it) and its front, and hardly any
    floor: the seat is its lowest level surface, but the front goes on down 0.5 m below it, so the frame shows no
    floor. From 1.5 m back the same sofa stands on a floor the frame sees, which it takes."""
    size = 96
    down = View(Intrinsics.from_fov(75.0, size, size), pose_from_yaw_pitch([0.0, 0.0, 0.0], 0.0, -30.0))
    depth = box_depth(down, SOFA)
    assert np.isfinite(depth).all()
    points = oriented_points(depth, down)
    y = points[0][..., 1]
    assert (y < -0.9 - 0.15).mean() > 0.02 and (y < FLOOR_Y + 0.05).mean() < 0.01
    seat = np.abs(y + 0.9) < 0.01
    assert 0.3 < level_areas(points, down)[seat].sum() < StructureConfig().min_area
    assert "floor" not in gravity_heights(points, depth > 0, down, StructureConfig())
    back = View(down.intrinsics, pose_from_yaw_pitch([0.0, 0.0, 1.5], 0.0, -30.0))
    depth = box_depth(back, SOFA)
    h = gravity_heights(oriented_points(depth, back), depth > 0, back, StructureConfig())
    assert h["floor"] == pytest.approx(FLOOR_Y, abs=0.01)
    # a bed's top, as deep as the room, with its front going down as the seat's: large enough to be kept (a level
    # plane that frames which see no floor yet pin to)
    bed = [(1, -0.9, {0: (-2.5, 2.5), 2: (WALL_Z, -0.5)})] + SOFA[1:2] + SOFA[4:]
    depth = box_depth(down, bed)
    points = oriented_points(depth, down)
    assert (points[0][..., 1] < -0.9 - 0.15).mean() > 0.02
    assert gravity_heights(points, depth > 0, down, StructureConfig())["floor"] == pytest.approx(-0.9, abs=0.01)


def test_level_areas_add_up_to_the_area_a_frame_sees():
    """A camera 1.4 m above the floor looking straight down sees 2 * 1.4 * tan(37.5 deg) m a side of it; at
    every 3rd pixel, each stands for 9."""
    view = View(Intrinsics.from_fov(75.0, 96, 96), pose_from_yaw_pitch([0.0, 0.0, 0.0], 0.0, -90.0))
    depth = box_depth(view, [(1, FLOOR_Y, {})])
    side = 2 * 1.4 * np.tan(np.radians(37.5))
    for k in (1, 3):
        points = oriented_points(depth, view, k)
        assert level_areas(points, view, k).sum() == pytest.approx(side ** 2, rel=0.02)


def test_the_floor_is_the_lowest_cluster_seen_by_enough_frames_and_the_ceiling_the_highest():
    # five frames saw the floor near -1.4 (each with its own error), three saw only a bed's top near -0.9
    views = {"floor": [-1.38, -0.91, -1.42, -0.88, -1.40, -0.90, -1.37, -1.45],
             "ceiling": [1.10, 1.12, 1.08, 0.30]}  # a lone view far below the others is no ceiling
    h = estimate_heights(views, window=0.3, min_frames=3)
    assert h["floor"] == pytest.approx(-1.40)
    assert h["ceiling"] == pytest.approx(1.10)
    # until three frames have seen the floor, the bed's top (seen by three) is all there is
    h = estimate_heights({"floor": [-1.38, -0.91, -0.88, -0.90]}, window=0.3, min_frames=3)
    assert h["floor"] == pytest.approx(-0.90)
    assert estimate_heights({"floor": [-1.38, -1.40]}, window=0.3, min_frames=3) == {}


def test_a_frame_off_by_a_disparity_scale_and_shift_is_pinned_back_walls_included():
    """The new half of a frame is off by 1/z' = 0.85/z + 0.03 (a monocular model's error after a fit to a
    drifted mesh); pinned to the true floor and ceiling heights, all of its new pixels, the wall's too, come
    back to the truth (no ramp); the observed half is left exactly as it was."""
    view = level_view()
    truth = room_depth(view)
    new = np.zeros(truth.shape, bool)
    new[:, truth.shape[1] // 2:] = True
    wrong = np.where(new, 1.0 / (0.85 / truth + 0.03), truth)
    out, fig = gravity_fit(wrong, oriented_points(wrong, view), new, view,
                           {"floor": FLOOR_Y, "ceiling": CEILING_Y}, StructureConfig(gravity_ramp=0.0))
    assert fig["pixels"] > 0.2 * new.sum()
    assert fig["scale"] == pytest.approx(1 / 0.85, rel=1e-3)
    np.testing.assert_allclose(out[new], truth[new], rtol=2e-3)
    assert np.array_equal(out[~new], wrong[~new])


def test_with_a_ramp_the_pin_comes_in_from_the_seam():
    """gravity_ramp 0.25 of the width: the new pixels next to the observed half keep their aligned depth (the seam
    stays where the alignment put it), those a quarter of the width away or more are pinned as without a ramp,
    and in between the disparity is the linear blend of the two by the distance from the seam."""
    view = level_view()
    truth = room_depth(view)
    H, W = truth.shape
    new = np.zeros(truth.shape, bool)
    new[:, W // 2:] = True
    wrong = np.where(new, 1.0 / (0.85 / truth + 0.03), truth)
    heights = {"floor": FLOOR_Y, "ceiling": CEILING_Y}
    full, fig0 = gravity_fit(wrong, oriented_points(wrong, view), new, view, heights, StructureConfig(gravity_ramp=0))
    out, fig = gravity_fit(wrong, oriented_points(wrong, view), new, view, heights, StructureConfig(gravity_ramp=0.25))
    assert fig == fig0  # the same fit, applied differently
    ramp = 0.25 * W
    col = np.arange(W) - (W // 2 - 1)  # the distance of a column of the new half from the observed half
    w = np.clip(col / ramp, 0.0, 1.0)[None, :].repeat(H, 0)
    want = 1.0 / ((1 - w) / wrong + w / full)
    np.testing.assert_allclose(out[new], want[new], rtol=1e-6)
    at_seam = new & (col == 1)[None, :]
    np.testing.assert_allclose(out[at_seam], wrong[at_seam], rtol=1 / ramp + 1e-6)
    far = new & (col >= ramp)[None, :]
    np.testing.assert_allclose(out[far], truth[far], rtol=2e-3)
    assert np.array_equal(out[~new], wrong[~new])


def test_a_large_frame_is_pinned_from_every_kth_pixel_and_moved_at_every_pixel():
    """At 384 px the stage looks at every 3rd pixel (gravity_resolution 128) for the scale and shift, and moves
    every new pixel; the frame's own views of the floor and ceiling join the state's first."""
    from text2room.method.structure import StructureStage, gravity_stride
    from text2room.run.pipeline import PipelineState

    assert gravity_stride((384, 384), 128) == 3 and gravity_stride((128, 128), 128) == 1
    view = level_view(384)
    truth = room_depth(view).astype(np.float32)
    new = np.zeros(truth.shape, bool)
    new[:, 192:] = True
    wrong = np.where(new, 1.0 / (1.1 / truth - 0.02), truth).astype(np.float32)
    state = PipelineState()
    state.gravity_views = {"floor": [FLOOR_Y] * 3, "ceiling": [CEILING_Y] * 3}
    out, fig = StructureStage(StructureConfig(enabled=True, gravity_ramp=0.0)).pin_frame(state, wrong, new, view, True)
    assert out.dtype == np.float32 and fig["pixels"] > 0
    np.testing.assert_allclose(out[new], truth[new], rtol=3e-3)
    assert np.array_equal(out[~new], wrong[~new])
    assert len(state.gravity_views["floor"]) == 4 and len(state.gravity_views["ceiling"]) == 4
    # the first frame (not aligned) only gives its views
    out, fig = StructureStage(StructureConfig(enabled=True)).pin_frame(state, wrong, new, view, False)
    assert out is wrong and fig["pixels"] == 0 and len(state.gravity_views["floor"]) == 5


def test_a_frame_that_sees_no_floor_or_ceiling_keeps_its_depth():
    view = level_view()
    truth = room_depth(view)
    new = np.zeros(truth.shape, bool)
    new[40:56, 40:56] = True  # the middle of the view: the wall only
    out, fig = gravity_fit(truth * 1.1, oriented_points(truth * 1.1, view), new, view,
                           {"floor": FLOOR_Y, "ceiling": CEILING_Y}, StructureConfig())
    assert fig["pixels"] == 0 and np.array_equal(out, truth * 1.1)
    # no heights known yet: nothing to pin to
    out, fig = gravity_fit(truth, oriented_points(truth, view), np.ones(truth.shape, bool), view, {},
                           StructureConfig())
    assert fig["pixels"] == 0 and np.array_equal(out, truth)


def test_the_config_checks_the_gravity_settings():
    from text2room.errors import ConfigError

    with pytest.raises(ConfigError, match="gravity_window"):
        update(default_config(), {"structure": {"gravity_window": -1.0}})
    with pytest.raises(ConfigError, match="gravity_min_frames"):
        update(default_config(), {"structure": {"gravity_min_frames": 0}})


def small_synthetic(n_images=2, max_trajectories=20, **structure):
    """A 64 px synthetic run with the gravity half of the stage (the bedroom preset's later trajectories look
    down at the floor and up at the ceiling)."""
    return update(default_config(), {
        "camera": {"width": 64, "height": 64},
        "trajectory": {"n_images": n_images, "max_trajectories": max_trajectories},
        "completion": {"enabled": False},
        "postprocess": {"poisson_depth": 6},
        "output": {"save_frames": False, "texture_size": 256},
        "structure": {"enabled": True, "correct_mesh": False, **structure},
    })


def test_a_synthetic_run_pins_its_frames_and_run_json_says_so(tmp_path):
    import text2room

    text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "run", config=small_synthetic(),
                       trajectory="bedroom", progress=False)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    g = run["structure"]["gravity"]
    assert 0 < g["pinned"] < g["of"] and g["views"]["floor"] >= 3 and g["of"] == run["frames"]
    assert g["heights"]["floor"] < run["first_camera_center"][1]
    assert "structure_gravity" in run["per_frame_ms"]
    assert run["structure"]["seconds"] == []  # correct_mesh = false: the mesh correction never ran


def test_gravity_off_is_the_mesh_correction_alone(tmp_path):
    """structure.gravity = false: no frame is pinned (the stage as it was before gravity)."""
    import text2room

    cfg = small_synthetic(4, 3, gravity=False, correct_mesh=True)
    text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "run", config=cfg, trajectory="bedroom",
                       progress=False)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert "gravity" not in run["structure"] and "structure_gravity" not in run["per_frame_ms"]
    assert len(run["structure"]["seconds"]) >= 1


@pytest.mark.slow
def test_a_run_that_dies_resumes_to_the_same_mesh_with_the_frames_views_kept(tmp_path, monkeypatch):
    """The frames' views of the floor and ceiling are in the checkpoint: a run killed after its first
    trajectory and resumed pins its later frames exactly as an uninterrupted run does."""
    import text2room
    from text2room.run import pipeline

    cfg = small_synthetic()
    text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "a", config=cfg, trajectory="bedroom",
                       progress=False)
    original = pipeline.Text2RoomPipeline.step
    calls = {"n": 0}

    def dying(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 21:  # in a later trajectory, after checkpoints, with frames pinned already
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(pipeline.Text2RoomPipeline, "step", dying)
    with pytest.raises(KeyboardInterrupt):
        text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "b", config=cfg, trajectory="bedroom",
                           progress=False)
    monkeypatch.setattr(pipeline.Text2RoomPipeline, "step", original)
    text2room.generate("a bedroom with a bed and a wardrobe", tmp_path / "b", config=cfg, trajectory="bedroom",
                       resume=True, progress=False)
    assert (tmp_path / "a" / "mesh.ply").read_bytes() == (tmp_path / "b" / "mesh.ply").read_bytes()
    a = json.loads((tmp_path / "a" / "run.json").read_text())["structure"]["gravity"]
    b = json.loads((tmp_path / "b" / "run.json").read_text())["structure"]["gravity"]
    assert a == b


def test_a_checkpoint_keeps_the_views_and_refuses_damaged_ones_in_one_line(tmp_path):
    from text2room.mesh import Mesh
    from text2room.run.checkpoint import load_checkpoint, save_checkpoint
    from text2room.run.pipeline import PipelineState

    state = PipelineState(Mesh(np.eye(3, dtype=np.float32), np.zeros((3, 3), np.float32), np.array([[0, 1, 2]])),
                          next_frame=1)
    state.gravity_views = {"floor": [-1.4000000000000001, -1.39], "ceiling": [1.1]}
    save_checkpoint(tmp_path, state, "fp")
    back = load_checkpoint(tmp_path, "fp")
    assert back is not None and back.gravity_views == state.gravity_views
    assert_damaged_entry_refused(tmp_path, "gravity_views", {"floor": ["low"]})


def assert_damaged_entry_refused(staging, key, value, fingerprint="fp"):
    """Rewrite the checkpoint in ``staging`` with its state's ``key`` set to ``value``; loading it must then fail
    with a one-line 'is damaged' error."""
    from text2room.errors import Text2RoomError
    from text2room.run.checkpoint import load_checkpoint
    from text2room.run.folder import CHECKPOINT

    with np.load(staging / CHECKPOINT) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(arrays["state"].tobytes().decode())
    meta[key] = value
    arrays["state"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(staging / CHECKPOINT, **arrays)
    with pytest.raises(Text2RoomError, match="is damaged") as err:
        load_checkpoint(staging, fingerprint)
    assert "\n" not in str(err.value)
