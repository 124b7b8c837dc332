"""Tiny random models, built offline and saved with ``save_pretrained``, for tests of the real-model adapters.

Nothing here downloads anything: every model is built from a config with random weights (seeded), and the
CLIP tokenizer is built from an in-memory byte-level vocabulary. The saved folders load back through the
ordinary ``from_pretrained`` paths (``AutoPipelineForInpainting``, ``AutoPipelineForText2Image``,
``AutoModelForDepthEstimation`` + ``AutoImageProcessor``), exactly like a real checkpoint fetched with
``hf download``.

Functions (all import torch / diffusers / transformers lazily):

* :func:`tiny_clip_tokenizer`, :func:`tiny_text_encoder`, :func:`tiny_vae`, :func:`tiny_unet`
* :func:`build_tiny_inpaint_pipeline` / :func:`save_tiny_inpaint_pipeline` — a ``StableDiffusionInpaintPipeline``
  (9-channel UNet), native resolution 16 px (UNet sample size 8, VAE factor 2); use it at ``resolution=64``.
* :func:`build_tiny_text2image_pipeline` / :func:`save_tiny_text2image_pipeline` — a ``StableDiffusionPipeline``.
* :func:`build_tiny_depth_model` / :func:`save_tiny_depth_model` — a Depth Anything model with a 2-layer Dinov2
  backbone (metric by default) plus a DPT image processor working at 28 px.
* :func:`save_all_tiny_models` — all three into one folder, returns ``{"inpaint": ..., "t2i": ..., "depth": ...}``.

Typical runtime on 2 CPU cores: building and saving all three models takes about a second.
"""

from __future__ import annotations

from pathlib import Path

TEXT_HIDDEN = 32
VOCAB_SIZE = 1000


def _bytes_to_unicode() -> dict[int, str]:
    """GPT-2 / CLIP byte-to-unicode table (the printable stand-ins the byte-level BPE works on)."""
    bs = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + list(range(ord("®"), ord("ÿ") + 1))
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return dict(zip(bs, (chr(c) for c in cs), strict=True))


def tiny_vocab_and_merges() -> tuple[dict[str, int], list[str]]:
    """A byte-level CLIP vocabulary (every byte, with and without ``</w>``, a few merges) of < 1000 tokens."""
    chars = list(_bytes_to_unicode().values())
    tokens = chars + [c + "</w>" for c in chars]
    merges = ["t h", "th e</w>", "r o", "o m</w>", "ro om</w>", "a n", "an d</w>", "i n", "in g</w>"]
    for m in merges:
        a, b = m.split(" ")
        tokens.append(a + b)
    tokens += ["<|startoftext|>", "<|endoftext|>"]
    vocab = {}
    for t in tokens:
        vocab.setdefault(t, len(vocab))
    assert len(vocab) < VOCAB_SIZE
    return vocab, merges


def tiny_clip_tokenizer():
    from transformers import CLIPTokenizer

    vocab, merges = tiny_vocab_and_merges()
    # The type hint says list[str], but the tokenizers BPE model wants (left, right) pairs.
    pairs = [tuple(m.split(" ")) for m in merges]
    return CLIPTokenizer(vocab=vocab, merges=pairs, model_max_length=77)


def tiny_text_encoder(seed: int = 0):
    import torch
    from transformers import CLIPTextConfig, CLIPTextModel

    vocab, _ = tiny_vocab_and_merges()
    config = CLIPTextConfig(
        hidden_size=TEXT_HIDDEN,
        intermediate_size=37,
        num_hidden_layers=2,
        num_attention_heads=4,
        vocab_size=VOCAB_SIZE,
        max_position_embeddings=77,
        layer_norm_eps=1e-5,
        bos_token_id=vocab["<|startoftext|>"],
        eos_token_id=vocab["<|endoftext|>"],
        pad_token_id=vocab["<|endoftext|>"],
    )
    torch.manual_seed(seed)
    return CLIPTextModel(config).eval()


def tiny_vae(seed: int = 0):
    import torch
    from diffusers import AutoencoderKL

    torch.manual_seed(seed)
    return AutoencoderKL(
        block_out_channels=(32, 64),
        in_channels=3,
        out_channels=3,
        down_block_types=("DownEncoderBlock2D", "DownEncoderBlock2D"),
        up_block_types=("UpDecoderBlock2D", "UpDecoderBlock2D"),
        latent_channels=4,
        layers_per_block=1,
        norm_num_groups=32,
        sample_size=16,
    ).eval()


def tiny_unet(in_channels: int = 9, seed: int = 0):
    import torch
    from diffusers import UNet2DConditionModel

    torch.manual_seed(seed)
    return UNet2DConditionModel(
        block_out_channels=(32, 64),
        layers_per_block=1,
        sample_size=8,
        in_channels=in_channels,
        out_channels=4,
        down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"),
        up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"),
        cross_attention_dim=TEXT_HIDDEN,
        attention_head_dim=8,
        norm_num_groups=32,
    ).eval()


def _scheduler():
    from diffusers import DDIMScheduler

    return DDIMScheduler(
        beta_start=0.00085,
        beta_end=0.012,
        beta_schedule="scaled_linear",
        clip_sample=False,
        set_alpha_to_one=False,
        steps_offset=1,
    )


def _components(in_channels: int, seed: int) -> dict:
    return dict(
        unet=tiny_unet(in_channels, seed),
        vae=tiny_vae(seed),
        text_encoder=tiny_text_encoder(seed),
        tokenizer=tiny_clip_tokenizer(),
        scheduler=_scheduler(),
        safety_checker=None,
        feature_extractor=None,
    )


def build_tiny_inpaint_pipeline(seed: int = 0):
    """A ``StableDiffusionInpaintPipeline`` with a 9-channel tiny UNet (random weights)."""
    from diffusers import StableDiffusionInpaintPipeline

    return StableDiffusionInpaintPipeline(**_components(9, seed), requires_safety_checker=False)


def build_tiny_text2image_pipeline(seed: int = 1):
    """A ``StableDiffusionPipeline`` with a 4-channel tiny UNet (random weights)."""
    from diffusers import StableDiffusionPipeline

    return StableDiffusionPipeline(**_components(4, seed), requires_safety_checker=False)


def save_tiny_inpaint_pipeline(path, seed: int = 0) -> Path:
    path = Path(path)
    build_tiny_inpaint_pipeline(seed).save_pretrained(path)
    return path


def save_tiny_text2image_pipeline(path, seed: int = 1) -> Path:
    path = Path(path)
    build_tiny_text2image_pipeline(seed).save_pretrained(path)
    return path


def build_tiny_depth_model(metric: bool = True, seed: int = 0):
    """``(model, image_processor)``: a Depth Anything model with a tiny Dinov2 backbone and a 28 px DPT processor.

    ``metric=True`` gives ``depth_estimation_type='metric'`` (sigmoid head times ``max_depth`` = 3 m: the random model
    predicts about 1.5 m everywhere, near enough that 64 px frames keep their faces under the 0.1 m edge filter);
    ``metric=False`` the relative head (ReLU, disparity-like).
    """
    import torch
    from transformers import DepthAnythingConfig, DepthAnythingForDepthEstimation, Dinov2Config

    backbone = Dinov2Config(
        image_size=28,
        patch_size=14,
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=64,
        out_indices=[1, 2],
        reshape_hidden_states=False,
        apply_layernorm=True,
    )
    config = DepthAnythingConfig(
        backbone_config=backbone,
        patch_size=14,
        reassemble_hidden_size=32,
        reassemble_factors=[2, 1],
        neck_hidden_sizes=[16, 32],
        fusion_hidden_size=16,
        head_hidden_size=8,
        depth_estimation_type="metric" if metric else "relative",
        max_depth=3 if metric else 1,
    )
    torch.manual_seed(seed)
    model = DepthAnythingForDepthEstimation(config).eval()
    return model, tiny_depth_processor()


def tiny_depth_processor():
    try:
        from transformers import DPTImageProcessorPil as Processor  # no torchvision needed
    except ImportError:  # pragma: no cover - older transformers
        from transformers import DPTImageProcessor as Processor
    return Processor(
        do_resize=True,
        size={"height": 28, "width": 28},
        keep_aspect_ratio=True,
        ensure_multiple_of=14,
        resample=3,
        do_rescale=True,
        rescale_factor=1 / 255,
        do_normalize=True,
        image_mean=[0.485, 0.456, 0.406],
        image_std=[0.229, 0.224, 0.225],
        do_pad=False,
    )


def save_tiny_depth_model(path, metric: bool = True, with_processor: bool = True, seed: int = 0) -> Path:
    """Save the tiny depth model (and, unless ``with_processor=False``, its image processor) into ``path``."""
    path = Path(path)
    model, processor = build_tiny_depth_model(metric, seed)
    model.save_pretrained(path)
    if with_processor:
        processor.save_pretrained(path)
    return path


def build_tiny_prompt_depth_model(seed: int = 0):
    """``(model, image_processor)``: a Prompt Depth Anything model (the depth-inpainting model) with the tiny
    Dinov2 backbone of :func:`build_tiny_depth_model` and the same 28 px processor. Random weights: its output
    follows the prompt's range (the model maps its head's output onto the prompt's min..max)."""
    import torch
    from transformers import Dinov2Config, PromptDepthAnythingConfig, PromptDepthAnythingForDepthEstimation

    backbone = Dinov2Config(image_size=28, patch_size=14, hidden_size=32, num_hidden_layers=2, num_attention_heads=2,
                            intermediate_size=64, out_indices=[1, 2], reshape_hidden_states=False,
                            apply_layernorm=True)
    config = PromptDepthAnythingConfig(backbone_config=backbone, patch_size=14, reassemble_hidden_size=32,
                                       reassemble_factors=[2, 1], neck_hidden_sizes=[16, 32], fusion_hidden_size=16,
                                       head_hidden_size=8, depth_estimation_type="metric", max_depth=1)
    torch.manual_seed(seed)
    return PromptDepthAnythingForDepthEstimation(config).eval(), tiny_depth_processor()


def save_tiny_prompt_depth_model(path, seed: int = 0) -> Path:
    """Save the tiny Prompt Depth Anything model and its image processor into ``path``."""
    path = Path(path)
    model, processor = build_tiny_prompt_depth_model(seed)
    model.save_pretrained(path)
    processor.save_pretrained(path)
    return path


def save_all_tiny_models(root) -> dict[str, Path]:
    """Save the tiny inpainting, text-to-image and (metric) depth models under ``root``; return their folders."""
    root = Path(root)
    return {
        "inpaint": save_tiny_inpaint_pipeline(root / "inpaint"),
        "t2i": save_tiny_text2image_pipeline(root / "t2i"),
        "depth": save_tiny_depth_model(root / "depth"),
    }
