"""Consensus fusion: vertices seen again move to the weighted mean of their observations along the rays."""

from __future__ import annotations

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, look_at, unproject
from text2room.mesh import Mesh
from text2room.method.fusion.consensus import depth_edge_distance, observation_weights, refine_vertices
from text2room.method.fusion.mesh import fuse
from text2room.method.render import MeshRenderer

K = Intrinsics.from_fov(60.0, 48, 48)
VIEW = View(K, look_at(np.zeros(3), np.array([0.0, 0.0, 1.0])))  # OpenCV frame = world frame here


def _wall(z=2.0):
    """The first frame: a wall at z-depth ``z`` fused from ``VIEW`` (weights: one head-on observation)."""
    render = MeshRenderer(Mesh()).render(VIEW)
    depth = np.full((48, 48), z, np.float32)
    res = fuse(Mesh(), render, VIEW, np.full((48, 48, 3), 0.5, np.float32), depth, np.ones((48, 48), bool))
    w = observation_weights(depth, VIEW).ravel()[res.new_vertex_pixels]
    return res.mesh, w


def test_weights_follow_distance_angle_and_depth_edges():
    w = observation_weights(np.full((48, 48), 2.0), VIEW)
    centre = w[24, 24]
    assert centre == pytest.approx(np.cos(np.arctan(0.5 / K.fx)) / 4.0, rel=0.02)  # head-on at 2 m: 1 / z²
    far = observation_weights(np.full((48, 48), 4.0), VIEW)[24, 24]
    assert far == pytest.approx(centre / 4.0, rel=1e-3)
    step = np.full((48, 48), 2.0)
    step[:, 24:] = 3.0  # a depth edge between columns 23 and 24
    ws = observation_weights(step, VIEW, edge_radius=0.1)
    assert ws[24, 23] == 0.0 and ws[24, 24] == 0.0 and ws[24, 10] > 0.9 * centre
    d = depth_edge_distance(step)
    assert d[5, 23] == 0 and d[5, 20] == pytest.approx(3.0, rel=0.05)  # (a 3x3-mask distance transform)


def test_an_equal_weight_observation_moves_a_vertex_halfway_along_its_ray():
    mesh, w = _wall(2.0)
    render = MeshRenderer(mesh).render(VIEW)
    pred = np.full((48, 48), 2.2)
    pw = observation_weights(np.full((48, 48), 2.0), VIEW)  # the same weight each vertex was created with
    out, w2, moved = refine_vertices(mesh, w, render, VIEW, pred, pw, observed=np.ones((48, 48), bool))
    assert moved >= 0.95 * mesh.n_vertices  # (the outermost ring projects where the render has no surface)
    centre = np.argmin(np.linalg.norm(mesh.vertices[:, :2], axis=1))
    assert out.vertices[centre, 2] == pytest.approx(2.1, abs=2e-3)
    # along the ray: the direction from the camera is unchanged
    a = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    b = out.vertices / np.linalg.norm(out.vertices, axis=1, keepdims=True)
    np.testing.assert_allclose(a, b, atol=1e-5)
    assert (w2 >= w).all() and (w2 > w).mean() > 0.95
    np.testing.assert_array_equal(mesh.vertices[centre], _wall(2.0)[0].vertices[centre])  # inputs untouched


def test_unseen_and_unobserved_vertices_stay():
    mesh, w = _wall(2.0)
    render = MeshRenderer(mesh).render(VIEW)
    observed = np.zeros((48, 48), bool)
    observed[:, :24] = True  # only the left half of the picture is observed
    out, _, moved = refine_vertices(mesh, w, render, VIEW, np.full((48, 48), 2.2), np.ones((48, 48)),
                                    observed=observed)
    from text2room.camera import project

    right = project(mesh.vertices, VIEW)[0][:, 0] >= 24
    np.testing.assert_array_equal(out.vertices[right], mesh.vertices[right])
    assert 0 < moved < mesh.n_vertices
    # a frame whose render sees another surface in front (occluded vertices) moves nothing
    front = Mesh(unproject(np.full((48, 48), 1.0), VIEW).reshape(-1, 3).astype(np.float32),
                 np.zeros((48 * 48, 3), np.float32), mesh.faces)
    both = Mesh.concatenate([mesh, front])
    r = MeshRenderer(both).render(VIEW)
    out, _, moved = refine_vertices(both, np.concatenate([w, w]), r, VIEW, np.full((48, 48), 1.1), np.ones((48, 48)),
                                    observed=np.ones((48, 48), bool))
    np.testing.assert_array_equal(out.vertices[: mesh.n_vertices], mesh.vertices)


def test_independent_predictions_average_out():
    """n frames with independent errors: the wall's error shrinks like 1 / sqrt(n + 1)."""
    rng = np.random.default_rng(0)
    mesh, w = _wall(2.0)
    # the first frame's own error
    noisy = Mesh(mesh.vertices * (1 + 0.02 * rng.standard_normal((mesh.n_vertices, 1))).astype(np.float32),
                 mesh.colors, mesh.faces)
    first_err = np.std(noisy.vertices[:, 2] - 2.0)
    weights = w.copy()
    for _ in range(15):
        render = MeshRenderer(noisy).render(VIEW)
        pred = 2.0 * (1 + 0.02 * rng.standard_normal((48, 48)))
        noisy, weights, _ = refine_vertices(noisy, weights, render, VIEW, pred,
                                            observation_weights(np.full((48, 48), 2.0), VIEW),
                                            observed=np.ones((48, 48), bool), max_weight=1e9)
    err = np.std(noisy.vertices[:, 2] - 2.0)
    assert err < 0.4 * first_err  # 1 / sqrt(16) = 0.25, with some slack for the visibility test


def test_an_unknown_fusion_method_is_refused_before_any_work():
    from text2room.config import default_config, update
    from text2room.run.pipeline import Text2RoomPipeline

    class Never:
        def inpaint(self, *a):
            raise AssertionError("no work may start")

        predict = inpaint

    import dataclasses

    with pytest.raises(ValueError, match="fusion.method = 'tsdf', must be one of consensus, mesh"):
        update(default_config(), {"fusion": {"method": "tsdf"}})
    cfg = default_config()
    cfg = dataclasses.replace(cfg, fusion=dataclasses.replace(cfg.fusion, method="tsdf"))  # past update()
    with pytest.raises(ValueError, match="fusion.method = 'tsdf', must be one of consensus, mesh"):
        Text2RoomPipeline(cfg, Never(), Never())


def test_compiled_refinement_matches_the_array_one():
    """refine_vertices on a RasterRenderer's camera-frame points (one compiled loop) moves the same vertices
    to the same places as the array code, and keeps those points in step with the vertices."""
    from text2room.camera import to_camera
    from text2room.method.render import RasterRenderer

    rng = np.random.default_rng(1)
    mesh, w = _wall(2.0)
    mesh = Mesh(mesh.vertices * (1 + 0.02 * rng.standard_normal((mesh.n_vertices, 1))).astype(np.float32),
                mesh.colors, mesh.faces)
    observed = np.ones((48, 48), bool)
    observed[:10] = False
    pred = 2.0 * (1 + 0.03 * rng.standard_normal((48, 48)))
    pw = observation_weights(np.full((48, 48), 2.0), VIEW) * rng.uniform(0, 1, (48, 48))
    raster = RasterRenderer(mesh, None, VIEW, margin=0.2)
    render = raster.render(VIEW)
    want, want_w, want_n = refine_vertices(mesh, w, render, VIEW, pred, pw, observed=observed, max_weight=7.0,
                                           candidate_faces=raster.face_index)
    got = mesh.copy()
    got_w = w.copy()
    points = RasterRenderer(got, None, VIEW, margin=0.2).camera_points(VIEW).copy()
    _, _, n = refine_vertices(got, got_w, render, VIEW, pred, pw, observed=observed, max_weight=7.0,
                              candidate_faces=raster.face_index, inplace=True, camera_points=points)
    assert n == want_n and 0 < n < mesh.n_vertices
    np.testing.assert_allclose(got.vertices, want.vertices, atol=1e-6)
    np.testing.assert_allclose(got_w, want_w, rtol=1e-12)
    np.testing.assert_allclose(points, to_camera(got.vertices, VIEW), atol=1e-6)


@pytest.mark.parametrize("h, w", [(48, 48), (2, 2), (3, 17), (31, 64)])
def test_compiled_weights_match_the_array_code_bit_for_bit(h, w):
    """observation_weights (one compiled loop) gives the numpy reference's array exactly: oblique views, depth
    steps, the border's one-sided gradients, a flat map without edges, and e0 as a Python float, an int and a
    numpy float64 (which numpy's promotion divides in float64, not float32)."""
    from text2room.camera import pose_from_yaw_pitch
    from text2room.method.fusion.consensus import _observation_weights_arrays

    rng = np.random.default_rng(h * w)
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    stepped = 1.5 + 0.02 * jj + 0.8 * (ii > h // 2) + 0.05 * rng.standard_normal((h, w))
    near = np.where(rng.random((h, w)) < 0.1, 1e-4, stepped)  # (clamped to 1 mm)
    for k, depth in enumerate((stepped, stepped.astype(np.float32), np.full((h, w), 2.0), near)):
        view = View(Intrinsics.from_fov(50.0 + 10 * k, w, h), pose_from_yaw_pitch(rng.normal(size=3),
                                                                                  rng.uniform(-180, 180), 20.0))
        for edge_radius in (0.02, 0.3, 1, np.float64(0.05), 0.0):
            got = observation_weights(depth, view, edge_radius)
            want = _observation_weights_arrays(depth, view, edge_radius)
            assert got.dtype == want.dtype and got.shape == want.shape and np.array_equal(got, want)
    assert 0 < observation_weights(stepped, VIEW if h == w == 48 else view).max()


def test_compiled_depth_edges_match_the_array_code():
    from text2room.method.fusion.consensus import _depth_edges_arrays, depth_edges

    rng = np.random.default_rng(4)
    for h, w in ((48, 48), (1, 5), (7, 1), (2, 2), (33, 20)):
        depth = np.exp(rng.normal(0, 0.04, (h, w))) * (1 + (rng.random((h, w)) < 0.1))
        depth[rng.random((h, w)) < 0.05] = 0.0  # (clamped to 1 µm)
        for threshold in (0.05, 0.01, np.float32(0.2), 10.0):
            got, want = depth_edges(depth, threshold), _depth_edges_arrays(depth, threshold)
            assert got.dtype == want.dtype and np.array_equal(got, want)
    assert depth_edges(depth, 0.05).any() and not depth_edges(np.ones((4, 4))).any()
