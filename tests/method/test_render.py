import numpy as np
import pytest

from text2room.camera import Intrinsics, View, camera_rays, look_at, pose_from_yaw_pitch
from text2room.mesh import Mesh, box_mesh
from text2room.method.render import MeshRenderer, render


def analytic_box_depth(view, lo, hi):
    """z-depth of the inside of an axis-aligned box seen from a camera inside it."""
    c2w = view.camera_to_world
    d = camera_rays(view.intrinsics) @ c2w[:3, :3].T  # world ray with camera z = 1
    o = c2w[:3, 3]
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (hi - o) / d, (lo - o) / d)
    return np.min(np.where(np.isfinite(t), t, np.inf), axis=-1)


@pytest.mark.parametrize("yaw,pitch", [(0, 0), (33, 12), (-120, -50), (200, 70)])
def test_box_depth_matches_analytic(yaw, pitch):
    lo, hi = np.array([-2.0, -1.4, -2.5]), np.array([2.0, 1.2, 1.8])
    room = box_mesh(lo, hi, inward=True)
    view = View(Intrinsics.from_fov(55, 96, 80), pose_from_yaw_pitch([0.3, 0.1, -0.2], yaw, pitch))
    r = render(room, view)
    assert not r.mask.any()
    np.testing.assert_allclose(r.depth, analytic_box_depth(view, lo, hi), atol=1e-4)
    assert (r.face_ids >= 0).all() and (r.nearest_vertex >= 0).all()


def test_holes_and_colours():
    # a single coloured square in front of the camera: holes around it, colour interpolated inside
    v = np.array([[-1, -1, 3], [1, -1, 3], [1, 1, 3], [-1, 1, 3]], float)
    c = np.array([[1, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0]], float)
    mesh = Mesh(v, c, [[0, 1, 2], [0, 2, 3]])
    view = View(Intrinsics.from_fov(90, 64, 64), look_at([0, 0, 0], [0, 0, 1]))
    r = render(mesh, view)
    # the square spans |x/z| <= 1/3 -> the central third of the image
    assert r.mask[0, 0] and r.mask[-1, -1]
    assert not r.mask[32, 32]
    assert r.hole_ratio == pytest.approx(1 - (64 / 3) ** 2 / 64**2, abs=0.05)
    np.testing.assert_allclose(r.rgb[32, 32], [1, 0, 0], atol=1e-6)
    assert r.depth[32, 32] == pytest.approx(3.0, abs=1e-5)
    assert r.depth[0, 0] == 0 and r.face_ids[0, 0] == -1


def test_empty_mesh_is_all_holes():
    view = View(Intrinsics.from_fov(55, 16, 16), np.eye(4))
    r = MeshRenderer(Mesh()).render(view)
    assert r.mask.all() and (r.depth == 0).all()


def _fine_room(max_edge=0.09):
    import trimesh

    lo, hi = np.array([-2.0, -1.4, -2.5]), np.array([2.0, 1.2, 1.8])
    box = box_mesh(lo, hi, inward=True)
    v, f = trimesh.remesh.subdivide_to_size(box.vertices, box.faces, max_edge=max_edge)
    rng = np.random.default_rng(0)
    return Mesh(v, rng.random((len(v), 3)), f)


@pytest.mark.parametrize("yaw,pitch,pos", [(0, 0, (0, 0, 0)), (75, 30, (0.5, 0.2, -1.0)), (-150, -60, (-1.2, 0.5, 1.0)),
                                           (190, 85, (1.5, -1.0, 1.4))])
def test_frustum_culled_renderer_renders_the_same(yaw, pitch, pos):
    from text2room.method.render import frustum_faces

    room = _fine_room()
    view = View(Intrinsics.from_fov(55, 64, 48), pose_from_yaw_pitch(pos, yaw, pitch))
    keep = frustum_faces(room, view, margin=0.1)
    assert keep.sum() < 0.6 * room.n_faces  # most of the room is outside the view
    full, culled = MeshRenderer(room).render(view), MeshRenderer(room, keep).render(view)
    np.testing.assert_array_equal(culled.mask, full.mask)
    np.testing.assert_allclose(culled.depth, full.depth, atol=1e-5)
    assert (culled.face_ids >= 0).all() and np.mean(culled.face_ids == full.face_ids) > 0.99  # global ids
    assert np.mean(culled.nearest_vertex == full.nearest_vertex) > 0.99


def test_frustum_culling_keeps_faces_that_cross_the_border():
    """A face whose corners are all outside the frustum but that spans it is kept (margin >= its edges)."""
    from text2room.method.render import frustum_faces

    view = View(Intrinsics.from_fov(60, 32, 32), look_at([0, 0, 0], [0, 0, 1]))
    big = Mesh(np.array([[-5, -5, 3], [5, -5, 3], [0, 6, 3]], float), np.ones((3, 3)), [[0, 1, 2]])
    assert not frustum_faces(big, view, margin=0.1).any()  # too small a margin: the promise is broken
    assert frustum_faces(big, view, margin=12.0).all()
    behind = Mesh(np.array([[-1, -1, -3], [1, -1, -3], [0, 1, -3]], float), np.ones((3, 3)), [[0, 1, 2]])
    assert not frustum_faces(behind, view, margin=0.5).any()


# ------------------------------------------------------------------------------------------- RasterRenderer
@pytest.mark.parametrize("yaw,pitch", [(0, 0), (33, 12), (-120, -50), (200, 70)])
def test_raster_box_depth_matches_analytic(yaw, pitch):
    from text2room.method.render import RasterRenderer

    lo, hi = np.array([-2.0, -1.4, -2.5]), np.array([2.0, 1.2, 1.8])
    view = View(Intrinsics.from_fov(55, 96, 80), pose_from_yaw_pitch([0.3, 0.1, -0.2], yaw, pitch))
    r = RasterRenderer(box_mesh(lo, hi, inward=True)).render(view)
    assert not r.mask.any()  # no cracks along the box's diagonals and edges
    np.testing.assert_allclose(r.depth, analytic_box_depth(view, lo, hi), atol=1e-5)


def test_raster_holes_and_colours_match_the_ray_caster():
    from text2room.method.render import RasterRenderer

    v = np.array([[-1, -1, 3], [1, -1, 3], [1, 1, 3], [-1, 1, 3]], float)
    c = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float)
    mesh = Mesh(v, c, [[0, 1, 2], [0, 2, 3]])
    view = View(Intrinsics.from_fov(90, 64, 64), look_at([0.1, 0.2, 0], [0, 0, 1]))
    a, b = MeshRenderer(mesh).render(view), RasterRenderer(mesh).render(view)
    np.testing.assert_array_equal(a.mask, b.mask)
    np.testing.assert_allclose(b.depth, a.depth, atol=1e-5)
    np.testing.assert_allclose(b.rgb, a.rgb, atol=1e-5)


@pytest.mark.parametrize("yaw,pitch,pos", [(0, 0, (0, 0, 0)), (75, 30, (0.5, 0.2, -1.0)), (-150, -60, (-1.2, 0.5, 1.0)),
                                           (190, 85, (1.5, -1.0, 1.4))])
def test_raster_renderer_agrees_with_the_culled_ray_caster(yaw, pitch, pos):
    """Same frustum candidates as frustum_faces, same picture up to rounding and ties."""
    from text2room.method.render import RasterRenderer, frustum_faces

    room = _fine_room()
    view = View(Intrinsics.from_fov(55, 64, 48), pose_from_yaw_pitch(pos, yaw, pitch))
    keep = frustum_faces(room, view, margin=0.1)
    raster = RasterRenderer(room, None, view, margin=0.1)
    np.testing.assert_array_equal(raster.face_index, np.flatnonzero(keep))
    a, b = MeshRenderer(room, keep).render(view), raster.render(view)
    np.testing.assert_array_equal(b.mask, a.mask)
    np.testing.assert_allclose(b.depth, a.depth, atol=1e-5)
    assert np.mean(b.face_ids == a.face_ids) > 0.99 and np.mean(b.nearest_vertex == a.nearest_vertex) > 0.99


def test_culled_raster_renderer_has_the_camera_points_of_its_faces_and_the_same_picture():
    """The cull computes the camera-frame points itself, only for the kept faces' corners: exactly the values
    of a renderer that transformed every vertex, and the same picture bit for bit."""
    from text2room.camera import to_camera
    from text2room.method.render import RasterRenderer

    room = _fine_room()
    view = View(Intrinsics.from_fov(55, 64, 48), pose_from_yaw_pitch((0.5, 0.2, -1.0), 75, 30))
    alive = np.random.default_rng(0).random(room.n_faces) < 0.9
    culled, whole = RasterRenderer(room, alive, view, margin=0.1), RasterRenderer(room, alive)
    assert 0 < culled.n_scene_faces < alive.sum()
    corners = np.unique(room.faces[culled.face_index])
    np.testing.assert_array_equal(culled.camera_points(view)[corners], whole.camera_points(view)[corners])
    np.testing.assert_allclose(whole.camera_points(view), to_camera(room.vertices, view), atol=1e-6)
    a, b = culled.render(view), whole.render(view)
    for name in ("face_ids", "depth", "rgb", "nearest_vertex"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))


def test_raster_leaves_no_crack_where_pixel_centres_hit_vertices_exactly():
    """A surface fused from a frame, seen again from the same pose: every pixel centre lies on a vertex or an
    edge of it (the systematic tie of the pipeline). Not one pixel may fall through."""
    from text2room.camera import unproject
    from text2room.method.fusion.mesh import triangulate_grid
    from text2room.method.render import RasterRenderer

    K = Intrinsics.from_fov(60, 40, 30)
    view = View(K, pose_from_yaw_pitch([0.2, 0.1, 0.3], 20, -10))
    depth = 2.0 + 0.3 * np.sin(np.arange(40) / 5.0)[None] + np.zeros((30, 1))
    points = unproject(depth, view).reshape(-1, 3)
    mesh = Mesh(points, np.full((len(points), 3), 0.5), triangulate_grid(np.arange(30 * 40).reshape(30, 40)))
    # the grid's own pixels centres are its vertices; a view at twice the resolution puts centres on edges too
    for k in (K, K.scaled(80, 60)):
        r = RasterRenderer(mesh).render(View(k, view.world_to_camera))
        inner = r.mask[2:-2, 2:-2]  # the outermost half pixel lies outside the grid's hull
        assert not inner.any()


def test_raster_triangle_through_the_camera_plane():
    """A face with a corner behind the camera renders its visible part, like the ray caster."""
    from text2room.method.render import RasterRenderer

    mesh = Mesh(np.array([[-3, -1, 2], [3, -1, 2], [0, -1, -4]], float), np.ones((3, 3)), [[0, 1, 2]])
    view = View(Intrinsics.from_fov(90, 48, 48), look_at([0, 0, 0], [0, -0.3, 1]))
    a, b = MeshRenderer(mesh).render(view), RasterRenderer(mesh).render(view)
    assert (~a.mask).sum() > 100
    assert (a.mask != b.mask).sum() <= 2
    both = ~a.mask & ~b.mask
    np.testing.assert_allclose(b.depth[both], a.depth[both], rtol=1e-5)


def test_raster_cast_matches_the_ray_caster():
    from text2room.method.render import RasterRenderer

    room = _fine_room()
    rng = np.random.default_rng(3)
    origins = rng.uniform(-1, 1, (8, 3))
    dirs = rng.normal(size=(8, 3))
    a, b = MeshRenderer(room).cast(origins, dirs), RasterRenderer(room).cast(origins, dirs)
    np.testing.assert_array_equal(b["primitive_ids"], a["primitive_ids"])
    np.testing.assert_allclose(b["t_hit"], a["t_hit"], rtol=1e-5)
    assert RasterRenderer(Mesh()).render(View(Intrinsics.from_fov(55, 8, 8), np.eye(4))).mask.all()


def test_raster_renders_from_several_threads_at_once():
    """A program may make rooms in threads: the parallel kernels are entered one thread at a time, and every
    thread gets the picture one thread alone gets."""
    import threading

    from text2room.method.render import RasterRenderer

    room = _fine_room()
    views = [View(Intrinsics.from_fov(55, 64, 48), pose_from_yaw_pitch((0, 0, 0), yaw, 0)) for yaw in range(0, 360, 45)]
    out = [None] * len(views)

    def work(k):
        for _ in range(3):
            out[k] = RasterRenderer(room, None, views[k], 0.1).render(views[k]).depth

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(views))]
    [t.start() for t in threads]
    [t.join() for t in threads]
    for k, view in enumerate(views):
        np.testing.assert_array_equal(out[k], RasterRenderer(room, None, view, 0.1).render(view).depth)
