"""The structure stage's depth filter (method.structure.sheet, ``structure.denoise``): per-pixel noise is flattened
into one sheet, depth edges and invalid pixels are kept, and the pipeline uses it only with the stage on."""
import json

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, unproject
from text2room.config import update
from text2room.method.structure import denoise_depth, noise_level


def wall_with_box(size=128, noise=0.0074, seed=0):
    """Exact z-depth of a camera looking at a wall 3 m away with a box 2.4 m away in the middle, and the same with
    relative Gaussian noise."""
    truth = np.full((size, size), 3.0)
    truth[40:90, 50:100] = 2.4
    rng = np.random.default_rng(seed)
    return truth, truth * (1 + noise * rng.standard_normal(truth.shape))


def surface_area(depth, view):
    """Area (m²) of the depth map triangulated at pixel resolution (two triangles per pixel quad), edges of more
    than 10 % dropped."""
    P = unproject(depth, view).reshape(depth.shape + (3,))
    a, b, c, d = P[:-1, :-1], P[:-1, 1:], P[1:, :-1], P[1:, 1:]
    z = depth[:-1, :-1]
    ok = (np.abs(depth[:-1, 1:] - z) < 0.1 * z) & (np.abs(depth[1:, :-1] - z) < 0.1 * z) & \
         (np.abs(depth[1:, 1:] - z) < 0.1 * z)
    A = 0.5 * (np.linalg.norm(np.cross(b - a, c - a), axis=-1) + np.linalg.norm(np.cross(c - d, b - d), axis=-1))
    return float(A[ok].sum())


def test_noise_is_flattened_and_the_area_of_a_noisy_wall_comes_back_to_the_wall():
    view = View(Intrinsics.from_fov(55.0, 512, 512), np.eye(4))
    truth = np.full((512, 512), 3.0)
    noisy = truth * (1 + 0.0074 * np.random.default_rng(1).standard_normal(truth.shape))
    out = denoise_depth(noisy, 5, 0.03)
    assert np.std(np.log(out / truth)) < np.std(np.log(noisy / truth)) / 2.5
    exact = surface_area(truth, view)  # the plane's area in view: (2 * 3 tan 27.5°)², less one pixel each way
    assert abs(exact - (2 * 3 * np.tan(np.radians(27.5)) * 511 / 512) ** 2) < 1e-6 * exact
    assert surface_area(noisy, view) > 3.0 * exact  # crumpled at the scale of a pixel
    assert surface_area(out, view) < 1.7 * exact  # a 2 cm jitter, flattened to 7 mm (pixels 6 mm apart)
    assert surface_area(denoise_depth(noisy, 9, 0.03), view) < 1.2 * exact  # a wider kernel: flatter still


def test_a_depth_edge_stays_where_it_is():
    truth, noisy = wall_with_box()
    out = denoise_depth(noisy, 5, 0.03)
    # the pixels beside the box's edge keep their own side's depth (a blur would mix 2.4 and 3.0 there)
    edges = ((slice(40, 90), slice(49, 51)), (slice(40, 90), slice(99, 101)), (slice(39, 41), slice(50, 100)))
    for rows, cols in edges:
        assert np.max(np.abs(np.log(out[rows, cols] / truth[rows, cols]))) < 0.03
    assert np.median(np.abs(np.log(out / truth))) < np.median(np.abs(np.log(noisy / truth))) / 2


def test_invalid_pixels_stay_and_pull_nothing_and_kernel_one_is_off():
    truth, noisy = wall_with_box(noise=0.0)
    noisy = noisy.astype(np.float32)
    noisy[60, 20] = 0.0
    out = denoise_depth(noisy, 5, 0.03)
    assert out.dtype == np.float32 and out[60, 20] == 0.0
    np.testing.assert_allclose(out[58:63, 18:23][noisy[58:63, 18:23] > 0], 3.0, rtol=1e-6)
    assert denoise_depth(noisy, 1, 0.03) is noisy or np.array_equal(denoise_depth(noisy, 1, 0.03), noisy)
    np.testing.assert_array_equal(denoise_depth(noisy, 5, 0.0), noisy)


def test_the_noise_level_is_estimated_and_sets_the_range():
    """Immerkær's estimate recovers a map's per-pixel noise through a box's depth edges and the curvature of a
    tilted plane's log-depth, and is 0 for an exact one; with ``sigmas`` a noiseless map is left as it is, and a
    noisy one is filtered with ``sigmas`` times its noise (capped by the range)."""
    for sd in (0.0074, 0.003):
        _, noisy = wall_with_box(256, noise=sd, seed=4)
        assert noise_level(noisy) == pytest.approx(sd, rel=0.06)
    u = np.linspace(0, 1, 256)
    tilted = 2.0 + 1.5 * u[None, :] + 0.5 * u[:, None] ** 2  # a curved slope, no noise
    assert noise_level(tilted) < 1e-4 and noise_level(wall_with_box(noise=0.0)[1]) == 0.0
    clean = wall_with_box(noise=0.0)[1].astype(np.float32)
    assert denoise_depth(clean, 7, 0.03, sigmas=4.0) is clean
    truth, noisy = wall_with_box(256, noise=0.003, seed=5)
    adaptive = denoise_depth(noisy, 7, 0.03, sigmas=4.0)
    np.testing.assert_array_equal(adaptive, denoise_depth(noisy, 7, 4.0 * noise_level(noisy)))
    assert np.std(np.log(adaptive / truth)) < np.std(np.log(noisy / truth)) / 2  # still flattened
    np.testing.assert_array_equal(denoise_depth(noisy, 7, 0.005, sigmas=4.0), denoise_depth(noisy, 7, 0.005))


def test_the_noise_is_that_of_the_region_a_frame_adds():
    """A depth-completion model's map: exact where it repeats the known depth, noisy (0.74 %) in the 20 % it adds.
    Over the whole map the median says no noise; over the new region it finds the noise, and the filter flattens
    the new region there. A region under 1 % of the map is too small to say: the whole map counts."""
    truth, noisy = wall_with_box(256, noise=0.0074, seed=6)
    new = np.zeros(truth.shape, bool)
    new[:, :52] = True  # 20 % of the columns
    frame = np.where(new, noisy, truth)
    assert noise_level(frame) < 1e-4
    assert noise_level(frame, new) == pytest.approx(0.0074, rel=0.08)
    err = lambda d: np.std(np.log(d[new] / truth[new]))  # noqa: E731
    assert err(denoise_depth(frame, 7, 0.03, 4.0)) == pytest.approx(err(frame), rel=0.02)  # not filtered
    assert err(denoise_depth(frame, 7, 0.03, 4.0, new)) < err(frame) / 2
    tiny = np.zeros(truth.shape, bool)
    tiny[:20, :20] = True  # 0.6 %
    assert noise_level(frame, tiny) == noise_level(frame)


def test_the_pipeline_filters_only_with_the_stage_on(tmp_path):
    """The round room of the pipeline tests, with noise: the stage on filters the prediction (run.json times it,
    and the mesh differs from the stage with ``denoise = 1``); off, there is no such step."""
    from tests.run.test_pipeline import ConstantInpainter, SphereDepth, small_config

    import text2room

    class NoisySphere(SphereDepth):
        def predict(self, image, view, known_depth):
            d = super().predict(image, view, known_depth)
            rng = np.random.default_rng(int(1000 * abs(float(view.center.sum()))) + d.size)
            return (d * (1 + 0.01 * rng.standard_normal(d.shape))).astype(d.dtype)

    meshes = {}
    for name, structure in (("on", {"enabled": True}), ("raw", {"enabled": True, "denoise": 1}),
                            ("off", {"enabled": False})):
        cfg = update(small_config(), {"structure": {**structure, "correct_mesh": False},
                                      "trajectory": {"max_trajectories": 2}, "completion": {"enabled": False}})
        out = tmp_path / name
        text2room.generate("a round room", out, config=cfg, trajectory="living_room", inpainter=ConstantInpainter(),
                           depth_estimator=NoisySphere(), progress=False)
        per_frame = json.loads((out / "run.json").read_text())["per_frame_ms"]
        assert ("structure_denoise" in per_frame) == (name == "on")
        meshes[name] = (out / "mesh_stage2.ply").read_bytes()
    assert meshes["on"] != meshes["raw"]


def test_a_depth_inpainting_models_independent_votes_are_filtered_as_well(tmp_path, monkeypatch):
    """With a model that conditions on the known depth, consensus's votes are a second, unconditioned prediction:
    it goes through the same filter (otherwise the observed vertices are pulled towards unfiltered noise)."""
    from tests.run.test_pipeline import ConstantInpainter, SphereDepth, small_config

    import text2room
    from text2room.run import pipeline

    class ConditionedSphere(SphereDepth):
        conditions_on_known_depth = True

    calls = []
    real = pipeline.denoise_depth
    monkeypatch.setattr(pipeline, "denoise_depth", lambda d, k, r, s, region=None: calls.append(d.shape)
                        or real(d, k, r, s, region))
    cfg = update(small_config(), {"structure": {"enabled": True, "correct_mesh": False}})
    text2room.generate("a round room", tmp_path / "run", config=cfg, trajectory="living_room",
                       inpainter=ConstantInpainter(), depth_estimator=ConditionedSphere(), progress=False)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    frames = run["frames"] if isinstance(run["frames"], int) else len(run["frames"])
    assert frames > 2 and len(calls) == 2 * frames - 1  # the first frame knows no depth: no votes
