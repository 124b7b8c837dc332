"""Real-model adapters on tiny random models built offline (see tests/models/tiny_models.py). CPU only, no network."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("transformers")

import huggingface_hub.constants  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import tiny_models  # noqa: E402

from text2room.models import (  # noqa: E402
    DeviceNotAvailableError,
    DiffusersInpainter,
    ModelNotAvailableError,
    StartFrameInpainter,
    StartImageError,
    TransformersDepth,
    detect_output_kind,
    load_backend,
    load_start_image,
    resolve_device,
)
from text2room.models.common import require  # noqa: E402
from text2room.models.diffusers_inpainter import align_mask_to_grid, fit_image, resize_mask, working_size  # noqa: E402
from text2room.models.ports import Inpainter, check_depth, check_inpainted  # noqa: E402

H, W = 96, 80  # a frame size the tiny inpainting model does not natively use
STEPS = 2


@pytest.fixture(autouse=True)
def offline(monkeypatch):
    """No test may touch the network: Hub offline mode, as HF_HUB_OFFLINE=1 would set it."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    """The tiny models are too small to gain from threads; on shared cores, oversubscribed OpenMP threads make a
    0.1 s diffusion call take several seconds."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture(scope="session")
def tiny_dirs(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_models")
    dirs = tiny_models.save_all_tiny_models(root)
    dirs["depth_relative"] = tiny_models.save_tiny_depth_model(root / "depth_relative", metric=False)
    dirs["depth_noproc"] = tiny_models.save_tiny_depth_model(root / "depth_noproc", with_processor=False)
    return dirs


@pytest.fixture(scope="module")
def inpainter(tiny_dirs):
    inp = DiffusersInpainter(str(tiny_dirs["inpaint"]), device="cpu", steps=STEPS, resolution=64, seed=7)
    yield inp
    inp.close()


@pytest.fixture(scope="module")
def depth(tiny_dirs):
    d = TransformersDepth(str(tiny_dirs["depth"]), device="cpu")
    yield d
    d.close()


def _frame(seed=0):
    rng = np.random.default_rng(seed)
    img = rng.random((H, W, 3)).astype(np.float32)
    mask = np.zeros((H, W), bool)
    mask[20:60, 10:45] = True
    mask[83, 70] = True  # an isolated one-pixel hole must not be lost in resizing
    return img, mask


# ------------------------------------------------------------------------------------------------------ inpainting


def test_inpainter_keeps_known_pixels_exactly_and_fills_mask(inpainter):
    img, mask = _frame()
    inpainter.reset()
    out = inpainter.inpaint(img, mask, "a cozy living room", "blurry", None)
    assert isinstance(inpainter, Inpainter)
    assert out.shape == img.shape and out.dtype == np.float32
    assert np.array_equal(out[~mask], img[~mask])  # bit-exact
    assert np.abs(out[mask] - img[mask]).mean() > 0.02
    assert not np.allclose(out[83, 70], img[83, 70])
    check_inpainted(out, img)
    assert type(inpainter.pipe.scheduler).__name__ == "DPMSolverMultistepScheduler"
    assert inpainter.pipe.scheduler.config.algorithm_type == "dpmsolver++"


def test_inpainter_repeats_with_seed_and_varies_with_frame(inpainter):
    img, mask = _frame(1)
    inpainter.reset(0)
    a = inpainter.inpaint(img, mask, "a kitchen", "", None)
    b = inpainter.inpaint(img, mask, "a kitchen", "", None)  # frame 1
    inpainter.reset(0)
    a2 = inpainter.inpaint(img, mask, "a kitchen", "", None)
    assert np.array_equal(a, a2)
    assert not np.array_equal(a[mask], b[mask])
    assert inpainter.frame == 1


def test_inpainter_full_mask_generates_whole_image(inpainter):
    img, _ = _frame(2)
    out = inpainter.inpaint(img, np.ones((H, W), bool), "a bedroom", "text", None)
    assert out.shape == (H, W, 3) and np.isfinite(out).all()
    assert 0.0 <= out.min() and out.max() <= 1.0
    assert np.abs(out - img).mean() > 0.05


def test_resize_helpers_lose_no_masked_pixel():
    rng = np.random.default_rng(3)
    mask = rng.random((H, W)) > 0.995
    for h, w in [(64, 56), (37, 29), (200, 150)]:
        small = resize_mask(mask, h, w)
        back = resize_mask(small, H, W)
        assert small.shape == (h, w) and back.shape == (H, W)
        assert not (mask & ~back).any()
        assert small.sum() >= min(mask.sum(), 1)
    grid = align_mask_to_grid(resize_mask(mask, 64, 56), 8)
    assert grid.shape == (64, 56) and (grid >= resize_mask(mask, 64, 56)).all()
    assert working_size(512, 512, 512, 64) == (512, 512)
    assert working_size(H, W, 64, 8) == (64, 56)
    assert fit_image(np.ones((10, 40, 3), np.float32), 20, 20).shape == (20, 20, 3)


# ----------------------------------------------------------------------------------------------------------- depth


def test_depth_positive_finite_at_any_frame_size(depth):
    img = np.random.default_rng(4).random((45, 61, 3)).astype(np.float32)
    z = depth.predict(img, None, np.zeros((45, 61), np.float32))
    assert z.shape == (45, 61) and z.dtype == np.float32
    assert np.isfinite(z).all() and (z > 0).all()
    check_depth(z, (45, 61))
    assert depth.output == "depth"  # the tiny model is 'metric' Depth Anything


class _BadModel(torch.nn.Module):
    """Wraps the tiny depth model and spoils its output with negatives, zeros, NaN and inf."""

    def __init__(self, inner):
        super().__init__()
        self.inner = inner
        self.config = inner.config

    def forward(self, pixel_values):
        out = self.inner(pixel_values=pixel_values)
        pred = out.predicted_depth.clone()
        pred[:, :3, :] = -1.0
        pred[:, 5, 5] = float("nan")
        pred[:, 6, 6] = float("inf")
        pred[:, 7, 7] = 0.0
        out.predicted_depth = pred
        return out


def test_depth_repairs_invalid_values_and_logs(depth, caplog):
    bad = TransformersDepth("bad-model", device="cpu", model_obj=_BadModel(depth.model), processor=depth.processor,
                            output="depth")
    img = np.random.default_rng(5).random((40, 40, 3)).astype(np.float32)
    with caplog.at_level(logging.WARNING, logger="text2room"):
        z = bad.predict(img, None, None)
    assert np.isfinite(z).all() and (z > 0).all() and z.shape == (40, 40)
    warnings = [r for r in caplog.records if r.name == "text2room" and r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "repaired" in warnings[0].getMessage()
    assert any(ch.isdigit() for ch in warnings[0].getMessage())


def test_depth_vs_disparity_flag_inverts(depth):
    img = np.random.default_rng(6).random((30, 50, 3)).astype(np.float32)
    as_depth = TransformersDepth("x", device="cpu", model_obj=depth.model, processor=depth.processor, output="depth")
    as_disp = TransformersDepth("x", device="cpu", model_obj=depth.model, processor=depth.processor, output="disparity")
    a = as_depth.predict(img, None, None)
    b = as_disp.predict(img, None, None)
    np.testing.assert_allclose(a * b, 1.0, rtol=1e-5)
    raw = np.array([[2.0, 4.0], [0.5, 1.0]], np.float32)
    np.testing.assert_allclose(as_disp.to_depth(raw), 1.0 / raw)
    np.testing.assert_allclose(as_depth.to_depth(raw), raw)


def test_depth_output_auto_detection(tiny_dirs):
    from transformers import DepthAnythingConfig, DPTConfig

    assert detect_output_kind(DepthAnythingConfig(depth_estimation_type="metric"), "x") == "depth"
    assert detect_output_kind(DepthAnythingConfig(), "depth-anything/Depth-Anything-V2-Small-hf") == "disparity"
    assert detect_output_kind(DPTConfig(), "Intel/dpt-hybrid-midas") == "disparity"
    assert detect_output_kind(None, "Intel/zoedepth-nyu-kitti") == "depth"
    assert detect_output_kind(None, "someone/unknown") == "disparity"
    rel = TransformersDepth(str(tiny_dirs["depth_relative"]), device="cpu")
    assert rel.output == "disparity"
    z = rel.predict(np.full((20, 24, 3), 0.5, np.float32), None, None)
    assert np.isfinite(z).all() and (z > 0).all()


def test_depth_without_processor_config_falls_back(tiny_dirs, caplog):
    with caplog.at_level(logging.WARNING, logger="text2room"):
        d = TransformersDepth(str(tiny_dirs["depth_noproc"]), device="cpu")
    assert d.processor is None
    assert any("image processor" in r.getMessage() for r in caplog.records)
    z = d.predict(np.random.default_rng(7).random((33, 47, 3)).astype(np.float32), None, None)
    assert z.shape == (33, 47) and np.isfinite(z).all() and (z > 0).all()


# ------------------------------------------------------------------------------------------- errors, device, extras


@pytest.mark.parametrize("flag", ["--inpaint-model", "--depth-model", "--t2i-model"])
def test_missing_model_id_is_one_line_error(tmp_path, flag):
    from text2room.models import DiffusersText2Image

    cls = {"--inpaint-model": DiffusersInpainter, "--depth-model": TransformersDepth,
           "--t2i-model": DiffusersText2Image}[flag]
    for model in ["nonexistent-org/no-such-model", str(tmp_path / "no_such_folder")]:
        with pytest.raises(ModelNotAvailableError) as info:
            cls(model, device="cpu")
        msg = str(info.value)
        assert "\n" not in msg and model in msg and "hf download" in msg and flag in msg
        assert info.value.exit_code == 3 and isinstance(info.value, RuntimeError)
    assert "HF_HUB_OFFLINE" in str(ModelNotAvailableError("a/b", flag))


def test_resolve_device():
    if not torch.cuda.is_available():
        with pytest.raises(DeviceNotAvailableError, match="CUDA is not available") as info:
            resolve_device("cuda")
        assert "\n" not in str(info.value)
    assert resolve_device("cpu") == "cpu"
    assert resolve_device("auto") in {"cuda", "mps", "cpu"}
    with pytest.raises(DeviceNotAvailableError):
        resolve_device("tpu")


def test_missing_extra_names_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "diffusers", None)
    with pytest.raises(ImportError, match=r'pip install "text2room\[models\]"'):
        require("diffusers")


def test_models_package_import_is_light():
    code = ("import sys, text2room.models; bad = {'torch', 'diffusers', 'transformers'} & set(sys.modules); "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


# ----------------------------------------------------------------------------------------- start frame, factory


class _Recorder:
    def __init__(self):
        self.calls = 0

    def inpaint(self, image, mask, prompt, negative_prompt, view):
        self.calls += 1
        return np.zeros_like(image)


def test_start_frame_from_image(tmp_path):
    from PIL import Image

    rgb = (np.random.default_rng(8).random((50, 120, 3)) * 255).astype(np.uint8)
    path = tmp_path / "start.png"
    Image.fromarray(rgb).save(path)
    inner = _Recorder()
    sf = StartFrameInpainter(inner, start_image=str(path))
    img, full = np.zeros((H, W, 3), np.float32), np.ones((H, W), bool)
    first = sf.inpaint(img, full, "p", "", None)
    assert first.shape == (H, W, 3) and inner.calls == 0
    np.testing.assert_allclose(first, load_start_image(path, W, H))
    assert np.abs(first - fit_image(rgb, H, W)).max() < 1e-6
    sf.inpaint(img, full, "p", "", None)
    assert inner.calls == 1

    with pytest.raises(StartImageError) as info:
        load_start_image(tmp_path / "missing.png", 64, 64)
    assert "\n" not in str(info.value) and "missing.png" in str(info.value)
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(StartImageError):
        load_start_image(tmp_path / "junk.png", 64, 64)


def test_load_backend_with_t2i_and_fallback(tiny_dirs, caplog):
    kw = dict(device="cpu", steps=STEPS, resolution=64, seed=3)
    inp, dep = load_backend(str(tiny_dirs["inpaint"]), str(tiny_dirs["t2i"]), str(tiny_dirs["depth"]), **kw)
    assert isinstance(inp, StartFrameInpainter) and inp.t2i is not None
    img, mask = _frame(9)
    first = inp.inpaint(img, np.ones((H, W), bool), "a library", "blurry", None)
    assert first.shape == (H, W, 3) and inp.t2i is None  # used once, then released
    out = inp.inpaint(img, mask, "a library", "blurry", None)
    assert np.array_equal(out[~mask], img[~mask])
    z = dep.predict(first, None, None)
    assert (z > 0).all()
    inp.close()
    dep.close()
    with pytest.raises(RuntimeError, match="closed"):
        inp.inpaint(img, mask, "a library", "", None)

    with caplog.at_level(logging.WARNING, logger="text2room"):
        inp2, dep2 = load_backend(str(tiny_dirs["inpaint"]), "nonexistent-org/no-t2i", str(tiny_dirs["depth"]), **kw)
    assert inp2.t2i is None
    assert any("nonexistent-org/no-t2i" in r.getMessage() for r in caplog.records)
    full = inp2.inpaint(img, np.ones((H, W), bool), "a library", "", None)  # the inpainting model, full mask
    assert full.shape == (H, W, 3)
    inp2.close()
    dep2.close()

    with pytest.raises(ModelNotAvailableError, match="--depth-model"):
        load_backend(str(tiny_dirs["inpaint"]), "none", "nonexistent-org/no-depth", **kw)


@pytest.mark.parametrize(
    "error",
    [
        OSError("couldn't connect to 'https://huggingface.co'\nsecond line of details"),
        ValueError("Repo id must use alphanumeric chars"),
        ConnectionError("Name or service not known"),
    ],
)
def test_loader_errors_online_become_one_line(monkeypatch, error):
    """Online failures (no route, 404, bad id) take the same path; simulated, since tests have no network."""
    from huggingface_hub.errors import LocalEntryNotFoundError
    from transformers import AutoModelForDepthEstimation

    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", False)
    for err in (error, LocalEntryNotFoundError("snapshot not found")):

        def boom(*args, _err=err, **kwargs):
            raise _err

        monkeypatch.setattr(AutoModelForDepthEstimation, "from_pretrained", boom)
        with pytest.raises(ModelNotAvailableError) as info:
            TransformersDepth("someone/some-depth-model", device="cpu")
        msg = str(info.value)
        assert "\n" not in msg and "someone/some-depth-model" in msg and "hf download" in msg
        assert "HF_HUB_OFFLINE" not in msg


# ----------------------------------------------------------------------------------------------- end to end
E2E_CONFIG = {"trajectory": {"max_trajectories": 2}, "completion": {"max_poses": 3}}


def _generate_with_tiny_models(tiny_dirs, out, cfg_path):
    from text2room.cli import main

    return main(["generate", "a bedroom with a bed", "--backend", "diffusers",
                 "--inpaint-model", str(tiny_dirs["inpaint"]), "--depth-model", str(tiny_dirs["depth"]),
                 "--t2i-model", str(tiny_dirs["t2i"]), "--resolution", "64",
                 "--steps", "2", "--device", "cpu", "--fast", "--out", str(out), "--config", str(cfg_path), "--quiet"])


@pytest.mark.slow
def test_generate_end_to_end_with_tiny_models_is_repeatable(tiny_dirs, tmp_path):
    import json

    import trimesh

    from text2room.exports.formats import read_depth

    cfg_path = tmp_path / "cfg.json"
    cfg_path.write_text(json.dumps(E2E_CONFIG))
    a, b = tmp_path / "a", tmp_path / "b"
    assert _generate_with_tiny_models(tiny_dirs, a, cfg_path) == 0
    assert _generate_with_tiny_models(tiny_dirs, b, cfg_path) == 0
    ma = trimesh.load(a / "mesh_stage2.ply", process=False)
    mb = trimesh.load(b / "mesh_stage2.ply", process=False)
    assert len(ma.faces) > 0
    assert len(ma.faces) == len(mb.faces)
    np.testing.assert_array_equal(ma.vertices, mb.vertices)  # same seed, same mesh
    np.testing.assert_array_equal(ma.visual.vertex_colors, mb.visual.vertex_colors)
    for name in ("mesh_stage1.ply", "mesh_stage2.ply", "mesh.ply"):  # byte-identical, the final mesh included
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    run = json.loads((a / "run.json").read_text())
    assert run["backend"] == "diffusers" and run["models"]["inpaint_model"] == str(tiny_dirs["inpaint"])
    for f in sorted((a / "frames").glob("*_depth.png")):
        assert (read_depth(f) > 0).all()  # every aligned depth value positive (and finite: it is a PNG)


def test_generate_with_a_missing_model_exits_3_in_one_line(tiny_dirs, tmp_path):
    p = subprocess.run([sys.executable, "-m", "text2room.cli", "generate", "a bedroom", "--backend", "diffusers",
                        "--inpaint-model", str(tmp_path / "no-such-model"), "--depth-model", str(tiny_dirs["depth"]),
                        "--device", "cpu", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env={**__import__("os").environ, "HF_HUB_OFFLINE": "1"})
    assert p.returncode == 3
    errors = [ln for ln in p.stderr.strip().splitlines() if "error" in ln.lower()]
    assert "Traceback" not in p.stderr
    assert len(errors) == 1 and errors[0].startswith("text2room: error:"), p.stderr
    assert "no-such-model" in errors[0] and "--inpaint-model" in errors[0]
    assert not (tmp_path / "o" / "mesh.ply").exists()


# -------------------------------------------------------------------- depth inpainting (Prompt Depth Anything)


@pytest.fixture(scope="module")
def prompt_depth(tiny_dirs, tmp_path_factory):
    from text2room.models import PromptDepthAnything

    path = tiny_models.save_tiny_prompt_depth_model(tmp_path_factory.mktemp("pda") / "pda")
    d = PromptDepthAnything(str(path), monocular=TransformersDepth(str(tiny_dirs["depth"]), device="cpu"),
                            device="cpu")
    yield d
    d.close()


def _known_left_part(scale=1.0):
    known = np.zeros((H, W), np.float32)
    known[:, :50] = scale * np.linspace(2.0, 3.5, 50, dtype=np.float32)[None]
    return known


def test_prompt_depth_declares_conditioning_and_follows_the_known_depth(prompt_depth, depth):
    from text2room.models.ports import conditions_on_known_depth

    img, _ = _frame(3)
    assert conditions_on_known_depth(prompt_depth) and not conditions_on_known_depth(depth)
    a = check_depth(prompt_depth.predict(img, None, _known_left_part()), (H, W))
    b = check_depth(prompt_depth.predict(img, None, _known_left_part(2.0)), (H, W))
    # twice the known depth: twice the prompt (the fill is fitted to it), the same normalised prompt, twice the
    # output; a monocular model's output would not move at all
    np.testing.assert_allclose(b, 2.0 * a, rtol=1e-4)
    assert 2.0 <= float(np.median(a)) <= 3.5  # in the known depth's range, not the monocular model's (~1.5 m)
    # known_depth 0 everywhere (the first frame, consensus votes): the monocular model's own prediction
    np.testing.assert_array_equal(prompt_depth.predict(img, None, np.zeros((H, W), np.float32)), depth.predict(img))


def test_prompt_keeps_known_pixels_and_fills_the_rest_from_the_fitted_monocular_prediction(prompt_depth):
    from text2room.models import PromptDepthAnything

    truth = np.linspace(1.5, 4.0, H * W).reshape(H, W)

    class Affine:  # a monocular model exact up to a scale and shift in disparity
        def predict(self, image, view=None, known_depth=None):
            return (1.0 / (0.5 / truth + 0.1)).astype(np.float32)

    model = PromptDepthAnything.__new__(PromptDepthAnything)  # the prompt logic alone, without loading weights
    model.monocular, model.prompt_size, model._cache = Affine(), 4096, None
    known = np.where(np.arange(W)[None] < 30, truth, 0.0)
    prompt = model.prompt(np.zeros((H, W, 3), np.float32), known)
    np.testing.assert_allclose(prompt, truth, rtol=1e-5)  # the fill is exact for an affine-in-disparity model
    model.prompt_size = 48
    small = model.prompt(np.zeros((H, W, 3), np.float32), known)
    assert small.shape == (48, 40)  # longest side prompt_size, the aspect kept


def test_load_backend_with_a_prompt_depth_model_and_the_wrong_model_in_either_place(tiny_dirs, tmp_path):
    from text2room.models import PromptDepthAnything

    pda = tiny_models.save_tiny_prompt_depth_model(tmp_path / "pda")
    inp, d = load_backend(str(tiny_dirs["inpaint"]), "none", str(tiny_dirs["depth"]), device="cpu", steps=STEPS,
                          resolution=64, prompt_depth_model=str(pda))
    try:
        assert isinstance(d, PromptDepthAnything) and d.conditions_on_known_depth
        assert d.monocular.model_id == str(tiny_dirs["depth"])
    finally:
        inp.close()
        d.close()
    with pytest.raises(ModelNotAvailableError, match="--prompt-depth-model") as err:  # PromptDA as the monocular
        TransformersDepth(str(pda), device="cpu")
    assert "\n" not in str(err.value)
    with pytest.raises(ModelNotAvailableError, match="not Prompt Depth Anything"):  # a monocular as PromptDA
        PromptDepthAnything(str(tiny_dirs["depth"]), monocular=TransformersDepth(str(tiny_dirs["depth"]), device="cpu"),
                            device="cpu")
    with pytest.raises(ModelNotAvailableError, match="no-such") as err:
        PromptDepthAnything(str(tmp_path / "no-such"), monocular=TransformersDepth(str(tiny_dirs["depth"])),
                            device="cpu")
    assert "--prompt-depth-model" in str(err.value)


@pytest.mark.slow
def test_generate_with_a_prompt_depth_model_runs_both_stages_through_the_cli(tiny_dirs, tmp_path):
    import json

    import trimesh

    from text2room.cli import main

    pda = tiny_models.save_tiny_prompt_depth_model(tmp_path / "pda")
    cfg_path = tmp_path / "cfg.json"
    cfg_path.write_text(json.dumps(E2E_CONFIG))
    out = tmp_path / "run"
    assert main(["generate", "a bedroom with a bed", "--backend", "diffusers", "--inpaint-model",
                 str(tiny_dirs["inpaint"]), "--depth-model", str(tiny_dirs["depth"]), "--prompt-depth-model", str(pda),
                 "--t2i-model", "none", "--resolution", "64", "--steps", "2", "--device", "cpu", "--fast", "--out",
                 str(out), "--config", str(cfg_path), "--quiet"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["depth_model"]["conditioned_on_known_depth"] is True
    assert run["depth_model"]["votes"] == "unconditioned" and run["per_frame_ms"]["depth_votes"] > 0
    assert run["models"]["prompt_depth_model"] == str(pda)
    assert json.loads((out / "config.json").read_text())["models"]["prompt_depth_model"] == str(pda)
    assert len(trimesh.load(out / "mesh.ply", process=False).faces) > 0
    p = subprocess.run([sys.executable, "-m", "text2room.cli", "generate", "a bedroom", "--backend", "diffusers",
                        "--inpaint-model", str(tiny_dirs["inpaint"]), "--depth-model", str(tiny_dirs["depth"]),
                        "--prompt-depth-model", str(tmp_path / "missing-pda"), "--t2i-model", "none", "--device",
                        "cpu", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, env={**__import__("os").environ, "HF_HUB_OFFLINE": "1"})
    assert p.returncode == 3 and "Traceback" not in p.stderr
    errors = [ln for ln in p.stderr.strip().splitlines() if "error" in ln.lower()]
    assert len(errors) == 1 and "missing-pda" in errors[0] and "--prompt-depth-model" in errors[0], p.stderr
