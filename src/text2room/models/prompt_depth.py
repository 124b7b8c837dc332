"""Prompt Depth Anything adapter: the paper's depth-*inpainting* stage (§3.2, ``d̂ = F_d(I, d)``) on the
:class:`~text2room.models.ports.DepthEstimator` port, through transformers' ``PromptDepthAnythingForDepthEstimation``
(e.g. ``depth-anything/prompt-depth-anything-vits-hf``, Apache-2.0).

Prompt Depth Anything takes, beside the image, a *prompt depth*: a complete, low-resolution metric depth map
(a phone's LiDAR, 192 x 256, in the model's training). The pipeline's known depth, the mesh rendered at the
frame's pose, is exact where the mesh is and 0 where the frame is new, so the adapter completes it first:

1. a monocular model (:class:`~text2room.models.TransformersDepth`, ``models.depth_model``) predicts the image;
2. that prediction is fitted to the known pixels by the paper's least-squares scale and shift in disparity
   (robust to outliers) and fills the unknown pixels; the known pixels keep their depth;
3. the completed map, resized by area averaging to ``prompt_size`` (its longest side), is the prompt.

Prompt Depth Anything's output is metric and follows the prompt; the pipeline then runs the least-squares fit
and the smoothing on top, as the paper does. With no known pixel (the first frame), or with fewer than
``min_known_pixels``, and whenever the pipeline asks for an unconditioned prediction (``known_depth`` 0
everywhere: consensus votes), the monocular model's prediction is returned; it is cached per image, so a
frame's monocular pass runs once.

Only numpy is imported at module level; torch and transformers are imported when a model is loaded.
"""

from __future__ import annotations

import hashlib

import numpy as np

from . import common
from .common import require
from .transformers_depth import TransformersDepth

DEFAULT_PROMPT_DEPTH_MODEL = "depth-anything/prompt-depth-anything-vits-hf"
"""Prompt Depth Anything, ViT-S (Apache-2.0); ``-vitl-hf`` is the large one."""


class PromptDepthAnything(TransformersDepth):
    """Depth inpainting: Prompt Depth Anything conditioned on the known depth (module docstring).

    ``model``: the Prompt Depth Anything id or folder; ``monocular``: the :class:`TransformersDepth` that fills
    the prompt's unknown pixels and predicts unconditioned frames; ``prompt_size``: the prompt's longest side in
    pixels (its training resolution: 256). Other arguments as :class:`TransformersDepth`'s."""

    conditions_on_known_depth = True
    flag = "--prompt-depth-model"

    def __init__(self, model: str | None = None, *, monocular: TransformersDepth, prompt_size: int = 256,
                 min_known_pixels: int = 100, **kwargs):
        if prompt_size < 8:
            raise ValueError(f"prompt_size must be at least 8 pixels, got {prompt_size}")
        kwargs.setdefault("output", "depth")
        super().__init__(model or DEFAULT_PROMPT_DEPTH_MODEL, **kwargs)
        model_type = str(getattr(self.model.config, "model_type", ""))
        if model_type != "prompt_depth_anything":
            self.close()
            raise common.ModelNotAvailableError(
                self.model_id, self.flag, message=f"model '{self.model_id}' is a '{model_type}' model, not Prompt "
                f"Depth Anything: give {self.flag} a depth-inpainting model (e.g. {DEFAULT_PROMPT_DEPTH_MODEL}), "
                f"and a monocular model to --depth-model")
        self.monocular = monocular
        self.prompt_size = int(prompt_size)
        self.min_known_pixels = int(min_known_pixels)
        self._cache: tuple[bytes, np.ndarray] | None = None

    @property
    def name(self) -> str:
        return f"{self.model_id} (+ {self.monocular.name})"

    # ------------------------------------------------------------------------------------------------- inference
    def monocular_prediction(self, image: np.ndarray) -> np.ndarray:
        """The monocular model's (H, W) float32 z-depth of ``image`` (float RGB in [0, 1]), cached per image."""
        key = hashlib.blake2b(np.ascontiguousarray(image).tobytes(), digest_size=16).digest() + bytes(image.shape)
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self.monocular.predict(image))
        return self._cache[1]

    def prompt(self, image: np.ndarray, known_depth: np.ndarray) -> np.ndarray:
        """The prompt depth (h, w) float32 metres: ``known_depth`` completed by the fitted monocular prediction,
        resized by area to ``prompt_size`` (its longest side)."""
        import cv2

        from ..method.depth.alignment import MIN_DISPARITY, fit_scale_shift

        known = np.asarray(known_depth, np.float64)
        observed = np.isfinite(known) & (known > 0)
        mono = self.monocular_prediction(image).astype(np.float64)
        gamma, beta = fit_scale_shift(mono, known, observed)
        if not gamma > 0:  # a degenerate fit: scale only
            gamma, beta = float(np.median(mono[observed] / known[observed])), 0.0
        filled = np.where(observed, known, 1.0 / np.maximum(gamma / mono + beta, MIN_DISPARITY))
        H, W = filled.shape
        s = min(1.0, self.prompt_size / max(H, W))
        size = (max(1, round(W * s)), max(1, round(H * s)))
        return cv2.resize(filled.astype(np.float32), size, interpolation=cv2.INTER_AREA)

    def predict(self, image: np.ndarray, view=None, known_depth: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 z-depth, > 0 and finite everywhere: conditioned on ``known_depth`` (metres, 0 =
        unknown) when it has at least ``min_known_pixels`` known pixels, else the monocular prediction."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
        if image.dtype == np.uint8:
            image = image.astype(np.float32) / 255.0
        image = image.astype(np.float32)
        known = None if known_depth is None else np.asarray(known_depth, np.float64)
        if known is None or int((np.isfinite(known) & (known > 0)).sum()) < self.min_known_pixels:
            return self.monocular_prediction(image)
        if known.shape != image.shape[:2]:
            raise ValueError(f"known_depth shape {known.shape} does not match the image {image.shape[:2]}")
        return self.to_depth(self.conditioned_prediction(image, self.prompt(image, known)))

    def conditioned_prediction(self, image: np.ndarray, prompt: np.ndarray) -> np.ndarray:
        """The model's metric depth for ``image`` given the ``prompt`` depth (metres), resized to the frame."""
        torch = require("torch")
        p = torch.from_numpy(np.ascontiguousarray(prompt, np.float32))[None, None]
        return self.raw_prediction(image, prompt_depth=p.to(self.device, dtype=self.dtype))

    # --------------------------------------------------------------------------------------------------- release
    def close(self) -> None:
        """Delete both models and empty the CUDA cache. Later calls raise."""
        monocular = getattr(self, "monocular", None)
        if monocular is not None:
            monocular.close()
        self._cache = None
        super().close()
