"""The pipeline with user-written port implementations (no synthetic world involved)."""

import dataclasses

import numpy as np
import pytest

import text2room
from text2room.camera import camera_rays
from text2room.config import default_config, update


class ConstantInpainter:
    """Paints every unobserved pixel one colour."""

    def __init__(self):
        self.calls = []

    def inpaint(self, image, mask, prompt, negative_prompt, view):
        self.calls.append((prompt, negative_prompt, mask.mean()))
        out = image.copy()
        out[mask] = (0.2, 0.4, 0.6)
        return out


class SphereDepth:
    """The z-depth of a sphere of radius 2 m around the world origin, seen from the view (a closed 'room')."""

    def predict(self, image, view, known_depth):
        c2w = view.camera_to_world
        d = camera_rays(view.intrinsics) @ c2w[:3, :3].T
        o = c2w[:3, 3]
        a = (d * d).sum(-1)
        b = 2 * (d @ o)
        c = o @ o - 4.0
        t = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
        return t.astype(np.float32)


def small_config():
    return update(default_config(), {
        "camera": {"width": 48, "height": 48},
        "trajectory": {"n_images": 3, "max_trajectories": 6},
        "completion": {"max_poses": 3, "samples_per_cell": 4, "score_resolution": 32, "min_unobserved_pixels": 5},
        "postprocess": {"poisson_depth": 6},
        "output": {"save_frames": False, "texture_size": 256},  # the GLB is still written, its texture small
    })


def test_custom_ports_plug_in_and_geometry_follows_their_depth():
    inp, depth = ConstantInpainter(), SphereDepth()
    res = text2room.generate("a round room", None, config=small_config(), trajectory="living_room",
                             inpainter=inp, depth_estimator=depth, progress=False)
    assert inp.calls and inp.calls[0][2] == 1.0  # the first frame is a full mask
    assert any("floor" in p for p, _, _ in inp.calls)  # floor-looking poses got floor prompts
    m = res.mesh
    r = np.linalg.norm(m.vertices, axis=1)
    assert np.median(r) == pytest.approx(2.0, abs=0.1)  # exact depth in: the sphere comes out
    np.testing.assert_allclose(np.median(m.colors, axis=0), [0.2, 0.4, 0.6], atol=0.05)
    assert res.paths == {}


def test_a_port_without_the_method_is_refused():
    with pytest.raises(TypeError, match="inpaint"):
        text2room.Text2RoomPipeline(default_config(), object(), SphereDepth())


def test_bad_depth_from_a_port_is_a_clear_error():
    class Bad(SphereDepth):
        def predict(self, image, view, known_depth):
            d = super().predict(image, view, known_depth)
            d[0, 0] = np.nan
            return d

    with pytest.raises(ValueError, match="NaN"):
        text2room.generate("a room", None, config=small_config(), inpainter=ConstantInpainter(),
                           depth_estimator=Bad(), progress=False)


def test_config_rejects_unknown_and_mistyped_settings():
    with pytest.raises(ValueError, match="unknown setting 'fusion.edge'"):
        update(default_config(), {"fusion": {"edge": 1}})
    with pytest.raises(ValueError, match="camera.width = 'wide', must be an integer"):
        update(default_config(), {"camera": {"width": "wide"}})
    cfg = update(default_config(), {"fusion": {"edge_threshold": 1}})
    assert cfg.fusion.edge_threshold == 1.0 and isinstance(cfg.fusion.edge_threshold, float)
    fast = text2room.fast_config()
    assert fast.camera.width < default_config().camera.width
    assert dataclasses.asdict(default_config())["fusion"]["edge_threshold"] == 0.1


def test_a_run_without_transforms_views_writes_no_transforms(tmp_path):
    """output.transforms_views = 0 is a valid setting: the run finishes and writes no transforms.json."""
    import json

    import text2room
    from text2room.config import default_config, update

    cfg = update(default_config(), {"camera": {"width": 48, "height": 48},
                                    "trajectory": {"max_trajectories": 1, "n_images": 2},
                                    "completion": {"enabled": False}, "postprocess": {"poisson_depth": 6},
                                    "output": {"glb": False, "transforms_views": 0, "save_frames": False}})
    res = text2room.generate("a bedroom with a bed", tmp_path / "run", config=cfg, progress=False)
    assert res.mesh.n_faces > 0 and "transforms" not in res.paths
    assert not (tmp_path / "run" / "transforms.json").exists()
    assert json.loads((tmp_path / "run" / "run.json").read_text())["frames"] >= 1


def test_every_fused_frame_goes_to_the_on_frame_callbacks():
    """The pipeline writes no files: each fused frame goes to its callbacks, with its record, image, fusion mask
    and aligned depth."""
    from text2room import trajectories as traj

    cfg = small_config()
    seen, count = [], []
    frames = traj.frames_for(traj.resolve_trajectory("living_room", "a round room"), "a round room",
                             cfg.negative_prompt, cfg.trajectory.n_images, cfg.trajectory.max_trajectories)
    pipe = text2room.Text2RoomPipeline(cfg, ConstantInpainter(), SphereDepth(), progress=False, on_frame=[
        lambda record, image, mask, depth: seen.append((record, image.shape, mask.dtype, depth.shape)),
        lambda *frame: count.append(1)])
    pipe.run_generation(frames)
    assert seen and [r for r, *_ in seen] == pipe.state.records and len(count) == len(seen)
    assert seen[0][1:] == ((48, 48, 3), np.dtype(bool), (48, 48))


class ConditionedSphereDepth(SphereDepth):
    """A depth-inpainting model of the sphere: exact when it sees known depth; unconditioned (``known_depth`` 0
    everywhere) it bends the sphere by up to 30 % across the image, as no scale and shift can undo."""

    conditions_on_known_depth = True

    def __init__(self):
        self.calls = []

    def predict(self, image, view, known_depth):
        conditioned = bool((known_depth > 0).any())
        self.calls.append(conditioned)
        t = super().predict(image, view, known_depth)
        if conditioned:
            return t
        ramp = np.linspace(0.0, 0.3, t.shape[1], dtype=np.float32)[None]
        return t * (1.0 + ramp * ramp)


def _sphere_run(depth, **settings):
    cfg = update(small_config(), settings)
    return text2room.generate("a round room", None, config=cfg, trajectory="living_room", inpainter=ConstantInpainter(),
                              depth_estimator=depth, progress=False)


class BentSphereDepth(ConditionedSphereDepth):
    """The same model's unconditioned prediction, always (a plain monocular model)."""

    conditions_on_known_depth = False

    def predict(self, image, view, known_depth):
        return super().predict(image, view, np.zeros_like(known_depth))


def test_a_conditioned_models_prediction_is_what_the_alignment_fuses():
    depth = ConditionedSphereDepth()
    res = _sphere_run(depth, fusion={"method": "mesh"})
    assert depth.calls[0] is False and all(depth.calls[1:])  # the first frame knows nothing; later ones condition
    bent = _sphere_run(BentSphereDepth(), fusion={"method": "mesh"})
    err = np.abs(np.linalg.norm(res.mesh.vertices, axis=1) - 2.0)
    err_bent = np.abs(np.linalg.norm(bent.mesh.vertices, axis=1) - 2.0)
    # only the first frame is bent: the later frames' conditioned (exact) predictions reach the mesh
    assert np.median(err) < 0.5 * np.median(err_bent)


def test_consensus_votes_with_a_conditioned_model():
    for votes, per_frame in (("unconditioned", 2), ("conditioned", 1), ("none", 1)):
        depth = ConditionedSphereDepth()
        _sphere_run(depth, fusion={"method": "consensus", "votes": votes})
        later = depth.calls[1:]
        if per_frame == 2:  # each later frame: the conditioned prediction, then an unconditioned one for the votes
            assert later == [True, False] * (len(later) // 2) and len(later) % 2 == 0
        else:
            assert all(later)
    depth = ConditionedSphereDepth()
    _sphere_run(depth, fusion={"method": "mesh", "votes": "unconditioned"})  # mesh fusion takes no votes
    assert all(depth.calls[1:])


def test_votes_from_the_unconditioned_pass_carry_its_error_into_the_mesh():
    # the conditioned prediction repeats the mesh; the unconditioned one is bent: votes from it (and only from
    # it) move the observed vertices off the sphere
    meshes = {v: _sphere_run(ConditionedSphereDepth(), fusion={"votes": v}).mesh for v in ("conditioned", "none",
                                                                                           "unconditioned")}
    spread = {v: float(np.median(np.abs(np.linalg.norm(m.vertices, axis=1) - 2.0))) for v, m in meshes.items()}
    assert spread["conditioned"] < 0.01 and spread["none"] < 0.01  # (the first frame alone is bent)
    assert spread["unconditioned"] > 2 * spread["none"] + 0.01


class CountingSphereDepth(SphereDepth):
    def __init__(self):
        self.known = []

    def predict(self, image, view, known_depth):
        self.known.append(bool((known_depth > 0).any()))
        return super().predict(image, view, known_depth)


def test_an_unconditioned_model_is_called_once_per_frame_and_the_votes_setting_is_ignored():
    a, b = CountingSphereDepth(), CountingSphereDepth()
    ra = _sphere_run(a, fusion={"votes": "unconditioned"})
    rb = _sphere_run(b, fusion={"votes": "none"})
    assert a.known == b.known and a.known[0] is False and all(a.known[1:])  # once a frame, with the known depth
    assert len(a.known) == ra.n_frames
    np.testing.assert_array_equal(ra.mesh.vertices, rb.mesh.vertices)
    np.testing.assert_array_equal(ra.mesh.faces, rb.mesh.faces)


def test_a_bad_conditioning_flag_breaks_the_contract():
    from text2room.errors import PortContractError
    from text2room.run.pipeline import Text2RoomPipeline

    class Odd(SphereDepth):
        conditions_on_known_depth = "yes"

    with pytest.raises(PortContractError, match="conditions_on_known_depth"):
        Text2RoomPipeline(small_config(), ConstantInpainter(), Odd(), progress=False)
