import numpy as np
import trimesh

from text2room.mesh import Mesh, box_mesh
from text2room.postprocess import (
    clean_mesh,
    fill_small_holes,
    is_watertight,
    poisson_reconstruct,
    vertex_normals,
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
