"""`--set`, the registries (alignment and fusion methods, backends), the optional port hooks and the error
hierarchy (issue #13)."""

import json

import numpy as np
import pytest

import text2room
from text2room import api
from text2room.camera import camera_rays
from text2room.cli import main
from text2room.config import choices_of, default_config, fast_config, nested, parse_assignment, update
from text2room.errors import ConfigError, Text2RoomError
from text2room.method import fusion
from text2room.method.depth import alignment
from text2room.models.ports import Closeable, Resettable

TINY = {"camera": {"width": 32, "height": 32}, "trajectory": {"n_images": 2, "max_trajectories": 2},
        "completion": {"enabled": False}, "postprocess": {"poisson": False},
        "output": {"save_frames": False, "glb": False, "transforms_views": 0}}


class FlatInpainter:
    """Paints every unobserved pixel grey; no hooks."""

    def __init__(self):
        self.calls = 0

    def inpaint(self, image, mask, prompt, negative_prompt, view):
        self.calls += 1
        out = image.copy()
        out[mask] = 0.5
        return out


class SphereDepth:
    """The z-depth of a sphere of radius 2 m around the origin; no hooks."""

    def __init__(self):
        self.calls = 0

    def predict(self, image, view, known_depth):
        self.calls += 1
        c2w = view.camera_to_world
        d = camera_rays(view.intrinsics) @ c2w[:3, :3].T
        o = c2w[:3, 3]
        a, b, c = (d * d).sum(-1), 2 * (d @ o), o @ o - 4.0
        return ((-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)).astype(np.float32)


class HookedDepth(SphereDepth):
    """SphereDepth with both optional hooks, recording their calls."""

    def __init__(self):
        super().__init__()
        self.resets, self.closed = [], 0

    def reset(self, frame):
        self.resets.append(frame)

    def close(self):
        self.closed += 1


def tiny_config(**sections):
    cfg = update(default_config(), TINY)
    return update(cfg, sections) if sections else cfg


@pytest.fixture
def registries():
    """Leave the registries as they were."""
    saved = [(r, dict(r)) for r in (alignment.ALIGNMENT_METHODS, fusion.FUSION_METHODS, api.BACKENDS)]
    yield
    for r, before in saved:
        r.clear()
        r.update(before)


def run_cli(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


# ------------------------------------------------------------------------------------------------------ --set
@pytest.mark.parametrize("text,key,value", [
    ("camera.width=256", "camera.width", 256), ("fusion.edge_radius=0.5", "fusion.edge_radius", 0.5),
    ("output.glb=false", "output.glb", False), ("models.start_image=null", "models.start_image", None),
    ("fusion.method=mesh", "fusion.method", "mesh"), ('models.t2i_model="1"', "models.t2i_model", "1"),
    ("models.depth_model=some/model=v2", "models.depth_model", "some/model=v2"),
])
def test_set_values_are_json_when_they_parse_else_text(text, key, value):
    assert parse_assignment(text) == (key, value)
    assert type(parse_assignment(text)[1]) is type(value)


def test_set_writes_into_the_config_over_config_file_fast_and_flags(tmp_path, capsys):
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({**TINY, "camera": {"width": 48, "height": 48}, "fusion": {"method": "consensus"}}))
    out = tmp_path / "o"
    code, _, err = run_cli(["generate", "a bedroom", "--fast", "--config", str(cfg), "--seed", "3",
                            "--set", "camera.width=64", "--set", "fusion.method=mesh", "--set", "seed=5",
                            "--set", "alignment.shift_prior=0", "--out", str(out), "--quiet"], capsys)
    assert code == 0, err
    saved = json.loads((out / "config.json").read_text())
    assert saved["camera"] == {"fov_deg": 55.0, "width": 64, "height": 128}  # --set over --fast over --config
    assert saved["fusion"]["method"] == "mesh" and saved["seed"] == 5  # ... and over --seed
    assert saved["alignment"]["shift_prior"] == 0.0 and isinstance(saved["alignment"]["shift_prior"], float)


@pytest.mark.parametrize("item,needle", [
    ("fusion.metod=mesh", "--set: unknown setting 'fusion.metod' (known: "),
    ("camera.width=5", "--set: camera.width = 5, must be an integer in 16..4096"),
    ("fusion.method=tsdf", "--set: fusion.method = 'tsdf', must be one of consensus, mesh"),
    ("output.glb=yes", "--set: output.glb = 'yes', must be true or false"),
    ("camera.width", "--set: expected SECTION.KEY=VALUE"),
    ("=3", "--set: expected SECTION.KEY=VALUE"),
])
@pytest.mark.parametrize("command", ["generate", "batch"])
def test_a_bad_set_is_one_line_exit_2_and_nothing_is_written(tmp_path, capsys, item, needle, command):
    out = tmp_path / "o"
    spec = tmp_path / "spec.txt"
    spec.write_text("a bedroom\n")
    head = ["generate", "a bedroom"] if command == "generate" else ["batch", str(spec), "--ray", "local"]
    code, _, err = run_cli(head + ["--fast", "--set", "camera.height=64", "--set", item, "--out", str(out)], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith("text2room: error: " + needle), lines[0]
    assert not out.exists()


def test_batch_set_goes_over_config_and_fast_with_paths_made_absolute(tmp_path, monkeypatch):
    import text2room.batch

    seen = {}

    def run_batch(spec, out, **kwargs):
        seen.update(kwargs)
        raise KeyboardInterrupt  # stop here: the batch command answers 130

    monkeypatch.setattr(text2room.batch, "run_batch", run_batch)
    monkeypatch.chdir(tmp_path)
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"camera": {"width": 48}, "fusion": {"method": "mesh"}}))
    assert main(["batch", "spec.txt", "--out", "o", "--fast", "--config", str(cfg), "--set", "camera.width=64",
                 "--set", "models.start_image=start.png"]) == 130
    c = seen["config"]
    assert seen["fast"] is False and c.camera.width == 64 and c.camera.height == 128  # --fast, then --set
    assert c.fusion.method == "mesh" and c.models.start_image == str(tmp_path / "start.png")
    assert c == update(fast_config(update(default_config(), json.loads(cfg.read_text()))),
                       {"camera": {"width": 64}, "models": {"start_image": str(tmp_path / "start.png")}})


def test_the_backend_of_a_config_file_is_the_one_used(tmp_path, registries, capsys):
    built = []

    def toy(prompt, config, first_camera_center):
        built.append(config.backend)
        return api.Backend(FlatInpainter(), SphereDepth())

    api.register_backend("toy", toy)
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({**TINY, "backend": "toy"}))
    code, _, err = run_cli(["generate", "a bedroom", "--config", str(cfg), "--out", str(tmp_path / "o"), "--quiet"],
                           capsys)
    assert code == 0, err
    assert built == ["toy"] and json.loads((tmp_path / "o" / "run.json").read_text())["backend"] == "toy"


# -------------------------------------------------------------------------------------------------- registries
def test_a_registered_alignment_fit_is_used_and_named_in_the_config(registries):
    calls = []

    def half_scale(predicted, rendered, observed, shift_prior=0.0):
        calls.append(shift_prior)
        return 0.5, 0.0

    rng = np.random.default_rng(0)
    predicted = (1.0 + rng.random((40, 40))).astype(np.float32)
    rendered = predicted.copy()
    new = np.zeros((40, 40), bool)
    new[10:30, 10:30] = True
    rendered[new] = 0.0
    with pytest.raises(ConfigError, match="alignment.method = 'half'"):
        update(default_config(), {"alignment": {"method": "half"}})
    alignment.register_alignment_method("half", half_scale)
    cfg = update(default_config(), {"alignment": {"method": "half", "smooth_kernel": 1}})
    out = alignment.align_depth(predicted, rendered, new, cfg.alignment)
    assert calls == [0.003] and out.fitted and (out.scale, out.shift) == (0.5, 0.0)
    np.testing.assert_allclose(out.depth[new], 2.0 * predicted[new], rtol=1e-6)  # γ = 0.5 in disparity
    np.testing.assert_array_equal(out.depth[~new], rendered[~new])


def test_an_unknown_method_or_backend_is_one_line_listing_the_choices(tmp_path):
    a = np.ones((8, 8), np.float32)
    with pytest.raises(ConfigError) as err:
        alignment.align_depth(a, a, np.zeros((8, 8), bool), method="nope")
    assert str(err.value) == "unknown alignment method 'nope' (choose harmonic, least_squares or none)"
    with pytest.raises(ConfigError) as err:
        fusion.fusion_method("tsdf")
    assert str(err.value) == "unknown fusion method 'tsdf' (choose consensus or mesh)"
    with pytest.raises(ConfigError) as err:
        text2room.generate("a bedroom", tmp_path / "o", backend="dream", progress=False)
    assert str(err.value) == "unknown backend 'dream' (choose synthetic or diffusers)"
    assert not (tmp_path / "o").exists()
    with pytest.raises(Text2RoomError, match="reserved"):
        api.register_backend("custom", lambda *a: None)


def test_a_registered_backend_builds_the_ports_of_a_run(registries):
    made = {}

    def toy(prompt, config, first_camera_center):
        made.update(prompt=prompt, seed=config.seed, center=first_camera_center)
        made["ports"] = (FlatInpainter(), SphereDepth())
        return api.Backend(*made["ports"])

    api.register_backend("toy", toy)
    res = text2room.generate("a round room", None, config=tiny_config(seed=7), backend="toy", progress=False)
    inp, depth = made["ports"]
    assert made["prompt"] == "a round room" and made["seed"] == 7 and made["center"].shape == (3,)
    assert inp.calls > 0 and depth.calls == res.n_frames > 0
    assert np.median(np.linalg.norm(res.mesh.vertices, axis=1)) == pytest.approx(2.0, abs=0.1)


def test_a_registered_fusion_method_fuses_the_frames(registries):
    calls = []

    def counted(*args, **kwargs):
        calls.append(kwargs["normal_threshold"])
        return fusion.fuse_frame(*args, **kwargs)

    fusion.register_fusion_method("counted", counted)
    runs = {}
    for method in ("counted", "mesh"):
        runs[method] = text2room.generate("a round room", None, config=tiny_config(fusion={"method": method}),
                                          inpainter=FlatInpainter(), depth_estimator=SphereDepth(), progress=False)
    assert len(calls) == runs["counted"].n_frames > 0
    np.testing.assert_array_equal(runs["counted"].mesh.vertices, runs["mesh"].mesh.vertices)  # fused as 'mesh'
    np.testing.assert_array_equal(runs["counted"].mesh.faces, runs["mesh"].mesh.faces)


def test_enum_settings_take_their_choices_from_the_literal_or_the_registry(registries):
    import dataclasses
    import typing

    from text2room.config import DEVICES, ModelsConfig, RenderConfig, Text2RoomConfig

    hints = typing.get_type_hints(ModelsConfig)
    device = {f.name: f for f in dataclasses.fields(ModelsConfig)}["device"]
    assert choices_of(hints["device"], device) == DEVICES == ("auto", "cuda", "mps", "cpu")
    renderer = dataclasses.fields(RenderConfig)[0]
    assert choices_of(typing.get_type_hints(RenderConfig)["frame_renderer"], renderer) == ("raster", "raycast")
    backend = {f.name: f for f in dataclasses.fields(Text2RoomConfig)}["backend"]
    api.register_backend("toy", lambda *a: None)
    assert choices_of(str, backend) == ("synthetic", "diffusers", "toy", "custom")
    with pytest.raises(ConfigError, match=r"^config: models.device = 'tpu', must be one of auto, cuda, mps, cpu$"):
        update(default_config(), {"models": {"device": "tpu"}})
    assert update(default_config(), nested("render.frame_renderer", "raycast")).render.frame_renderer == "raycast"


# ---------------------------------------------------------------------------------------- optional port hooks
def test_ports_without_hooks_work_and_hooks_are_called_when_present():
    assert not isinstance(SphereDepth(), Resettable) and not isinstance(SphereDepth(), Closeable)
    hooked = HookedDepth()
    assert isinstance(hooked, Resettable) and isinstance(hooked, Closeable)

    class ResetIsNone(SphereDepth):
        reset = None

    assert not isinstance(ResetIsNone(), Resettable)
    plain = text2room.generate("a round room", None, config=tiny_config(), inpainter=FlatInpainter(),
                               depth_estimator=SphereDepth(), progress=False)
    res = text2room.generate("a round room", None, config=tiny_config(), inpainter=FlatInpainter(),
                             depth_estimator=hooked, progress=False)
    assert hooked.closed == 1  # once, before Poisson
    r = hooked.resets  # before every frame, with the frames fused so far
    assert res.n_frames > 0 and r[0] == 0 and r == sorted(r)
    assert set(range(res.n_frames)) <= set(r) <= set(range(res.n_frames + 1))
    np.testing.assert_array_equal(res.mesh.vertices, plain.mesh.vertices)


def test_start_frame_inpainter_forwards_only_what_it_declares():
    from text2room.models import StartFrameInpainter

    class Inner(FlatInpainter):
        model_id, frame = "some/model", 0
        pipe = object()

        def reset(self, frame):
            self.frame = frame

        def close(self):
            self.closed = True

    inner = Inner()
    sf = StartFrameInpainter(inner)
    sf.reset(3)
    assert sf.frame == 3 and sf.model_id == "some/model" and sf.started
    assert not hasattr(sf, "pipe")  # no blanket forwarding
    sf.close()
    assert inner.closed
    bare = StartFrameInpainter(FlatInpainter())  # an inner without hooks
    bare.reset(2)
    bare.close()
    assert bare.started


# ----------------------------------------------------------------------------------------------------- errors
def test_every_error_class_derives_from_the_one_base_with_an_exit_code():
    from text2room.errors import PortContractError
    from text2room.evaluate import MetricUnavailable
    from text2room.models import DeviceNotAvailableError, ModelNotAvailableError, StartImageError
    from text2room.trajectories import TrajectoryError

    codes = {ConfigError: 2, PortContractError: 4, TrajectoryError: 2, StartImageError: 2,
             DeviceNotAvailableError: 2, ModelNotAvailableError: 3, MetricUnavailable: 3}
    for cls, code in codes.items():
        assert issubclass(cls, Text2RoomError) and issubclass(cls, ValueError) and cls.exit_code == code, cls
    for cls in (DeviceNotAvailableError, ModelNotAvailableError, MetricUnavailable):
        assert issubclass(cls, RuntimeError), cls
    assert str(ModelNotAvailableError("a/b", "--depth-model", "no such folder")).count("\n") == 0


# --------------------------------------------------------------------------------------- the synthetic world
def test_the_world_makes_one_frame_for_both_ports_and_anchors_it():
    from text2room.config import SyntheticConfig
    from text2room.synthetic import synthetic_world
    from text2room.synthetic.backend import first_frame_scale

    c0 = np.array([0.2, 0.0, -0.1])
    room, inpainter, depth = synthetic_world("a kitchen", SyntheticConfig(), seed=4, anchor=c0)
    assert inpainter.frame is depth.frame
    assert depth.frame.scale == depth.first_frame_scale == first_frame_scale(SyntheticConfig().resolved(), 4)
    np.testing.assert_array_equal(depth.frame.anchor, c0)
    depth.frame.anchor_at([9.0, 9.0, 9.0])  # the first anchor stays
    np.testing.assert_array_equal(depth.frame.anchor, c0)
    _, _, lazy = synthetic_world("a kitchen", SyntheticConfig(), seed=4)
    assert lazy.frame.anchor is None


def test_a_third_fusion_method_plugs_in_through_the_registry_without_editing_the_pipeline(registries):
    """A FusionMethod of our own, registered by name: the pipeline asks it for its frustum margin, hands it each
    frame with the frame's own votes (it says it wants them), and applies what it returns."""
    calls, margins = [], []

    class Recording(fusion.FusionMethod):
        uses_votes = True

        def frustum_margin(self, config):
            margins.append(config.edge_threshold)
            return super().frustum_margin(config)

        def fuse(self, frame):
            calls.append((frame.votes is not None, frame.votes_fit is not None, int(frame.new_region.sum())))
            return fusion.MeshFusion().fuse(frame)

    fusion.register_fusion_method("recording", Recording())
    runs = {}
    for method in ("recording", "mesh"):
        runs[method] = text2room.generate("a round room", None, config=tiny_config(fusion={"method": method}),
                                          inpainter=FlatInpainter(), depth_estimator=SphereDepth(), progress=False)
    assert len(calls) == runs["recording"].n_frames > 1 and margins
    assert calls[0][:2] == (True, False)  # the first frame: a prediction, nothing observed to fit it to
    assert all(v for v, _, _ in calls) and any(fit for _, fit, _ in calls[1:])  # later frames: fitted votes
    np.testing.assert_array_equal(runs["recording"].mesh.vertices, runs["mesh"].mesh.vertices)
    assert isinstance(fusion.fusion_method("consensus"), fusion.ConsensusFusion)
    assert fusion.fusion_method("mesh").uses_votes is False
