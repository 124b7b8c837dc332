"""The two model ports of the pipeline. Any object with these methods plugs in (structural typing).

Arrays (all numpy):

* ``image``: (H, W, 3) float32 RGB in [0, 1].
* ``mask``: (H, W) bool, **True where the pixel is unobserved** and must be generated.
* ``depth`` / ``known_depth``: (H, W) float32 z-depth in metres (distance along the camera's optical axis);
  ``known_depth`` is 0 where unknown.
* ``view``: :class:`text2room.camera.View` — intrinsics and the 4x4 world-to-camera pose (OpenCV frame,
  world +y up). Real models ignore it; the synthetic world uses it.

The pipeline never asks which implementation it holds. A port may also have the optional hooks
:class:`Resettable` (``reset(frame)``) and :class:`Closeable` (``close()``); the pipeline calls them when a
port has them.

A depth estimator that conditions on ``known_depth`` (a depth-*inpainting* model, the paper's
``d̂ = F_d(I, d)``, §3.2) says so with the class attribute ``conditions_on_known_depth = True``; the pipeline
reads it once, with :func:`conditions_on_known_depth`, when it is built. Called with ``known_depth`` 0
everywhere, such a model must return its plain, unconditioned prediction (the pipeline asks for one to get
votes on the observed pixels that do not copy the mesh, :mod:`text2room.method.fusion.consensus`).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..camera import View
from ..errors import PortContractError


@runtime_checkable
class Inpainter(Protocol):
    def inpaint(self, image: np.ndarray, mask: np.ndarray, prompt: str, negative_prompt: str, view: View) -> np.ndarray:
        """Fill the pixels where ``mask`` is True according to ``prompt``; return (H, W, 3) float32 in [0, 1].

        Pixels where ``mask`` is False must come back unchanged (the pipeline pastes them back anyway).
        A ``mask`` that is True everywhere asks for a whole new image (the start frame).
        """
        ...


@runtime_checkable
class DepthEstimator(Protocol):
    def predict(self, image: np.ndarray, view: View, known_depth: np.ndarray) -> np.ndarray:
        """Predict (H, W) float32 z-depth in metres, > 0 and finite everywhere.

        The scale need not be right: the pipeline aligns the prediction to ``known_depth`` (0 = unknown).
        Models that condition on ``known_depth`` (depth inpainting) declare ``conditions_on_known_depth =
        True`` (module docstring).
        """
        ...


def conditions_on_known_depth(model) -> bool:
    """Whether the depth estimator ``model`` conditions its prediction on ``known_depth`` (its attribute
    ``conditions_on_known_depth``; False when it has none). Anything but a bool breaks the contract."""
    flag = getattr(model, "conditions_on_known_depth", False)
    if not isinstance(flag, (bool, np.bool_)):
        raise PortContractError(f"depth estimator's conditions_on_known_depth is {flag!r}: it must be True or False")
    return bool(flag)


def model_name(model) -> str:
    """A port's name for ``run.json``: its ``name`` attribute, else its class name."""
    name = getattr(model, "name", None)
    return name if isinstance(name, str) and name else type(model).__name__


@runtime_checkable
class Resettable(Protocol):
    """Optional hook of either port: models that draw random numbers per frame."""

    def reset(self, frame: int) -> None:
        """Called by the pipeline before every frame, with the frame's index (the number of frames fused so
        far): draw that frame's randomness from it, so that a resumed run repeats an uninterrupted one."""
        ...


@runtime_checkable
class Closeable(Protocol):
    """Optional hook of either port: models that hold memory (weights, GPU buffers)."""

    def close(self) -> None:
        """Called once by :func:`text2room.generate` after the last frame (the completion stage), before
        Poisson reconstruction: free the model's memory. The port is not called again."""
        ...


FLOAT_RGB_SLACK = 0.1
"""How far outside [0, 1] an inpainter's float pixels may be (clipped, e.g. a resize's overshoot)."""


def check_inpainted(out, like: np.ndarray) -> np.ndarray:
    """Validate an inpainter's output against the input image; return it as float32 in [0, 1].

    Floats are taken as RGB in [0, 1] (a small overshoot, within :data:`FLOAT_RGB_SLACK`, is clipped; floats
    further out, e.g. 0..255, are refused); uint8 as 0..255. Anything else breaks the contract."""
    out = np.asarray(out)
    if out.shape != like.shape:
        raise PortContractError(f"inpainter returned shape {out.shape}, expected {like.shape} (H, W, 3)")
    if out.dtype == np.uint8:
        return out.astype(np.float32) / 255.0
    if out.dtype == bool or not np.issubdtype(out.dtype, np.floating):
        raise PortContractError(f"inpainter returned {out.dtype} pixels: return float RGB in [0, 1] or uint8 0..255")
    if not np.isfinite(out).all():
        raise PortContractError("inpainter returned NaN or inf pixels")
    lo, hi = float(out.min()), float(out.max())
    if lo < -FLOAT_RGB_SLACK or hi > 1.0 + FLOAT_RGB_SLACK:
        raise PortContractError(f"inpainter returned float pixels from {lo:.4g} to {hi:.4g}: return float RGB in "
                                f"[0, 1] (divide 0..255 by 255) or uint8 0..255")
    return np.clip(out.astype(np.float32), 0.0, 1.0)


def check_depth(depth, shape: tuple[int, int]) -> np.ndarray:
    """Validate a depth estimator's output: (H, W) positive, finite z-depth (floats or integers, never bool);
    return it as float32."""
    depth = np.asarray(depth)
    if depth.shape != tuple(shape):
        raise PortContractError(f"depth estimator returned shape {depth.shape}, expected {tuple(shape)}")
    if depth.dtype == bool or not (np.issubdtype(depth.dtype, np.floating) or np.issubdtype(depth.dtype, np.integer)):
        raise PortContractError(f"depth estimator returned {depth.dtype} values: return float depth in metres")
    if not (np.isfinite(depth).all() and (depth > 0).all()):
        raise PortContractError("depth estimator returned values that are <= 0, NaN or inf")
    depth = depth.astype(np.float32)
    if not np.isfinite(depth).all() or depth.max() > 1e4:
        raise PortContractError(f"depth estimator returned depths up to {float(depth.max()):.3g}: return z-depth "
                                f"in metres (at most 10 km)")
    return depth
