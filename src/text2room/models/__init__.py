"""Real-model adapters for the two ports (diffusers inpainting, transformers depth) and their factory.

Importing this package is cheap: torch, diffusers and transformers are imported only when a model is loaded, and a
missing package raises an ImportError that says ``pip install "text2room[models]"``.

The CLI's ``--backend diffusers`` calls :func:`load_backend` and nothing else::

    inpainter, depth = load_backend(inpaint_model, t2i_model, depth_model, device="auto", ...)
    ...
    inpainter.close(); depth.close()   # before Poisson reconstruction

Errors it may raise, each with a one-line message and an ``exit_code`` attribute: :class:`ModelNotAvailableError`
(3), :class:`DeviceNotAvailableError` (2), :class:`StartImageError` (2).
"""

from __future__ import annotations

from typing import Any

from .common import (
    EXTRA_HINT,
    DeviceNotAvailableError,
    ModelNotAvailableError,
    StartImageError,
    logger,
    release_memory,
    resolve_device,
    resolve_dtype,
)
from .diffusers_inpainter import (
    DEFAULT_INPAINT_MODEL,
    DEFAULT_T2I_MODEL,
    DiffusersInpainter,
    DiffusersText2Image,
    StartFrameInpainter,
    load_start_image,
)
from .prompt_depth import DEFAULT_PROMPT_DEPTH_MODEL, PromptDepthAnything
from .transformers_depth import DEFAULT_DEPTH_MODEL, TransformersDepth, detect_output_kind

__all__ = [
    "DEFAULT_DEPTH_MODEL",
    "DEFAULT_INPAINT_MODEL",
    "DEFAULT_PROMPT_DEPTH_MODEL",
    "DEFAULT_T2I_MODEL",
    "EXTRA_HINT",
    "DeviceNotAvailableError",
    "DiffusersInpainter",
    "DiffusersText2Image",
    "ModelNotAvailableError",
    "PromptDepthAnything",
    "StartFrameInpainter",
    "StartImageError",
    "TransformersDepth",
    "detect_output_kind",
    "load_backend",
    "load_start_image",
    "release_memory",
    "resolve_device",
    "resolve_dtype",
]

_NO_T2I = {"", "none", "off", "inpaint"}


def _quiet_libraries() -> None:
    try:
        import transformers

        transformers.utils.logging.set_verbosity_error()
        transformers.utils.logging.disable_progress_bar()
    except ImportError:  # pragma: no cover - the extra is missing; load_backend says so
        pass
    try:
        import diffusers

        diffusers.utils.logging.set_verbosity_error()
        diffusers.utils.logging.disable_progress_bar()
    except ImportError:  # pragma: no cover
        pass


def load_backend(
    inpaint_model: str | None = None,
    t2i_model: str | None = None,
    depth_model: str | None = None,
    device: str = "auto",
    *,
    offload: bool = False,
    steps: int = 50,
    guidance: float = 7.5,
    resolution: int = 512,
    seed: int = 0,
    start_image=None,
    depth_output: str = "auto",
    prompt_depth_model: str | None = None,
    attention_slicing: bool | None = None,
    progress: bool = False,
) -> tuple[StartFrameInpainter, TransformersDepth | PromptDepthAnything]:
    """Load the inpainting, start-frame and depth models; return ``(inpainter, depth_estimator)`` for the pipeline.

    * ``inpaint_model`` / ``t2i_model`` / ``depth_model``: Hub ids or local folders; None means the default
      (:data:`DEFAULT_INPAINT_MODEL`, :data:`DEFAULT_T2I_MODEL`, :data:`DEFAULT_DEPTH_MODEL`). ``t2i_model`` 'none'
      (or '') skips the text-to-image model: the inpainting model then fills a full mask for the start frame.
      A text-to-image model that cannot be loaded is skipped the same way, with a warning in the log.
    * ``start_image``: a path (or array) used as the first frame instead of generating one (no t2i model is loaded).
    * ``device``: 'auto' | 'cuda' | 'mps' | 'cpu'; fp16 on CUDA, fp32 elsewhere. ``offload``: model CPU offload.
    * ``steps``, ``guidance``, ``seed``: diffusion settings (frame ``k`` uses seed ``seed + k``); ``resolution``: the
      inpainting model's working size (longest side). ``depth_output``: 'auto' | 'depth' | 'disparity'.
    * ``prompt_depth_model``: a Prompt Depth Anything id or folder, the paper's depth-inpainting stage
      (:class:`PromptDepthAnything`, conditioned on the rendered depth; ``depth_model`` then fills its prompt and
      predicts unconditioned frames). None: the monocular ``depth_model`` alone.

    The returned inpainter is a :class:`StartFrameInpainter` around a :class:`DiffusersInpainter`; both objects have
    ``close()``. Raises :class:`ModelNotAvailableError`, :class:`DeviceNotAvailableError` or
    :class:`StartImageError` (one-line messages) and ImportError without the model extras.
    """
    is_path = isinstance(start_image, (str, bytes)) or hasattr(start_image, "__fspath__")
    image = load_start_image(start_image) if is_path else start_image
    device = resolve_device(device)
    if not progress:  # one line per problem in our log; the libraries' own bars and notices stay quiet
        _quiet_libraries()
    inpaint_id = inpaint_model or DEFAULT_INPAINT_MODEL
    t2i_id = DEFAULT_T2I_MODEL if t2i_model is None else str(t2i_model)
    diffusion: dict[str, Any] = dict(
        device=device,
        offload=offload,
        steps=steps,
        guidance=guidance,
        seed=seed,
        attention_slicing=attention_slicing,
        progress=progress,
    )
    loaded = []
    try:
        depth = TransformersDepth(depth_model or DEFAULT_DEPTH_MODEL, device=device, output=depth_output)
        loaded.append(depth)
        if prompt_depth_model is not None:
            conditioned = PromptDepthAnything(prompt_depth_model, monocular=depth, device=device)
            loaded.remove(depth)  # (the conditioned model closes its monocular one)
            depth = conditioned
            loaded.append(depth)
        inner = DiffusersInpainter(inpaint_id, resolution=resolution, **diffusion)
        loaded.append(inner)
        t2i = None
        if image is not None:
            logger.info("start frame: the given start image; no text-to-image model is loaded")
        elif t2i_id.strip().lower() in _NO_T2I or t2i_id == inpaint_id:
            logger.info("start frame: the inpainting model fills a full mask")
        else:
            try:
                t2i = DiffusersText2Image(t2i_id, **diffusion)
            except ModelNotAvailableError as err:
                logger.warning("%s; the start frame comes from the inpainting model with a full mask instead", err)
    except BaseException:
        for m in loaded:
            m.close()
        raise
    return StartFrameInpainter(inner, start_image=image, t2i=t2i), depth
