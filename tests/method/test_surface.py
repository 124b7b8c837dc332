import numpy as np
import trimesh

from text2room.mesh import Mesh, box_mesh
from text2room.method.surface import (
    clean_mesh,
    fill_small_holes,
    first_faces,
    is_watertight,
    poisson_cell_size,
    poisson_reconstruct,
    remove_non_manifold_edges,
    vertex_normals,
    voxel_average,
    watertight_parts,
)


def dense_room(hole=True):
    tm = trimesh.creation.box(extents=[4.0, 2.6, 4.4]).subdivide_to_size(0.1)
    tm.invert()  # normals into the room
    m = Mesh(tm.vertices, np.tile([0.8, 0.2, 0.1], (len(tm.vertices), 1)), tm.faces)
    if hole:
        c = m.vertices[m.faces].mean(1)
        m = m.remove_faces((c[:, 0] > 1.99) & (np.abs(c[:, 1]) < 0.4) & (np.abs(c[:, 2]) < 0.4))
    return m


def test_clean_removes_duplicates_degenerates_and_small_parts():
    room = dense_room(hole=False)
    speck = box_mesh([0, 0, 0], [0.01, 0.01, 0.01])
    f = room.faces
    dup = Mesh(room.vertices, room.colors, np.concatenate([f, f[:10], [[0, 0, 1]]]))
    m = clean_mesh(Mesh.concatenate([dup, speck]), min_component_faces=50)
    assert m.n_faces == room.n_faces
    assert is_watertight(m)


def test_poisson_closes_a_hole_and_is_watertight():
    room = dense_room(hole=True)
    assert not is_watertight(room)
    out = poisson_reconstruct(room, depth=7)
    assert is_watertight(out)
    lo, hi = out.bounds()
    np.testing.assert_allclose(hi - lo, [4.0, 2.6, 4.4], atol=0.1)
    # colours carried over
    assert np.abs(out.colors.mean(0) - [0.8, 0.2, 0.1]).max() < 0.05


def test_voxel_average_means_per_voxel_and_orientation():
    # voxels of 0.5 anchored at the minimum corner (0, 0, 0): two points facing +z in voxel (0,0,0), one
    # facing +x in (1,0,0), and two facing +z and -z in (0,0,1): the two sides of a thin part stay apart
    p = np.array([[0.0, 0, 0], [0.2, 0.4, 0.1], [0.7, 0.1, 0.1], [0.1, 0.1, 0.6], [0.2, 0.1, 0.7]])
    c = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1, 1, 1.0], [0, 0, 0.0]])
    n = np.array([[0, 0, 1.0], [0, 0.6, 0.8], [1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]])
    vp, vc, vn = voxel_average(p, c, n, 0.5)
    # grid index order, then class: (0,0,0) +z; (0,0,1) -z, +z; (1,0,0) +x
    np.testing.assert_allclose(vp, [[0.1, 0.2, 0.05], [0.2, 0.1, 0.7], [0.1, 0.1, 0.6], [0.7, 0.1, 0.1]])
    np.testing.assert_allclose(vc, [[0.5, 0.5, 0], [0, 0, 0], [1, 1, 1], [0, 0, 1]])
    np.testing.assert_allclose(vn, [[0, 0.6 / np.hypot(0.6, 1.8), 1.8 / np.hypot(0.6, 1.8)], [0, 0, -1], [0, 0, 1],
                                    [1, 0, 0]])
    # the input order does not change the result's values
    perm = np.array([4, 2, 0, 3, 1])
    for a, b in zip(voxel_average(p[perm], c[perm], n[perm], 0.5), (vp, vc, vn), strict=True):
        np.testing.assert_allclose(a, b)
    assert voxel_average(p, c, n, 0.0)[0] is p  # size 0: unchanged


def test_poisson_cell_size_is_the_octree_cube_over_two_to_the_depth():
    p = np.array([[0.0, 0, 0], [4.0, 2.6, 1.0]])
    assert poisson_cell_size(p, 8) == 1.1 * 4.0 / 256


def test_voxel_averaged_poisson_keeps_the_room_and_is_watertight():
    room = dense_room(hole=True)
    out = poisson_reconstruct(room, depth=7, voxel_cells=2.0)
    assert is_watertight(out)
    lo, hi = out.bounds()
    np.testing.assert_allclose(hi - lo, [4.0, 2.6, 4.4], atol=0.1)
    again = poisson_reconstruct(room, depth=7, voxel_cells=2.0)
    np.testing.assert_array_equal(out.vertices, again.vertices)
    np.testing.assert_array_equal(out.faces, again.faces)


def test_vertex_normals_point_inward():
    room = dense_room(hole=False)
    n = vertex_normals(room)
    used = np.linalg.norm(n, axis=1) > 0
    # inward: normal . position < 0 for a room centred at the origin
    assert ((n[used] * room.vertices[used]).sum(1) < 0).all()


def test_pinched_surface_is_repaired_to_watertight():
    # two closed boxes that share one edge: that edge has four faces (a marching-cubes pinch)
    a = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]]).subdivide()
    b = trimesh.creation.box(bounds=[[1, 1, 0], [2, 2, 1]]).subdivide()
    tm = trimesh.util.concatenate([a, b])
    tm.merge_vertices()
    edges, counts = np.unique(tm.edges_sorted, axis=0, return_counts=True)
    assert (counts == 4).any()
    m = Mesh(tm.vertices, np.full((len(tm.vertices), 3), 0.5), tm.faces)
    assert not is_watertight(m)
    fixed = watertight_parts(m)
    assert is_watertight(fixed)
    assert fixed.n_faces >= m.n_faces - 8  # only the faces at the pinch were touched


def test_fill_small_holes_closes_a_missing_face_with_the_right_orientation():
    tm = trimesh.creation.icosphere(subdivisions=2)
    m = Mesh(tm.vertices, np.zeros((len(tm.vertices), 3)), tm.faces[1:])  # one face missing
    assert not is_watertight(m)
    filled = fill_small_holes(m)
    assert is_watertight(filled) and filled.to_trimesh().is_winding_consistent


def _random_mesh(seed=0, n=300, m=900):
    rng = np.random.default_rng(seed)
    return Mesh(rng.normal(size=(n, 3)), rng.uniform(size=(n, 3)), rng.integers(0, n, size=(m, 3)))


def test_mesh_kernels_equal_the_numpy_expressions_bit_for_bit():
    from text2room.geometry import face_crosses, triangles
    from text2room.method._surface_kernels import kernels

    m = _random_mesh()
    crosses = face_crosses(triangles(m.vertices, m.faces))
    area2 = np.empty(m.n_faces)
    kernels().face_area2(m.vertices, m.faces, area2)
    assert np.array_equal(area2, np.linalg.norm(crosses, axis=1))
    sums = np.zeros((m.n_vertices, 3))
    kernels().vertex_cross_sums(m.vertices, m.faces, sums)
    expected = np.zeros((m.n_vertices, 3))
    for k in range(3):
        np.add.at(expected, m.faces[:, k], crosses)
    assert np.array_equal(sums, expected)


def test_first_faces_is_numpys_unique_first_index():
    faces = np.random.default_rng(1).integers(0, 6, size=(2000, 3))  # many repeats, in every corner order
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    expected = np.zeros(len(faces), bool)
    expected[first] = True
    assert 50 < expected.sum() < 1000
    assert np.array_equal(first_faces(faces, 6), expected)
    assert first_faces(np.zeros((0, 3), np.int64), 0).shape == (0,)


def test_non_manifold_edge_keeps_its_two_largest_faces():
    # four fans on the edge (0, 1), of areas 1, 2, 3 and 4 (apex at height 1..4 over a unit edge, / 2);
    # plus a zero-area face elsewhere
    v = [[0, 0, 0], [1, 0, 0]] + [[0.5, h * np.cos(a), h * np.sin(a)] for h, a in ((2, 0), (4, 1.5), (6, 3), (8, 4.5))]
    v += [[5, 5, 5], [6, 6, 6], [7, 7, 7]]  # collinear
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5], [6, 7, 8]])
    m = Mesh(np.array(v, float), np.full((len(v), 3), 1.5), faces)
    out = remove_non_manifold_edges(m)
    assert out.faces.tolist() == [[0, 1, 4], [1, 0, 5]]
    assert out.n_vertices == m.n_vertices and out.colors.max() == 1.0  # vertices kept, colours clipped as open3d


def test_non_manifold_removal_agrees_with_open3d_where_the_order_does_not_matter():
    a = trimesh.creation.box(bounds=[[0, 0, 0], [1, 1, 1]]).subdivide()
    b = trimesh.creation.box(bounds=[[1, 1, 0], [2, 2.5, 1]]).subdivide()
    tm = trimesh.util.concatenate([a, b])
    tm.merge_vertices()
    m = Mesh(tm.vertices, np.full((len(tm.vertices), 3), 0.5), tm.faces)
    ours = remove_non_manifold_edges(m)
    o = m.to_open3d()
    o.remove_non_manifold_edges()
    assert ours.n_faces < m.n_faces
    assert np.array_equal(ours.faces, np.asarray(o.triangles))


def test_write_ply_is_trimeshs_ply_and_reads_back(tmp_path):
    from text2room.exports.formats import ply_run_id, write_ply

    m = _random_mesh(2)
    m.colors[0] = [-0.2, 0.5, 1.3]  # clipped
    for run_id in (None, "abc123"):
        path = write_ply(m, tmp_path / "m.ply", run_id)
        data = path.read_bytes()
        expected = m.to_trimesh().export(file_type="ply")
        if run_id is not None:
            cut = expected.index(b"\n", expected.index(b"format")) + 1
            expected = expected[:cut] + f"comment text2room run_id {run_id}\n".encode() + expected[cut:]
        assert data == expected
        assert ply_run_id(path) == run_id
    back = trimesh.load(str(path), process=False)
    assert np.array_equal(back.faces, m.faces) and np.array_equal(np.asarray(back.vertices, np.float32), m.vertices)
    assert np.array_equal(back.visual.vertex_colors[:, :3], (np.clip(m.colors, 0, 1) * 255).round().astype(np.uint8))


def test_half_edge_counts_are_those_of_numpys_unique():
    from text2room.method.surface import _half_edges

    f = np.random.default_rng(3).integers(0, 40, size=(400, 3))
    half, shared, forward = _half_edges(f, 40)
    a, b = half[:, 0], half[:, 1]
    _, inverse, counts = np.unique(np.minimum(a, b) * 40 + np.maximum(a, b), return_inverse=True, return_counts=True)
    assert np.array_equal(shared, counts[inverse])
    assert np.array_equal(forward, np.bincount(inverse, weights=(a < b))[inverse])


def test_face_components_are_scipys_labels():
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from text2room.method.surface import face_components

    rng = np.random.default_rng(4)
    n = 500
    f = rng.integers(0, n, size=(300, 3))
    rows, cols = np.concatenate([f[:, 0], f[:, 1]]), np.concatenate([f[:, 1], f[:, 2]])
    _, vertex_label = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)), directed=False)
    m = Mesh(rng.normal(size=(n, 3)), np.zeros((n, 3)), f)
    assert np.array_equal(face_components(m), vertex_label[f[:, 0]])


def test_compact_keeps_the_used_vertices_in_order_and_renumbers_the_faces():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(50, 3)).astype(np.float32)
    c = rng.uniform(size=(50, 3)).astype(np.float32)
    f = rng.integers(5, 45, size=(80, 3))  # vertices 0-4 and 45-49 unused, some others too
    m = Mesh(v, c, f).compact()
    used = np.zeros(50, bool)
    used[f.ravel()] = True
    assert m.n_vertices == used.sum() <= 40
    np.testing.assert_array_equal(m.vertices, v[used])
    np.testing.assert_array_equal(m.colors, c[used])
    np.testing.assert_array_equal(m.vertices[m.faces], v[f])  # the same triangles
    assert m.faces.dtype == np.int64 and m.faces.flags.c_contiguous
    assert Mesh(v, c, np.zeros((0, 3), np.int64)).compact().n_vertices == 0
