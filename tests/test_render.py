import numpy as np
import pytest

from text2room.camera import Intrinsics, View, camera_rays, look_at, pose_from_yaw_pitch
from text2room.mesh import Mesh, box_mesh
from text2room.render import MeshRenderer, render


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
    from text2room.render import frustum_faces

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
    from text2room.render import frustum_faces

    view = View(Intrinsics.from_fov(60, 32, 32), look_at([0, 0, 0], [0, 0, 1]))
    big = Mesh(np.array([[-5, -5, 3], [5, -5, 3], [0, 6, 3]], float), np.ones((3, 3)), [[0, 1, 2]])
    assert not frustum_faces(big, view, margin=0.1).any()  # too small a margin: the promise is broken
    assert frustum_faces(big, view, margin=12.0).all()
    behind = Mesh(np.array([[-1, -1, -3], [1, -1, -3], [0, 1, -3]], float), np.ones((3, 3)), [[0, 1, 2]])
    assert not frustum_faces(behind, view, margin=0.5).any()
