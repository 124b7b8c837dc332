"""Fusion (§3.3): how a frame's surface joins the mesh, behind one small protocol.

``fusion.method`` names a :class:`FusionMethod` of :data:`FUSION_METHODS` (:func:`register_fusion_method` adds
one): :class:`MeshFusion` (the paper's, :mod:`.mesh`) or :class:`ConsensusFusion` (the default, :mod:`.consensus`).
The pipeline holds one and calls :meth:`FusionMethod.fuse` for every frame. The compiled loops of both are in
:mod:`._kernels`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...camera import View
from ...config import FusionConfig
from ...mesh import Mesh
from ...registry import lookup, register
from ..render import Render
from .mesh import FusedMesh, FusionResult, fuse_frame

__all__ = ["FrameToFuse", "FusionMethod", "MeshFusion", "ConsensusFusion", "FUSION_METHODS", "register_fusion_method",
           "fusion_method", "FusedMesh", "FusionResult", "fuse_frame"]


@dataclass
class FrameToFuse:
    """One frame at the fusion step (what the pipeline hands a :class:`FusionMethod`).

    ``mesh``: the fused mesh's live buffers (:meth:`FusedMesh.view`), moved in place by a method that refines what
    a frame observed; ``weights``: its (N,) consensus weights (writable); ``rendered``: the frame's render of it;
    ``image``: (H, W, 3) float RGB; ``depth``: (H, W) aligned z-depth in metres; ``new_region``: (H, W) bool, the
    pixels fused from this frame; ``config``: the ``fusion`` settings. ``votes``, ``votes_fit``: the frame's own
    prediction of what it observed and its two-number disparity fit (γ, β), or None (no independent vote, or no
    fit). ``candidate_faces``, ``camera_points``: the renderer's faces in view and its camera-frame vertices (see
    :func:`fuse_frame`); ``stats``: the run's per-frame figures (a method may append to them)."""

    mesh: Mesh
    weights: np.ndarray
    rendered: Render
    view: View
    image: np.ndarray
    depth: np.ndarray
    new_region: np.ndarray
    config: FusionConfig
    normal_threshold: float | None = None
    replace_tolerance: float = 0.1
    votes: np.ndarray | None = None
    votes_fit: tuple[float, float] | None = None
    candidate_faces: np.ndarray | None = None
    camera_points: np.ndarray | None = None
    stats: dict | None = None


class FusionMethod:
    """How a frame joins the mesh (``fusion.method``; :data:`FUSION_METHODS`, :func:`register_fusion_method`).

    The pipeline holds one and calls :meth:`fuse` for every frame; it computes the frame's own votes only for a
    method with :attr:`uses_votes`. Subclass it, or give any object these members."""

    uses_votes: bool = False
    """Whether :meth:`fuse` wants ``frame.votes`` (the model's own prediction of the observed pixels)."""

    def frustum_margin(self, config: FusionConfig) -> float:
        """Metres around a view's frustum whose faces go into its renderer: just over δ_edge, the longest edge a
        fused face can have (the fusion step's candidates are the faces in view)."""
        return 1.01 * config.edge_threshold + 1e-3

    def fuse(self, frame: FrameToFuse) -> tuple[FusionResult, np.ndarray | None]:
        """Fuse ``frame``: the result to apply (:meth:`FusedMesh.add`) and the (H, W) per-pixel weights of its new
        vertices (None: zero weights)."""
        raise NotImplementedError


class MeshFusion(FusionMethod):
    """The paper's fusion (§3.3), first come: the first frame that sees a surface fixes it. ``function``: the
    frame-fusion function (the arguments and result of :func:`fuse_frame`)."""

    def __init__(self, function: Callable[..., FusionResult] | None = None):
        self.function = fuse_frame if function is None else function

    def fuse(self, frame: FrameToFuse) -> tuple[FusionResult, np.ndarray | None]:
        return self.function(frame.mesh, frame.rendered, frame.view, frame.image, frame.depth, frame.new_region,
                             config=frame.config, normal_threshold=frame.normal_threshold,
                             replace_tolerance=frame.replace_tolerance, candidate_faces=frame.candidate_faces,
                             camera_points=frame.camera_points), None


class ConsensusFusion(MeshFusion):
    """Consensus fusion (:mod:`.consensus`): new content is fused as :class:`MeshFusion` does, and before
    that the frame's own votes move the vertices it observed towards them (each vertex a weighted running
    mean); the new vertices get the frame's per-pixel observation weights."""

    uses_votes = True

    def frustum_margin(self, config: FusionConfig) -> float:
        return 2.0 * config.edge_threshold + 1e-3  # refined vertices may stretch an edge a little

    def fuse(self, frame: FrameToFuse) -> tuple[FusionResult, np.ndarray | None]:
        from .consensus import observation_weights, refine_from_frame

        f = frame.config
        pixel_w = observation_weights(frame.depth, frame.view, f.edge_radius)
        if frame.votes is not None and frame.votes_fit is not None:
            scale, shift = frame.votes_fit
            moved = refine_from_frame(frame.mesh, frame.weights, frame.rendered, frame.view, frame.votes,
                                      scale=scale, shift=shift, new_region=frame.new_region,
                                      edge_radius=f.edge_radius, max_weight=f.max_weight,
                                      candidate_faces=frame.candidate_faces, camera_points=frame.camera_points)
            if frame.stats is not None:
                frame.stats["refined_vertices"].append(moved)
        result, _ = super().fuse(frame)
        return result, pixel_w


FUSION_METHODS: dict[str, FusionMethod | Callable[..., FusionResult]] = {"consensus": ConsensusFusion(),
                                                                        "mesh": MeshFusion()}
"""``fusion.method`` -> its :class:`FusionMethod`: 'consensus' (:class:`ConsensusFusion`, the default) and 'mesh'
(:class:`MeshFusion`, the paper's). A plain frame-fusion function registered here fuses as 'mesh' does."""


def register_fusion_method(name: str, method: FusionMethod | Callable[..., FusionResult]) -> None:
    """Make ``fusion.method = name`` fuse each frame with ``method``: a :class:`FusionMethod`, or a frame-fusion
    function with the arguments and result of :func:`fuse_frame` (then fused as 'mesh' is). A name registered again
    replaces the earlier one."""
    register(FUSION_METHODS, name, method, "fusion method")


def fusion_method(name: str) -> FusionMethod:
    """The :class:`FusionMethod` of ``fusion.method = name`` (a one-line ConfigError for an unknown name)."""
    method = lookup(FUSION_METHODS, name, "fusion method")
    return method if callable(getattr(method, "fuse", None)) else MeshFusion(method)
