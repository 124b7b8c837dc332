"""The synthetic depth model's profiles: the realistic one is calibrated to published monocular error."""

from __future__ import annotations

import numpy as np
import pytest

from text2room.camera import Intrinsics, View, pose_from_yaw_pitch
from text2room.config import SyntheticConfig, default_config, update
from text2room.synthetic import SyntheticDepth
from text2room.synthetic.calibration import ROOM_TYPE_PROMPTS, affine_absrel, measure_absrel

K = Intrinsics.from_fov(55.0, 96, 96)
ZERO = dict(first_frame_scale_error=0.0, scale_range=0.0, shift_range=0.0, warp_amplitude=0.0, warp_multiscale=0.0,
            object_offset=0.0, smear_pixels=0.0, smear_fraction=0.0, noise=0.0)


def _view(yaw, pitch=-15.0):
    return View(K, pose_from_yaw_pitch(np.zeros(3), yaw, pitch))


@pytest.mark.slow
def test_realistic_profile_is_calibrated_to_published_error():
    """AbsRel after the best per-frame affine fit in disparity, over random views of every room type: 4.5 % ±
    0.3 % (Depth Anything: 4.3 % relative / 5.6 % metric indoor on NYUv2; Marigold ~5.5 %)."""
    res = measure_absrel(SyntheticConfig(), prompts=ROOM_TYPE_PROMPTS, views_per_room=4, resolution=96)
    assert len(res) == len(ROOM_TYPE_PROMPTS) + 1
    assert 0.042 <= res["mean"] <= 0.048, res
    mild = measure_absrel(SyntheticConfig(profile="mild"), prompts=ROOM_TYPE_PROMPTS[:3], views_per_room=3,
                          resolution=96)
    assert mild["mean"] < 0.015  # the old liar: about a quarter of it


def test_default_profile_is_realistic_and_mild_keeps_the_old_values():
    assert default_config().synthetic.profile == "realistic"
    mild = SyntheticConfig(profile="mild").resolved()
    assert (mild.scale_range, mild.shift_range, mild.warp_amplitude, mild.smear_pixels, mild.noise) == (
        0.5, 0.05, 0.015, 2.0, 0.003)
    assert mild.object_offset == 0.0 and mild.warp_multiscale == 0.0 and mild.same_surface_tolerance == 0.0
    # a field set by hand wins over the profile
    assert SyntheticConfig(profile="mild", noise=0.01).resolved().noise == 0.01
    cfg = update(default_config(), {"synthetic": {"profile": "mild", "object_offset": 1}})
    assert cfg.synthetic.resolved().object_offset == 1.0


def test_unknown_profile_and_bad_values_are_rejected():
    with pytest.raises(ValueError, match="synthetic.profile = 'harsh'"):
        SyntheticConfig(profile="harsh").resolved()
    with pytest.raises(ValueError, match="synthetic.noise"):
        update(default_config(), {"synthetic": {"noise": "loud"}})


def test_affine_absrel_is_zero_for_an_affine_disparity_and_positive_otherwise():
    rng = np.random.default_rng(0)
    ref = rng.uniform(1.0, 5.0, (20, 20))
    assert affine_absrel(1.0 / (0.7 / ref + 0.1), ref) < 1e-12
    assert affine_absrel(ref * (1 + 0.05 * rng.standard_normal(ref.shape)), ref) > 0.02


def test_objects_are_misplaced_against_the_shell_differently_in_each_frame(bedroom, bedroom_gt):
    room, gt = bedroom, bedroom_gt
    cfg = SyntheticConfig(profile="realistic", **{**ZERO, "object_offset": 0.1})
    liar = SyntheticDepth(room, cfg, seed=0, renderer=gt)

    def objects(render):  # object id per pixel, -1 where the ray misses
        return np.where(render.face_ids >= 0, room.face_object[np.maximum(render.face_ids, 0)], -1)

    view = next(v for v in (_view(y) for y in range(0, 360, 20)) if (objects(gt.render(v)) > 0).mean() > 0.2)
    ref = gt.render(view)
    obj = objects(ref)
    image = np.zeros((96, 96, 3), np.float32)
    ratios = []
    for _ in range(2):
        ratio = liar.predict(image, view, np.zeros((96, 96))) / ref.depth
        np.testing.assert_allclose(ratio[obj == 0], 1.0, rtol=1e-5)  # the shell is exact
        per_object = {k: ratio[obj == k] for k in np.unique(obj[obj > 0])}
        for r in per_object.values():  # one offset per object
            np.testing.assert_allclose(r, r[0], rtol=1e-5)
        ratios.append({k: float(r[0]) for k, r in per_object.items()})
    assert any(abs(v - 1.0) > 0.02 for v in ratios[0].values())
    assert ratios[0] != ratios[1]  # drawn anew each frame


def test_the_model_predicts_the_content_the_picture_shows(bedroom, bedroom_gt):
    """Realistic profile: where the picture shows the true surface (the known depth within 20 % of it), the
    prediction follows the truth, not the mesh; where the mesh shows something else, the mesh."""
    room, gt = bedroom, bedroom_gt
    exact = SyntheticDepth(room, SyntheticConfig(profile="realistic", **ZERO), seed=0, renderer=gt)
    view = _view(40.0)
    image = np.zeros((96, 96, 3), np.float32)
    exact.predict(image, view, np.zeros((96, 96)))  # the first frame
    ref = gt.render(view).depth
    known = np.zeros((96, 96), np.float32)
    known[:, :30] = ref[:, :30] * 1.08  # the mesh: the same surface, 8 % too far
    known[:, 30:40] = ref[:, 30:40] * 2.0  # the mesh shows something else (far behind)
    out = exact.predict(image, view, known)
    np.testing.assert_allclose(out[:, :30], ref[:, :30], rtol=1e-5)
    np.testing.assert_allclose(out[:, 30:40], known[:, 30:40], rtol=1e-5)
    mild = SyntheticDepth(room, SyntheticConfig(profile="mild", **ZERO), seed=0, renderer=gt)
    mild.predict(image, view, np.zeros((96, 96)))
    np.testing.assert_allclose(mild.predict(image, view, known)[:, :40], known[:, :40], rtol=1e-5)


def test_multiscale_warp_is_smooth_and_varies_per_frame():
    from text2room.synthetic.backend import multiscale_field

    rng = np.random.default_rng(0)
    a, b = multiscale_field(64, 64, rng), multiscale_field(64, 64, rng)
    assert not np.allclose(a, b)
    stack = np.stack([multiscale_field(64, 64, rng) for _ in range(200)])
    assert 0.7 < stack.std() < 1.3  # unit size over draws
    assert np.abs(np.diff(a, axis=1)).max() < 0.2 * np.abs(a).max() + 0.2  # smooth: no pixel-to-pixel jumps


# ------------------------------------------------------------------ the completion profile (depth inpainting)


@pytest.mark.slow
def test_completion_profile_holds_its_calibration():
    """Masked-region MAE of the completion model against the realistic model after its least-squares scale and
    shift to the known region: 0.63 ± 0.05 (Invisible Stitch on ScanNet: 0.0816 m against 0.1293 m). A subset of
    ``bench/calibrate_completion.py``'s views (one seed, 96 px); the frozen multiplier was found on the whole."""
    from text2room.synthetic.calibration import measure_completion

    res = measure_completion(prompts=ROOM_TYPE_PROMPTS, views_per_room=6, resolution=96, seeds=(0,))
    assert res["views"] == 6 * len(ROOM_TYPE_PROMPTS)
    assert 0.58 <= res["ratio"] <= 0.68, res


def test_completion_profile_reproduces_known_depth_and_errs_more_far_from_it(bedroom, bedroom_gt):
    import cv2

    from text2room.models.ports import conditions_on_known_depth
    from text2room.synthetic.backend import COMPLETION_MODEL, SyntheticCompletionDepth, WorldFrame

    room, gt = bedroom, bedroom_gt
    model = SyntheticCompletionDepth(room, SyntheticConfig(profile="completion"), seed=3, renderer=gt,
                                     frame=WorldFrame(1.0))
    assert conditions_on_known_depth(model) and not conditions_on_known_depth(SyntheticDepth(room, renderer=gt))
    image = np.zeros((96, 96, 3), np.float32)
    far, near, on_known = [], [], []
    for k, yaw in enumerate(range(0, 360, 45)):
        view = _view(float(yaw))
        truth = gt.render(view).depth.astype(np.float64)
        known = truth.copy()
        known[:, 40:] = 0.0  # the right part is new
        model.reset(k + 1)
        out = model.predict(image, view, known.astype(np.float32)).astype(np.float64)
        err = np.abs(np.log(out / truth))
        on_known.append(err[:, :40])
        d = cv2.distanceTransform((known == 0).astype(np.uint8), cv2.DIST_L2, 3)
        near.append(err[(d > 0) & (d <= 2)])
        far.append(err[d >= 3 * COMPLETION_MODEL["reach"] * 96])
    on_known, near, far = (np.concatenate([a.ravel() for a in x]) for x in (on_known, near, far))
    assert np.median(on_known) < 3 * COMPLETION_MODEL["known_error"]  # the known depth, up to a small smooth error
    assert np.median(near) < 0.5 * np.median(far)  # anchored at the border, the error grows away from it
    assert np.median(far) > 0.01


def test_completion_profiles_unconditioned_pass_is_the_realistic_models_prediction(bedroom, bedroom_gt):
    from text2room.synthetic.backend import SyntheticCompletionDepth, WorldFrame

    room, gt = bedroom, bedroom_gt
    completion = SyntheticCompletionDepth(room, SyntheticConfig(profile="completion"), seed=5, renderer=gt,
                                          frame=WorldFrame(1.0))
    realistic = SyntheticDepth(room, SyntheticConfig(profile="realistic"), seed=5, renderer=gt, frame=WorldFrame(1.0))
    view = _view(100.0)
    image = np.zeros((96, 96, 3), np.float32)
    known = gt.render(view).depth.copy()
    known[:, :30] = 0.0
    for model in (completion, realistic):
        model.reset(4)
    conditioned = completion.predict(image, view, known)
    votes = completion.predict(image, view, np.zeros_like(known))  # the votes' pass of the same frame
    np.testing.assert_array_equal(votes, realistic.predict(image, view, known))  # what realistic gives at frame 4
    assert not np.allclose(votes, conditioned)
    first = SyntheticCompletionDepth(room, SyntheticConfig(profile="completion"), seed=5, renderer=gt)
    plain = SyntheticDepth(room, SyntheticConfig(profile="realistic"), seed=5, renderer=gt)
    np.testing.assert_array_equal(first.predict(image, view, np.zeros_like(known)),  # the first frame: monocular
                                  plain.predict(image, view, np.zeros_like(known)))
