"""Transformers adapter: the :class:`~.ports.DepthEstimator` port on any ``AutoModelForDepthEstimation``.

Default: Depth Anything V2 Metric Indoor Small (metric z-depth in metres, Apache-2.0). Models that predict
disparity (relative Depth Anything, DPT/MiDaS) are inverted. The prediction is resized to the frame (bilinear) and
never passes on a value <= 0, NaN or inf: such pixels take the nearest valid value and a warning says how many.

Only numpy is imported at module level; torch and transformers are imported when a model is loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import numpy as np

from . import common
from .common import Releasable, logger, require

DEFAULT_DEPTH_MODEL = "depth-anything/Depth-Anything-V2-Metric-Indoor-Small-hf"
"""Metric indoor depth (Apache-2.0). Alternatives: ``depth-anything/Depth-Anything-V2-Small-hf`` (relative, disparity),
``Intel/zoedepth-nyu-kitti`` (metric), ``Intel/dpt-hybrid-midas`` (relative, disparity), or a local folder."""

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
_METRIC_MODEL_TYPES = {"zoedepth", "glpn", "depth_pro", "prompt_depth_anything"}
_DISPARITY_MODEL_TYPES = {"dpt"}


def detect_output_kind(config=None, model_id: str = "") -> str:
    """'depth' or 'disparity' for a depth model, from its config and name.

    Depth Anything's ``depth_estimation_type`` ('metric' -> depth, 'relative' -> disparity) decides first; then
    metric model families (ZoeDepth, GLPN, Depth Pro) -> depth; DPT / MiDaS -> disparity; a name with 'metric' or
    'zoedepth' -> depth; otherwise disparity (what relative models output).
    """
    name = str(model_id).lower()
    est = str(getattr(config, "depth_estimation_type", "") or "").lower()
    if est == "metric":
        return "depth"
    if est == "relative":
        return "disparity"
    model_type = str(getattr(config, "model_type", "") or "").lower()
    if model_type in _METRIC_MODEL_TYPES:
        return "depth"
    if model_type in _DISPARITY_MODEL_TYPES:
        return "disparity"
    if "metric" in name or "zoedepth" in name:
        return "depth"
    return "disparity"


def repair_positive(values: np.ndarray, minimum: float) -> tuple[np.ndarray, int]:
    """Replace values that are <= 0, NaN or inf by the nearest valid value, then clamp to >= ``minimum``.

    Returns ``(repaired float32 array, number of pixels replaced or clamped)``. With no valid value at all, every
    pixel becomes 1.0.
    """
    values = np.asarray(values, dtype=np.float32)
    invalid = ~np.isfinite(values) | (values <= 0)
    n_bad = int(invalid.sum())
    out = values.copy()
    if n_bad:
        if n_bad == values.size:
            out[:] = 1.0
        else:
            from scipy.ndimage import distance_transform_edt

            idx = cast(np.ndarray, distance_transform_edt(invalid, return_distances=False, return_indices=True))
            out = out[tuple(idx)]
    small = out < minimum
    n_small = int(small.sum())
    if n_small:
        out = np.maximum(out, np.float32(minimum))
    return out.astype(np.float32), n_bad + n_small


class TransformersDepth(Releasable):
    """Monocular depth through ``AutoModelForDepthEstimation`` + ``AutoImageProcessor``.

    * ``output``: 'depth' (the model predicts z-depth), 'disparity' (inverse depth: returned as 1 / disparity) or
      'auto' (:func:`detect_output_kind`).
    * ``min_depth``: depth values (metres) are clamped to at least this; disparities to at least
      ``max(disparity) * min_disparity_ratio`` (so the far limit is finite).
    * ``model`` / ``processor`` objects may be passed instead of loading (``model_obj=``, ``processor=``).

    ``known_depth`` is ignored (a plain monocular model); the pipeline aligns the scale. A Prompt Depth Anything
    model, which conditions on known depth, is refused here: it is :class:`~text2room.models.PromptDepthAnything`'s.
    """

    conditions_on_known_depth = False
    flag = "--depth-model"

    def __init__(
        self,
        model: str | None = None,
        *,
        device: str = "auto",
        output: str = "auto",
        dtype=None,
        min_depth: float = 1e-3,
        min_disparity_ratio: float = 1e-4,
        model_obj=None,
        processor=None,
    ):
        if output not in ("auto", "depth", "disparity"):
            raise ValueError(f"output must be 'auto', 'depth' or 'disparity', got {output!r}")
        self.model_id = str(model or DEFAULT_DEPTH_MODEL)
        self.device = common.resolve_device(device)
        self.dtype = common.resolve_dtype(self.device, dtype)
        self.min_depth = float(min_depth)
        self.min_disparity_ratio = float(min_disparity_ratio)
        self._owns_model = model_obj is None
        if model_obj is None:
            model_obj = self._load_model()
            if processor is None:
                processor = self._load_processor()
        model_type = str(getattr(getattr(model_obj, "config", None), "model_type", ""))
        if model_type == "prompt_depth_anything" and not self.conditions_on_known_depth:
            raise common.ModelNotAvailableError(
                self.model_id, self.flag, message=f"model '{self.model_id}' is Prompt Depth Anything, a depth-"
                f"inpainting model: pass it as --prompt-depth-model (models.prompt_depth_model); {self.flag} takes "
                f"the monocular model")
        self.model: Any = model_obj.to(self.device, dtype=self.dtype).eval()
        self.processor = processor
        self.output = (detect_output_kind(getattr(model_obj, "config", None), self.model_id) if output == "auto"
                       else output)
        logger.info("depth model %s predicts %s", self.model_id, self.output)

    @property
    def name(self) -> str:
        """The model id or folder (``run.json``)."""
        return self.model_id

    # ---------------------------------------------------------------------------------------------------- loading
    def _source(self) -> str:
        return str(Path(self.model_id).expanduser()) if common.looks_like_path(self.model_id) else self.model_id

    def _load_model(self):
        transformers = require("transformers")
        major = int(transformers.__version__.split(".")[0])
        key = "dtype" if major >= 5 else "torch_dtype"
        auto = transformers.AutoModelForDepthEstimation
        return common.load_guarded(lambda: auto.from_pretrained(self._source(), **{key: self.dtype}), self.model_id,
                                   self.flag)

    def _load_processor(self):
        transformers = require("transformers")
        try:
            return transformers.AutoImageProcessor.from_pretrained(self._source())
        except (OSError, ValueError, KeyError, TypeError) as err:
            logger.warning(
                "depth model %s has no usable image processor (%s); using a plain resize + ImageNet normalisation",
                self.model_id,
                common.one_line(err, 120),
            )
            return None

    # ------------------------------------------------------------------------------------------------- inference
    def _fallback_inputs(self, image: np.ndarray):
        """Resize (shorter side to the model's image size, sides multiples of the patch size) and normalise."""
        import cv2

        torch = require("torch")
        cfg = self.model.config
        backbone = getattr(cfg, "backbone_config", None)
        size = getattr(backbone, "image_size", None) or getattr(cfg, "image_size", None) or 518
        size = int(size if isinstance(size, int) else max(size))
        patch = getattr(cfg, "patch_size", None) or getattr(backbone, "patch_size", None) or 32
        patch = int(patch if isinstance(patch, int) else max(patch))
        H, W = image.shape[:2]
        scale = size / min(H, W)
        h = max(patch, int(round(H * scale / patch)) * patch)
        w = max(patch, int(round(W * scale / patch)) * patch)
        x = cv2.resize(image.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)
        x = (np.clip(x, 0, 1) - np.array(IMAGENET_MEAN, np.float32)) / np.array(IMAGENET_STD, np.float32)
        return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)))[None]

    def _inputs(self, image: np.ndarray):
        if self.processor is None:
            return self._fallback_inputs(image)
        u8 = (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
        kwargs = {"do_pad": False} if getattr(self.processor, "do_pad", False) else {}
        return self.processor(images=u8, return_tensors="pt", **kwargs)["pixel_values"]

    def raw_prediction(self, image: np.ndarray, **model_inputs) -> np.ndarray:
        """The model's raw output (depth or disparity, per :attr:`output`) resized to the frame: (H, W) float32.
        ``model_inputs``: further tensors for the model's forward (e.g. Prompt Depth Anything's ``prompt_depth``)."""
        if self.model is None:
            raise RuntimeError(f"{type(self).__name__} for '{self.model_id}' was closed")
        torch = require("torch")
        H, W = image.shape[:2]
        pixel_values = self._inputs(image).to(self.device, dtype=self.dtype)
        with torch.inference_mode():
            pred = self.model(pixel_values=pixel_values, **model_inputs).predicted_depth
        if pred.ndim == 2:
            pred = pred[None]
        pred = pred[:1, None].float()
        pred = torch.nn.functional.interpolate(pred, size=(H, W), mode="bilinear", align_corners=False)
        return pred[0, 0].cpu().numpy().astype(np.float32)

    def predict(self, image: np.ndarray, view=None, known_depth: np.ndarray | None = None) -> np.ndarray:
        """(H, W) float32 z-depth, > 0 and finite everywhere."""
        image = np.asarray(image)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
        if image.dtype == np.uint8:
            image = image.astype(np.float32) / 255.0
        raw = self.raw_prediction(image.astype(np.float32))
        return self.to_depth(raw)

    def to_depth(self, raw: np.ndarray) -> np.ndarray:
        """Turn a raw prediction into valid depth: repair, clamp and (for disparity) invert; log what was repaired."""
        raw = np.asarray(raw, dtype=np.float32)
        if self.output == "disparity":
            finite = raw[np.isfinite(raw) & (raw > 0)]
            floor = float(finite.max()) * self.min_disparity_ratio if finite.size else 1.0
            disp, n = repair_positive(raw, max(floor, 1e-12))
            depth = (1.0 / disp.astype(np.float64)).astype(np.float32)
            depth, n2 = repair_positive(depth, self.min_depth)
            n += n2
        else:
            depth, n = repair_positive(raw, self.min_depth)
        if n:
            logger.warning(
                "depth model %s: repaired %d of %d values that were <= 0, NaN, inf or below the minimum",
                self.model_id,
                n,
                raw.size,
            )
        return depth

    # --------------------------------------------------------------------------------------------------- release
    def close(self) -> None:
        """Delete the model and empty the CUDA cache. Later calls raise."""
        self.model = None
        self.processor = None
        common.release_memory()
