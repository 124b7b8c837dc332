"""Model-based scores of a result's renders: the CLIP score against the prompt and the Inception score.

Both need model weights, loaded through :func:`text2room.models.common.load_cached_first` (a folder or the
local cache first, the hub only if it is reachable). When a model or package is missing they raise
:class:`MetricUnavailable` — a metric is never faked. Images are (H, W, 3) float32 RGB in [0, 1] or uint8.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import Text2RoomError, error_line
from ..models.common import ModelNotAvailableError, load_cached_first

DEFAULT_CLIP_MODEL = "openai/clip-vit-base-patch16"


class MetricUnavailable(Text2RoomError, RuntimeError):
    """A metric cannot be computed here (a model or package is missing); ``reason`` is one line.
    :func:`~text2room.evaluate.evaluate_run` records it as the metric's ``skipped`` reason."""

    exit_code = 3

    def __init__(self, reason: str):
        reason = " ".join(str(reason).split()) or "unavailable"
        super().__init__(reason)
        self.reason = reason


def _load_pretrained(what: str, model_id: str, loaders: Sequence[Callable]) -> list:
    """:func:`~text2room.models.common.load_cached_first`, a model that cannot be loaded raising
    :class:`MetricUnavailable`."""
    try:
        return load_cached_first(what, model_id, loaders)
    except ModelNotAvailableError as err:
        raise MetricUnavailable(str(err)) from None


def _to_uint8(images) -> list[np.ndarray]:
    out = []
    for im in images:
        im = np.asarray(im)
        if im.ndim != 3 or im.shape[2] != 3:
            raise ValueError(f"expected (H, W, 3) images, got {im.shape}")
        if im.dtype != np.uint8:
            im = (np.clip(im.astype(np.float32), 0, 1) * 255).round().astype(np.uint8)
        out.append(im)
    if not out:
        raise ValueError("no images to score")
    return out


def _pixel_batches(image_processor, images, batch_size: int, device):
    """Model-ready ``pixel_values`` tensors for ``images`` ((H, W, 3) float in [0, 1]), ``batch_size`` at a time."""
    ims = _to_uint8(images)
    for i in range(0, len(ims), batch_size):
        yield image_processor(images=ims[i:i + batch_size], return_tensors="pt")["pixel_values"].to(device)


class ClipScorer:
    """CLIP score of images against a prompt with a transformers CLIP model (``CLIPModel`` + its tokenizer and
    image processor).

    ``score`` is the mean over images of 100·cos(image embedding, text embedding) — plain cosine, **not**
    clamped at 0 (torchmetrics clamps), so the value lies in [-100, 100].
    Loading failure (missing package, weights or network) raises :class:`MetricUnavailable`.
    """

    def __init__(self, model_id_or_path: str = DEFAULT_CLIP_MODEL, device: str = "cpu", batch_size: int = 16):
        try:
            import torch
            from transformers import AutoImageProcessor, AutoTokenizer, CLIPModel
        except ImportError as err:
            raise MetricUnavailable(f"CLIP score needs torch and transformers (pip install 'text2room[models]'): "
                                    f"{error_line(err)}") from None
        self._torch = torch
        self.model_id = str(model_id_or_path)
        self.device = device
        self.batch_size = batch_size
        self.model, self.tokenizer, self.image_processor = _load_pretrained(
            "CLIP model", self.model_id,
            [CLIPModel.from_pretrained, AutoTokenizer.from_pretrained, AutoImageProcessor.from_pretrained])
        self.model = self.model.eval().to(device)

    def text_embedding(self, prompt: str):
        torch = self._torch
        max_len = getattr(self.model.config.text_config, "max_position_embeddings", 77)
        tok = self.tokenizer([prompt], padding=True, truncation=True, max_length=max_len, return_tensors="pt")
        with torch.no_grad():
            e = self.model.get_text_features(input_ids=tok["input_ids"].to(self.device),
                                             attention_mask=tok["attention_mask"].to(self.device))
        e = e if isinstance(e, torch.Tensor) else e.pooler_output  # transformers >= 5 returns an output object
        return torch.nn.functional.normalize(e.float(), dim=-1)

    def image_embeddings(self, images):
        torch = self._torch
        out = []
        for px in _pixel_batches(self.image_processor, images, self.batch_size, self.device):
            with torch.no_grad():
                e = self.model.get_image_features(pixel_values=px)
            e = e if isinstance(e, torch.Tensor) else e.pooler_output
            out.append(torch.nn.functional.normalize(e.float(), dim=-1))
        return torch.cat(out)

    def score(self, images: Sequence[np.ndarray], prompt: str) -> float:
        """Mean over ``images`` ((H, W, 3) float32 in [0, 1] or uint8) of 100·cos(image, ``prompt``)."""
        cos = self.image_embeddings(images) @ self.text_embedding(prompt).T
        return float(100.0 * cos.mean())


def inception_score_from_probs(probs: np.ndarray, eps: float = 1e-12) -> float:
    """IS = exp(E_x KL(p(y|x) || p(y))) of class probabilities (n, k) (rows summing to 1)."""
    p = np.asarray(probs, np.float64)
    if p.ndim != 2 or not len(p):
        raise ValueError(f"expected class probabilities (n, k), got {p.shape}")
    py = p.mean(0, keepdims=True)
    kl = (p * (np.log(p + eps) - np.log(py + eps))).sum(1)
    return float(np.exp(kl.mean()))


class InceptionScorer:
    """Inception score exp(E_x KL(p(y|x) || p(y))) of a set of images.

    ``model_id_or_path=None`` uses torchmetrics' ``InceptionScore`` (FID Inception-v3 weights, which
    torch-fidelity downloads); a path or hub id instead loads a transformers image classification model
    (``AutoModelForImageClassification`` + ``AutoImageProcessor``) whose softmax is p(y|x).
    Loading failure raises :class:`MetricUnavailable`.
    """

    def __init__(self, model_id_or_path: str | None = None, device: str = "cpu", batch_size: int = 16):
        self.device, self.batch_size, self.model_id = device, batch_size, model_id_or_path
        try:
            import torch
        except ImportError:
            raise MetricUnavailable("Inception score needs torch (pip install 'text2room[models]')") from None
        self._torch = torch
        if model_id_or_path is None:
            try:
                from torchmetrics.image.inception import InceptionScore  # pyright: ignore[reportMissingImports]
            except ImportError as err:
                raise MetricUnavailable(f"Inception score needs torchmetrics and torch-fidelity (pip install "
                                        f"torchmetrics torch-fidelity) or a classifier path: {error_line(err)}"
                                        ) from None
            try:
                self._metric = InceptionScore(normalize=True, splits=1).to(device)
            except Exception as err:  # noqa: BLE001
                raise MetricUnavailable(f"cannot load the Inception-v3 weights: {error_line(err)}") from None
            self._kind = "torchmetrics"
        else:
            try:
                from transformers import AutoImageProcessor, AutoModelForImageClassification
            except ImportError as err:
                raise MetricUnavailable(f"Inception score with a classifier needs transformers: {error_line(err)}"
                                        ) from None
            self.model, self.image_processor = _load_pretrained(
                "image classifier", str(model_id_or_path),
                [AutoModelForImageClassification.from_pretrained, AutoImageProcessor.from_pretrained])
            self.model = self.model.eval().to(device)
            self._kind = "transformers"

    def class_probabilities(self, images) -> np.ndarray:
        """(n, k) p(y|x) of the transformers classifier."""
        torch = self._torch
        out = []
        for px in _pixel_batches(self.image_processor, images, self.batch_size, self.device):
            with torch.no_grad():
                logits = self.model(pixel_values=px).logits
            out.append(torch.softmax(logits.float(), -1).cpu().numpy())
        return np.concatenate(out)

    def score(self, images: Sequence[np.ndarray]) -> float:
        if self._kind == "transformers":
            return inception_score_from_probs(self.class_probabilities(images))
        torch = self._torch
        x = torch.from_numpy(np.stack(_to_uint8(images))).permute(0, 3, 1, 2).float() / 255.0
        self._metric.reset()
        self._metric.update(x.to(self.device))
        return float(self._metric.compute()[0])
