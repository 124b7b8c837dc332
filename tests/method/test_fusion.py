import numpy as np
import pytest

from text2room.camera import Intrinsics, View, look_at
from text2room.mesh import Mesh
from text2room.method.fusion.mesh import fuse, stretch_filter, triangulate_grid
from text2room.method.render import MeshRenderer


def wall_view(w=48, h=40):
    # camera at the origin looking along +z at a wall z = 2 (head-on)
    return View(Intrinsics.from_fov(55, w, h), look_at([0, 0, 0], [0, 0, 1]))


def first_frame(view, depth, image=None):
    """Fuse a whole frame into an empty mesh."""
    H, W = depth.shape
    image = np.zeros((H, W, 3), np.float32) if image is None else image
    return fuse(Mesh(), MeshRenderer(Mesh()).render(view), view, image, depth, np.ones((H, W), bool)).mesh


def nudged(view):
    """The head-on wall view moved a little, so that no ray passes exactly through a vertex (ray casting
    may slip through a vertex it hits dead on)."""
    return View(view.intrinsics, look_at([0.013, 0.007, 0], [0.013, 0.007, 1]))


def edge_lengths(mesh):
    tri = mesh.vertices[mesh.faces]
    return np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=-1)


def test_wall_head_on_two_frames_stitch_without_gap():
    view = wall_view()
    H, W = view.height, view.width
    depth = np.full((H, W), 2.0, np.float32)
    image = np.full((H, W, 3), 0.5, np.float32)
    # frame 1: only the left half of the wall
    left = np.zeros((H, W), bool)
    left[:, : W // 2] = True
    half = first_frame(view, depth, image)
    # keep the quads of the left half of the image: every corner at world x > 0 (the camera looks
    # along +z, so its right is -x)
    half = half.remove_faces((half.vertices[half.faces][..., 0] < 0).any(1))
    # frame 2: render what exists, fuse the rest (the holes)
    r1 = MeshRenderer(half).render(view)
    assert r1.mask[1:-1, -2].all() and not r1.mask[1:-1, 2].any()
    res = fuse(half, r1, view, image, depth, r1.mask)
    mesh = res.mesh
    assert res.n_new_faces > 0 and res.n_removed_faces == 0
    # no face longer than delta_edge
    assert edge_lengths(mesh).max() <= 0.1
    # no hole at the stitched border: the wall renders without holes inside the image (away from the
    # outermost ring that has no quad beyond it). A slightly moved camera, so that no ray passes exactly
    # through a vertex (ray casting may slip through a vertex it hits dead on).
    moved = nudged(view)
    r2 = MeshRenderer(mesh).render(moved)
    assert not r2.mask[2:-2, 2:-2].any()
    np.testing.assert_allclose(r2.depth[2:-2, 2:-2], 2.0, atol=1e-4)
    # stitched faces reuse old vertices: some new faces mix old and new vertex indices
    new_faces = mesh.faces[half.n_faces:]
    mixed = (new_faces < half.n_vertices).any(1) & (new_faces >= half.n_vertices).any(1)
    assert mixed.sum() >= H - 2


def test_faces_face_the_camera():
    view = wall_view(16, 16)
    depth = np.full((16, 16), 2.0, np.float32)
    m = first_frame(view, depth)
    n = m.face_normals()
    np.testing.assert_allclose(n, np.tile([0, 0, -1.0], (len(n), 1)), atol=1e-6)  # towards the camera at z=0


def test_edge_filter_drops_depth_discontinuity():
    view = wall_view(64, 64)  # pixel footprint at 3 m: 4.8 cm, diagonal 6.9 cm < delta_edge
    depth = np.full((64, 64), 2.0, np.float32)
    depth[:, 32:] = 3.0  # a 1 m step
    m = first_frame(view, depth)
    assert edge_lengths(m).max() <= 0.1
    # exactly the column of quads across the step is gone: 63 rows x 2 faces
    assert m.n_faces == 2 * 63 * 63 - 2 * 63


@pytest.mark.parametrize("angle_deg", [80.0, 86.0, 89.0])
def test_grazing_angle_filter(angle_deg):
    # a triangle whose normal makes angle_deg with the direction to the camera
    a = np.deg2rad(angle_deg)
    center = np.array([0.0, 0.0, 2.0])
    normal = np.array([0.0, np.sin(a), -np.cos(a)])  # towards the camera at the origin, tilted by a
    u = np.array([1.0, 0.0, 0.0]) * 0.01
    w = np.cross(normal, u)
    verts = np.array([center - u - w, center + u - w, center + w])
    face = np.array([[0, 1, 2]])
    n = np.cross(verts[1] - verts[0], verts[2] - verts[0])
    if n @ normal < 0:
        face = face[:, ::-1]
    cos = np.cos(a)
    keep = stretch_filter(verts, face, np.zeros(3), edge_threshold=1.0, normal_threshold=0.1)
    assert keep[0] == (cos > 0.1)
    # -1 disables the filter
    assert stretch_filter(verts, face, np.zeros(3), 1.0, -1.0)[0]


def test_fusion_drops_grazing_floor_faces():
    # a floor seen at a very shallow angle from a camera 0.05 m above it: far faces are grazing
    view = View(Intrinsics.from_fov(55, 32, 32), look_at([0, 0.05, 0], [0, 0.05, 1]))
    # depth of the plane y = 0 (below the camera) for the lower half of the image
    rays_v = (np.arange(32) + 0.5 - 16) / view.intrinsics.fy
    depth = np.where(rays_v[:, None] > 0, 0.05 / np.maximum(rays_v[:, None], 1e-6), 50.0) * np.ones((1, 32))
    depth = np.minimum(depth, 50.0).astype(np.float32)
    no_filter = fuse(Mesh(), MeshRenderer(Mesh()).render(view), view, np.zeros((32, 32, 3), np.float32), depth,
                     np.ones((32, 32), bool), stretch_removal=False).mesh
    filtered = fuse(Mesh(), MeshRenderer(Mesh()).render(view), view, np.zeros((32, 32, 3), np.float32), depth,
                    np.ones((32, 32), bool), edge_threshold=1e9, normal_threshold=0.1).mesh
    assert filtered.n_faces < no_filter.n_faces
    cam = view.center
    tri = filtered.vertices[filtered.faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    v = cam - tri.mean(1)
    cos = (n * v).sum(1) / np.linalg.norm(n, axis=1) / np.linalg.norm(v, axis=1)
    assert (cos > 0.1).all()

    # a floor face's n·v is the camera height over its distance, 0.05 / d: exactly the floor faces nearer
    # than 0.05 / 0.1 = 0.5 m stay
    def floor_distances(mesh):
        t = mesh.vertices[mesh.faces].astype(np.float64)
        on_floor = np.abs(t[..., 1]).max(1) < 1e-5
        return np.linalg.norm(cam - t[on_floor].mean(1), axis=1)

    all_floor, kept_floor = floor_distances(no_filter), floor_distances(filtered)
    assert all_floor.max() > 1.0 and 0 < len(kept_floor) < len(all_floor)
    assert len(kept_floor) == (all_floor < 0.5).sum() and kept_floor.max() < 0.5


def test_triangulate_grid_counts():
    idx = np.arange(12).reshape(3, 4)
    f = triangulate_grid(idx)
    assert f.shape == (2 * 2 * 3, 3)


def wall_and_square():
    """(view, depth, mesh, region): a head-on wall at 2 m fused from one 32x32 frame, and the central 16x16
    square of the image (a dilated completion mask over observed pixels)."""
    view = wall_view(32, 32)
    depth = np.full((32, 32), 2.0, np.float32)
    region = np.zeros((32, 32), bool)
    region[8:24, 8:24] = True
    return view, depth, first_frame(view, depth), region


def test_completion_replaces_faces_in_dilated_region():
    view, depth, m0, region = wall_and_square()
    r = MeshRenderer(m0).render(view)
    res = fuse(m0, r, view, np.ones((32, 32, 3), np.float32), depth, region)
    assert res.n_removed_faces >= 2 * 15 * 15
    # no double cover: the face count is what one layer needs
    assert res.mesh.n_faces == m0.n_faces - res.n_removed_faces + res.n_new_faces
    r2 = MeshRenderer(res.mesh).render(nudged(view))
    assert not r2.mask[2:-2, 2:-2].any()
    assert r2.rgb[16, 16].min() == pytest.approx(1.0)


def test_old_faces_stay_where_the_new_content_is_filtered_out():
    view, depth, m0, region = wall_and_square()
    r = MeshRenderer(m0).render(view)
    jagged = depth.copy()
    jagged[::2] = 3.0  # every other row 1 m further: every new face has a long edge and is dropped
    res = fuse(m0, r, view, np.ones((32, 32, 3), np.float32), jagged, region)
    assert res.n_removed_faces < 0.25 * 2 * 15 * 15  # only where a stitched border face survived
    # the region stays covered where the new content was dropped (a few pixels at most open up next to the
    # surviving stitched faces, which replace old faces only around their own vertices)
    r2 = MeshRenderer(res.mesh).render(nudged(view))
    assert r2.mask[2:-2, 2:-2].sum() < 0.1 * region.sum()


def test_frustum_candidates_replace_the_same_faces():
    """Replacement restricted to the frustum's faces (the pipeline's culled renderer) removes exactly what
    a search over every face removes, also with geometry beside and behind the view."""
    from text2room.method.render import frustum_faces

    view, depth, m0, region = wall_and_square()
    side = View(view.intrinsics, look_at([0, 0, 0], [1, 0, 0]))
    back = View(view.intrinsics, look_at([0, 0, 0], [0, 0, -1]))
    for v in (side, back):
        m0 = fuse(m0, MeshRenderer(m0).render(v), v, np.zeros((32, 32, 3), np.float32),
                  np.full((32, 32), 1.5, np.float32), np.ones((32, 32), bool)).mesh
    view = nudged(view)  # rays through the wall's vertices would make the hit face a tie
    keep = frustum_faces(m0, view, margin=0.11)
    assert 0 < keep.sum() < 0.7 * m0.n_faces
    args = (np.ones((32, 32, 3), np.float32), depth, region)
    whole = fuse(m0, MeshRenderer(m0).render(view), view, *args)
    culled = fuse(m0, MeshRenderer(m0, keep).render(view), view, *args, candidate_faces=np.flatnonzero(keep))
    assert whole.n_removed_faces >= 2 * 15 * 15 and culled.n_removed_faces == whole.n_removed_faces
    np.testing.assert_array_equal(culled.mesh.faces, whole.mesh.faces)


def test_compiled_replacement_matches_the_array_one():
    """faces_to_replace from camera-frame points (one compiled loop) picks the faces the array code picks."""
    from text2room.method.fusion.mesh import faces_to_replace
    from text2room.method.render import RasterRenderer

    rng = np.random.default_rng(2)
    view = View(Intrinsics.from_fov(60, 40, 32), look_at([0.1, 0.0, 0.0], [0.2, 0.1, 1.0]))
    depth = (2.0 + 0.2 * rng.standard_normal((32, 40))).astype(np.float32)
    mesh = fuse(Mesh(), MeshRenderer(Mesh()).render(view), view, np.zeros((32, 40, 3), np.float32), depth,
                np.ones((32, 40), bool), edge_threshold=10.0).mesh
    raster = RasterRenderer(mesh, None, view, margin=20.0)
    render = raster.render(view)
    region = rng.random((32, 40)) < 0.3
    want = faces_to_replace(mesh, render, view, region, 0.05, candidates=raster.face_index)
    got = faces_to_replace(mesh, render, view, region, 0.05, candidates=raster.face_index,
                           camera_points=raster.camera_points(view))
    assert 0 < want.sum() < mesh.n_faces
    np.testing.assert_array_equal(got, want)


def test_concatenate_renumbers_faces_and_an_empty_list_is_an_empty_mesh():
    a = Mesh(np.eye(3, dtype=np.float32), np.zeros((3, 3), np.float32), np.array([[0, 1, 2]]))
    b = Mesh(np.eye(3, dtype=np.float32) * 2, np.ones((3, 3), np.float32), np.array([[2, 1, 0]]))
    both = Mesh.concatenate([a, b])
    assert both.n_vertices == 6 and both.faces.tolist() == [[0, 1, 2], [5, 4, 3]]
    assert np.array_equal(both.vertices[both.faces[1]], b.vertices[b.faces[0]])
    empty = Mesh.concatenate([])
    assert empty.n_vertices == 0 and empty.n_faces == 0 and empty.faces.shape == (0, 3)


def _random_frame(rng, h, w, yaw, pitch):
    """A frame of a bumpy, stepped surface from an oblique pose, an older surface behind it that the render
    'saw', a fusion mask of blobs plus a few pixels that saw nothing (nearest vertex -1) outside it."""
    from text2room.camera import pose_from_yaw_pitch, unproject

    view = View(Intrinsics.from_fov(58.0, w, h), pose_from_yaw_pitch(rng.normal(size=3), yaw, pitch))
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    depth = 2.0 + 0.01 * jj + 0.3 * (ii > h // 2) + rng.normal(0, 0.02, (h, w)) * (rng.random((h, w)) < 0.3)
    old = unproject(depth * 1.01, view).reshape(-1, 3).astype(np.float32)
    vertices = np.concatenate([rng.normal(size=(5, 3)).astype(np.float32), old])  # (indices need not be pixels)
    nearest = (5 + np.arange(h * w)).reshape(h, w)
    mask = rng.random((h, w)) < 0.4
    mask |= (abs(ii - h / 3) < h / 5) & (abs(jj - w / 2) < w / 4)
    nearest[~mask & (rng.random((h, w)) < 0.05)] = -1
    return vertices, nearest, mask, depth.astype(np.float32), view


@pytest.mark.parametrize("h, w, yaw, pitch", [(37, 53, 31.0, -17.0), (2, 2, 0.0, 0.0), (3, 9, -140.0, 60.0),
                                              (64, 48, 95.0, 5.0)])
def test_compiled_grid_faces_match_the_array_code_bit_for_bit(h, w, yaw, pitch):
    """The compiled vertex, face and stretch-filter pass gives the numpy reference's arrays exactly: the faces
    (order and numbering), the new vertices' pixels and points, the candidate count and the covered pixels."""
    from text2room.method.fusion.mesh import _grid_faces, _grid_faces_arrays

    rng = np.random.default_rng(h * w)
    vertices, nearest, mask, depth, view = _random_frame(rng, h, w, yaw, pitch)
    step = np.median(np.linalg.norm(np.diff(vertices[5:].reshape(h, w, 3), axis=1), axis=-1))
    cases = [(1.5 * step, 0.1, True), (1.5 * step, -1.0, True), (1.5 * step, 0.1, False), (10.0, 0.6, True),
             (0.0, 0.1, True), (np.inf, 0.99, True)]
    for mesh_vertices, m in ((vertices, mask), (vertices, np.zeros_like(mask)), (vertices[:0], np.ones_like(mask))):
        for edge, normal, stretch in cases:
            args = (mesh_vertices, nearest, m, depth, view)
            kw = {"edge_threshold": edge, "normal_threshold": normal, "stretch_removal": stretch}
            got, want = _grid_faces(*args, **kw), _grid_faces_arrays(*args, **kw)
            assert got[3] == want[3]
            for a, b in zip(got[:3] + got[4:], want[:3] + want[4:], strict=True):
                assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    beyond = nearest.copy()
    beyond[~mask] = len(vertices)  # (a render of another mesh)
    if (~mask).any():
        with pytest.raises(ValueError, match="beyond the mesh"):
            _grid_faces(vertices, beyond, mask, depth, view, edge_threshold=1.0, normal_threshold=0.1,
                        stretch_removal=True)
    if h * w > 100:  # the filters and the covered pixels had work to do
        kept = _grid_faces(vertices, nearest, mask, depth, view, edge_threshold=1.5 * step, normal_threshold=0.1,
                           stretch_removal=True)
        assert 0 < len(kept[0]) < kept[3] and kept[4].any()


def test_fuse_frame_is_the_array_code_bit_for_bit(monkeypatch):
    """fuse_frame on the compiled pass returns what it returns on the numpy reference, field for field."""
    from text2room.method.fusion import mesh as fusion
    from text2room.method.render import RasterRenderer

    rng = np.random.default_rng(5)
    view = View(Intrinsics.from_fov(60, 40, 32), look_at([0.1, 0.0, 0.0], [0.3, 0.1, 1.0]))
    depth = (2.0 + 0.2 * rng.standard_normal((32, 40))).astype(np.float32)
    mesh = fuse(Mesh(), MeshRenderer(Mesh()).render(view), view, np.zeros((32, 40, 3), np.float32), depth,
                np.ones((32, 40), bool), edge_threshold=10.0).mesh
    second = View(view.intrinsics, look_at([0.2, 0.05, -0.1], [0.25, 0.1, 1.0]))
    raster = RasterRenderer(mesh, None, second, margin=20.0)
    render = raster.render(second)
    image = rng.random((32, 40, 3))  # float64: converted to float32 colours
    region = rng.random((32, 40)) < 0.5
    jj = np.arange(40)[None]
    new_depth = (render.depth * (1 + 0.01 * rng.standard_normal((32, 40))) + 0.5 * (jj > 30)).astype(np.float32)
    new_depth[render.mask] = 2.0
    for kw in ({}, {"normal_threshold": -1.0}, {"stretch_removal": False}, {"replace_tolerance": None},
               {"candidate_faces": raster.face_index, "camera_points": raster.camera_points(second)}):
        got = fusion.fuse_frame(mesh, render, second, image, new_depth, region, edge_threshold=0.3, **kw)
        with monkeypatch.context() as m:
            m.setattr(fusion, "_grid_faces", fusion._grid_faces_arrays)
            want = fusion.fuse_frame(mesh, render, second, image, new_depth, region, edge_threshold=0.3, **kw)
        for field in ("n_new_faces", "n_new_vertices", "n_removed_faces", "n_filtered_faces"):
            assert getattr(got, field) == getattr(want, field)
        for field in ("new_vertex_pixels", "new_vertices", "new_colors", "new_faces", "replaced"):
            a, b = getattr(got, field), getattr(want, field)
            assert (a is None) == (b is None)
            if a is not None:
                assert a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
        assert got.n_filtered_faces > 0 or kw.get("stretch_removal") is False
        assert got.n_removed_faces > 0 or "replace_tolerance" in kw


def test_live_faces_equal_the_numpy_mask_and_cast():
    """FusedMesh.live_faces (a compiled gather) is faces[alive].astype(dtype), in slot order."""
    from text2room.mesh import Mesh
    from text2room.method.fusion.mesh import FusedMesh

    rng = np.random.default_rng(5)
    m = Mesh(rng.random((30, 3)).astype(np.float32), rng.random((30, 3)).astype(np.float32),
             rng.integers(0, 30, (200, 3)))
    fused = FusedMesh(m)
    dead = rng.random(200) < 0.3
    fused._alive[:200][dead] = False
    fused.n_dead = int(dead.sum())
    for dtype in (np.int64, np.int32):
        got = fused.live_faces(dtype)
        want = m.faces[~dead].astype(dtype)
        assert got.dtype == dtype and got.tobytes() == want.tobytes()
    np.testing.assert_array_equal(fused.to_mesh().faces, m.faces[~dead])


def test_compact_slots_keeps_the_live_mesh_and_room_to_grow():
    """Once the dead slots outnumber the live ones (and 100k), compact_slots drops them: the live mesh is the
    same, every slot is live, and faces can still be appended."""
    from text2room.mesh import Mesh
    from text2room.method.fusion.mesh import FusedMesh

    rng = np.random.default_rng(6)
    m = Mesh(rng.random((50, 3)).astype(np.float32), rng.random((50, 3)).astype(np.float32),
             rng.integers(0, 50, (300_000, 3)))
    fused = FusedMesh(m)
    dead = rng.random(300_000) < 0.6
    fused._alive[:300_000][dead] = False
    fused.n_dead = int(dead.sum())
    before = fused.to_mesh()
    assert fused.compact_slots()
    assert fused.n_slots == fused.n_faces == int((~dead).sum()) and fused.alive.all()
    np.testing.assert_array_equal(fused.view().faces, m.faces[~dead])
    np.testing.assert_array_equal(fused.to_mesh().faces, before.faces)
    assert len(fused._f) >= 2 * fused.n_slots and not fused.compact_slots()
