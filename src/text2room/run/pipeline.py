"""The Text2Room pipeline, composed the way the paper's Figures 2 and 3 do.

For every pose: ``# 1. render`` the current mesh, ``# 2. clean the mask``, ``# 3. inpaint``,
``# 4. predict depth``, ``# 5. align`` it to the rendered depth, ``# 6. fuse`` the frame into the mesh.
Stage 1 walks the predefined trajectories (with adaptive observation distance, :mod:`text2room.method.adaptive`);
stage 2 (:mod:`text2room.method.completion`) picks poses that see the remaining holes and inpaints them with dilated
masks; then Poisson (:mod:`text2room.method.surface`).

The pipeline holds an :class:`~text2room.models.ports.Inpainter` and a :class:`~text2room.models.ports.DepthEstimator`
and never asks which implementation they are. It writes no files: each fused frame goes to its ``on_frame``
callbacks (e.g. :func:`text2room.exports.formats.frame_writer`), each finished trajectory to ``run_generation``'s
``checkpoint``.
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..camera import Intrinsics, View
from ..config import Text2RoomConfig, check_config, to_dict
from ..exports.formats import pose_record
from ..mesh import Mesh
from ..method.adaptive import adapt_pose
from ..method.completion import completion_rounds
from ..method.depth.alignment import MIN_DISPARITY, align_depth, fit_observed, seam_error
from ..method.fusion import FrameToFuse, FusedMesh, fusion_method
from ..method.masks import clean_mask
from ..method.render import MeshRenderer, RasterRenderer, Render, frustum_faces
from ..method.structure import StructureStage, correct_frame, denoise_depth
from ..method.surface import finalize_mesh
from ..models.ports import (
    DepthEstimator,
    Inpainter,
    Resettable,
    check_depth,
    check_inpainted,
    conditions_on_known_depth,
)
from ..progress import progress_bar

log = logging.getLogger("text2room")


@dataclass
class FrameRecord:
    index: int
    stage: str
    view: View
    prompt: str
    new_faces: int
    removed_faces: int
    unobserved_pixels: int
    trajectory: int = -1
    """Index of the trajectory the frame came from (-1: completion)."""


class PipelineState:
    """Everything needed to resume a run after a finished trajectory.

    ``fused``: the mesh under construction and its consensus weights (a :class:`~text2room.method.fusion.FusedMesh`);
    :attr:`mesh` and :attr:`weights` are copies of its live part.
    """

    def __init__(self, mesh: Mesh | None = None, next_frame: int = 0, weights: np.ndarray | None = None):
        self.fused = FusedMesh(mesh, weights)
        self.next_frame = next_frame
        self.structure_at = 0
        """Fused frames when the structure stage last ran (:mod:`text2room.method.structure`)."""
        self.planes: list | None = None
        """The planes the per-frame structure correction uses (``structure.correct_frames``), None: none found
        yet; ``planes_at``: fused frames when they were found."""
        self.planes_at = 0
        self.gravity_views: dict[str, list[float]] = {}
        """The floor's and the ceiling's heights (world y, m) as each frame saw them (``structure.gravity``)."""
        self.wall_views: list[list[float]] = []
        """Each frame's own views of the mesh's walls, ``[nx, ny, nz, d_mesh, d_frame, level_y, slope, level, Cx, Cy,
        Cz, ax, az, bx, bz]`` (``structure.wall_views``; :func:`~text2room.method.structure.wall_views`)."""
        self.crease_heights: dict[str, float] = {}
        """The floor's and the flat ceiling's heights (world y, m) solved from the walls' feet at the last mesh
        correction (``structure.crease_heights``; :func:`~text2room.method.structure.crease_heights`)."""
        self.records: list[FrameRecord] = []
        self.timings: dict = defaultdict(list)
        self.stats: dict = defaultdict(list)
        """Per-frame quality figures (e.g. the seam error of the alignment)."""

    @property
    def mesh(self) -> Mesh:
        """The fused mesh so far (a copy; O(size): not per frame)."""
        return self.fused.to_mesh()

    @property
    def weights(self) -> np.ndarray:
        """(N,) float64 consensus weight of each vertex of :attr:`mesh` (``fusion.method = 'consensus'``; zeros
        otherwise), see :mod:`text2room.method.fusion.consensus`."""
        return self.fused.weights.copy()


class Text2RoomPipeline:
    """The two stages over a config and the two model ports; its :attr:`state` is the run so far.

    ``progress``: show progress bars. ``on_frame``: a callable, or a list of them, called after each fused
    frame as ``on_frame(record, image, mask, depth)`` with its :class:`FrameRecord`, the inpainted (H, W, 3)
    float RGB image in [0, 1], the (H, W) bool fusion mask (True: filled from this frame) and the (H, W)
    float32 aligned z-depth in metres."""

    def __init__(
        self,
        config: Text2RoomConfig,
        inpainter: Inpainter,
        depth_estimator: DepthEstimator,
        *,
        progress: bool = True,
        on_frame: Callable | list[Callable] | None = None,
    ):
        if not callable(getattr(inpainter, "inpaint", None)):
            raise TypeError("inpainter must have an inpaint(image, mask, prompt, negative_prompt, view) method")
        if not callable(getattr(depth_estimator, "predict", None)):
            raise TypeError("depth_estimator must have a predict(image, view, known_depth) method")
        check_config(config)
        self.config = config
        self.inpainter = inpainter
        self.depth_estimator = depth_estimator
        self.depth_conditioned = conditions_on_known_depth(depth_estimator)
        """Whether the depth model conditions on the known depth (:func:`~..models.ports.conditions_on_known_depth`):
        then its prediction is the paper's first alignment stage, and consensus takes its votes as
        ``fusion.votes`` says."""
        self.progress = progress
        callbacks = [] if on_frame is None else on_frame if isinstance(on_frame, (list, tuple)) else [on_frame]
        self.on_frame: list[Callable] = list(callbacks)
        c = config.camera
        self.intrinsics = Intrinsics.from_fov(c.fov_deg, c.width, c.height)
        self.fusion = fusion_method(config.fusion.method)
        """The :class:`~text2room.method.fusion.FusionMethod` of ``fusion.method``."""
        self.state = PipelineState()

    # ------------------------------------------------------------------ one frame
    def step(
        self,
        renderer: MeshRenderer | RasterRenderer,
        view: View,
        prompt: str,
        negative_prompt: str,
        *,
        normal_threshold: float | None = None,
        dilate_iterations: int | None = None,
        stage: str = "generation",
        upkeep: float = 0.0,
        prerendered: tuple[Render, float] | None = None,
    ) -> FrameRecord | None:
        """Render, inpaint, predict, align and fuse one view into the state's mesh, then hand the frame to the
        ``on_frame`` callbacks; None (nothing fused) if the view sees no hole. ``renderer``: one of the
        state's mesh as it is now (:meth:`renderer_for`). ``upkeep``: seconds spent making it (and on the
        pose), counted into the frame's ``non_model`` timing: everything but the two models. ``prerendered``:
        the view's render by ``renderer`` and the seconds it took, if the caller has made it already."""
        cfg, t = self.config, self.state.timings
        mesh = renderer.mesh
        for model in (self.inpainter, self.depth_estimator):  # optional hook: per-frame seeding (resume)
            if isinstance(model, Resettable):
                model.reset(len(self.state.records))
        # 1. render
        if prerendered is None:
            t0 = time.perf_counter()
            prerendered = (renderer.render(view), time.perf_counter() - t0)
        rendered, seconds = prerendered
        t["render"].append(seconds)
        n_holes = int(rendered.mask.sum())
        if n_holes == 0:
            t["non_model"].append(upkeep + t["render"][-1])
            return None
        # 2. clean the mask
        t0 = time.perf_counter()
        iters = cfg.masks.dilate_iterations if dilate_iterations is None else dilate_iterations
        m = cfg.masks
        cleaned = clean_mask(rendered.mask, rendered.rgb, erode_kernel=m.erode_kernel, dilate_kernel=m.dilate_kernel,
                             dilate_iterations=iters, telea_radius=m.telea_radius, keep_border=m.keep_border)
        fusion_mask = cleaned.inpaint_mask | rendered.mask
        t["masks"].append(time.perf_counter() - t0)
        # 3. inpaint
        t0 = time.perf_counter()
        image = cleaned.image
        if cleaned.inpaint_mask.any():
            out = check_inpainted(self.inpainter.inpaint(image, cleaned.inpaint_mask, prompt, negative_prompt, view),
                                  image)
            image = np.where(cleaned.inpaint_mask[..., None], out, image)  # known pixels stay exactly
        t["inpaint"].append(time.perf_counter() - t0)
        # 4. predict depth: with a model that conditions on the known depth, that is the paper's first alignment
        # stage (depth inpainting, d̂ = F_d(I, d)); a plain monocular model ignores it
        t0 = time.perf_counter()
        f = cfg.fusion
        fusion = self.fusion
        known = np.where(fusion_mask, 0.0, rendered.depth).astype(np.float32)
        predicted = check_depth(self.depth_estimator.predict(image, view, known), rendered.mask.shape)
        t["depth"].append(time.perf_counter() - t0)
        sc = cfg.structure
        structure_s = 0.0
        denoise = sc.enabled and sc.denoise > 1
        if denoise:  # 4a. one sheet, not a surface crumpled by per-pixel noise (structure)
            t0 = time.perf_counter()
            # (its noise where the frame is new: a depth-completion model is smooth where it repeats the mesh)
            predicted = denoise_depth(predicted, sc.denoise, sc.denoise_range, sc.denoise_sigmas, fusion_mask)
            structure_s = time.perf_counter() - t0
            t["structure_denoise"].append(structure_s)
        votes: np.ndarray | None = predicted  # what consensus moves the observed vertices towards
        if self.depth_conditioned and fusion.uses_votes and f.votes != "conditioned":
            votes = None  # a conditioned prediction of the observed pixels repeats the mesh: no new evidence
            if f.votes == "unconditioned" and known.any():  # an independent one: the same model, unconditioned
                t0 = time.perf_counter()
                votes = check_depth(self.depth_estimator.predict(image, view, np.zeros_like(known)),
                                    rendered.mask.shape)
                t["depth_votes"].append(time.perf_counter() - t0)
                if denoise:  # the same filter as the prediction's (4a)
                    t0 = time.perf_counter()
                    votes = denoise_depth(votes, sc.denoise, sc.denoise_range, sc.denoise_sigmas)
                    structure_s += time.perf_counter() - t0
        a = cfg.alignment
        if sc.enabled and sc.correct_frames and self.state.planes:  # 4b. onto the known structure (structure)
            t0 = time.perf_counter()
            gamma, beta, fitted = fit_observed(predicted, rendered.depth, fusion_mask, a)
            if fitted:
                pre = 1.0 / np.maximum(gamma / predicted.astype(np.float64) + beta, MIN_DISPARITY)
                corrected, figures = correct_frame(pre, rendered.depth, fusion_mask, view, self.state.planes, sc)
                predicted = corrected  # (consensus's votes stay the model's own: independent evidence)
                self.state.stats["structure_frame_pixels"].append(figures["pixels"])
            t["structure_frame"].append(time.perf_counter() - t0)
            structure_s += t["structure_frame"][-1]
        # 5. align: the least-squares fit and the smoothing at the mask edges (on top of stage 1, if any)
        t0 = time.perf_counter()
        aligned = align_depth(predicted, rendered.depth, fusion_mask, a)
        t["align"].append(time.perf_counter() - t0)
        if sc.enabled and sc.gravity:  # 5b. pinned to the scene's floor and flat ceiling (structure.gravity)
            t0 = time.perf_counter()
            aligned.depth, figures = StructureStage(sc, self.config.seed).pin_frame(
                self.state, aligned.depth, fusion_mask, view, aligned.fitted, predicted)
            self.state.stats["structure_gravity_pixels"].append(figures["pixels"])
            structure_s += time.perf_counter() - t0
            t["structure_gravity"].append(time.perf_counter() - t0)
        if aligned.fitted:
            self.state.stats["seam_error"].append(seam_error(aligned.depth, rendered.depth, fusion_mask))
        # 6. fuse
        t0 = time.perf_counter()
        fused = self.state.fused
        # the rasteriser's camera-frame vertices for this view, kept up to date by the refinement below
        points = renderer.camera_points(view) if isinstance(renderer, RasterRenderer) else None
        votes_fit = None  # the observed pixels' own prediction, with its own error, for a method that refines them
        if fusion.uses_votes and aligned.fitted and votes is not None:
            votes_fit = aligned.scale, aligned.shift
            if votes is not predicted:  # the unconditioned prediction (or the uncorrected one): its own fit
                votes_fit = fit_observed(votes, rendered.depth, fusion_mask, a)[:2]
        result, pixel_w = fusion.fuse(FrameToFuse(
            mesh, fused.weights, rendered, view, image, aligned.depth, fusion_mask, f,
            normal_threshold=normal_threshold, replace_tolerance=cfg.completion.removal_depth_tolerance,
            votes=votes if fusion.uses_votes else None, votes_fit=votes_fit, candidate_faces=renderer.face_index,
            camera_points=points, stats=self.state.stats))
        fused.add(result, pixel_w.ravel()[result.new_vertex_pixels] if pixel_w is not None else None)
        fused.compact_slots()
        t["fuse"].append(time.perf_counter() - t0)
        t["non_model"].append(upkeep + sum(t[k][-1] for k in ("render", "masks", "align", "fuse")) + structure_s)
        if sc.enabled:  # the structure stage's own work on this frame (4a, 4b, 5b), within non_model
            t["structure_per_frame"].append(structure_s)
        record = FrameRecord(len(self.state.records), stage, view, prompt, result.n_new_faces, result.n_removed_faces,
                             n_holes)
        self.state.records.append(record)
        for callback in self.on_frame:
            callback(record, image, fusion_mask, aligned.depth)
        return record

    def renderer_for(self, view: View | None) -> MeshRenderer | RasterRenderer:
        """A renderer of the current mesh for ``view`` (``render.frame_renderer``: the rasteriser or the Embree ray
        caster): only the live faces in its frustum are rendered, and they are the fusion step's candidates
        (exact, because no fused face has an edge longer than δ_edge; without stretch removal, all live faces).
        ``view`` None: all live faces, for any view."""
        fused, f = self.state.fused, self.config.fusion
        mesh = fused.view()
        bounded = view is not None and f.stretch_removal and fused.n_faces > 0
        if self.config.render.frame_renderer == "raster":
            return RasterRenderer(mesh, fused.alive, view if bounded else None, self.fusion.frustum_margin(f))
        if not bounded:
            return MeshRenderer(mesh, fused.alive)
        assert view is not None  # (bounded)
        return MeshRenderer(mesh, frustum_faces(mesh, view, self.fusion.frustum_margin(f)) & fused.alive)

    # ------------------------------------------------------------------ stage 1
    def run_generation(self, frames: list, checkpoint=None) -> None:
        """Stage 1: fuse ``frames`` (:class:`~text2room.trajectories.Frame`) from ``state.next_frame`` on, each
        pose first moved back if too close (:func:`~text2room.method.adaptive.adapt_pose`). ``checkpoint(state)``:
        called after each finished trajectory."""
        bar = progress_bar(total=len(frames), initial=self.state.next_frame, desc="stage 1: trajectories",
                            unit="frame", disable=not self.progress)
        for k in range(self.state.next_frame, len(frames)):
            frame = frames[k]
            t0 = time.perf_counter()
            start = np.asarray(frame.world_to_camera, np.float64)
            renderer = self.renderer_for(View(self.intrinsics, start))
            self.state.timings["scene_build"].append(time.perf_counter() - t0)
            t_render = time.perf_counter()  # the frame's render at its own pose: fused if the pose stays
            prerendered = (renderer.render(View(self.intrinsics, start)), time.perf_counter() - t_render)
            t0 = time.perf_counter()
            E = adapt_pose(renderer, frame, self.config.trajectory, self.intrinsics, n_faces=self.state.fused.n_faces,
                           whole_mesh=lambda: self.renderer_for(None), rendered=prerendered[0])
            if E is None or not np.array_equal(E, start):  # moved back or discarded: that render was
                prerendered, t0 = None, t_render                # part of choosing the pose
                if E is not None:  # moved back: the frustum changed
                    renderer = self.renderer_for(View(self.intrinsics, E))
            self.state.timings["adapt"].append(time.perf_counter() - t0)
            if E is None:  # still too close to the geometry after the last step back (§3.4): discarded
                self.state.stats["discarded_frames"].append(k)
            else:
                upkeep = self.state.timings["scene_build"][-1] + self.state.timings["adapt"][-1]
                upkeep += self._detect_planes()
                record = self.step(renderer, View(self.intrinsics, E), frame.prompt, frame.negative_prompt,
                                   normal_threshold=frame.surface_normal_threshold, upkeep=upkeep,
                                   prerendered=prerendered)
                if record is not None:
                    record.trajectory = frame.trajectory_index
            self.state.next_frame = k + 1
            bar.update(1)
            bar.set_postfix(faces=self.state.fused.n_faces, refresh=False)
            last_of_trajectory = k + 1 == len(frames) or frames[k + 1].trajectory_index != frame.trajectory_index
            sc = self.config.structure
            due = k + 1 == len(frames) or len(self.state.records) - self.state.structure_at >= sc.every_frames
            if last_of_trajectory and sc.enabled and sc.correct_mesh and due:  # world-frame planes pin the bending
                self.state.structure_at = len(self.state.records)
                figures = StructureStage(self.config.structure, self.config.seed).after_trajectory(self.state)
                self.state.timings["structure"].append(figures.pop("seconds"))
                for key, value in figures.items():
                    self.state.stats[f"structure_{key}"].append(value)
            if checkpoint is not None and last_of_trajectory:
                checkpoint(self.state)
        bar.close()

    def _detect_planes(self) -> float:
        """Find the per-frame correction's planes again when ``structure.detect_every`` frames were fused since
        they were last found (or none were yet); returns the seconds it took."""
        sc, st = self.config.structure, self.state
        if not (sc.enabled and sc.correct_frames) or st.fused.n_faces == 0:
            return 0.0
        if sc.detect_every == 0 or (st.planes is not None and len(st.records) - st.planes_at < sc.detect_every):
            return 0.0
        t0 = time.perf_counter()
        st.planes, st.planes_at = StructureStage(sc, self.config.seed).detect(st), len(st.records)
        seconds = time.perf_counter() - t0
        st.timings["structure_detect"].append(seconds)
        return seconds

    # ------------------------------------------------------------------ stage 2
    def run_completion(self, prompt: str, negative_prompt: str, seed: int) -> int:
        """Stage 2 (:func:`~text2room.method.completion.completion_rounds`) on the mesh of stage 1; returns the number
        of completion frames fused."""
        if not self.config.completion.enabled or self.state.fused.n_faces == 0:
            return 0
        return completion_rounds(self.step, self.renderer_for, lambda: self.state.mesh, self.intrinsics,
                                 self.config.completion, prompt=prompt, negative_prompt=negative_prompt, seed=seed,
                                 timings=self.state.timings, progress=self.progress)

    # ------------------------------------------------------------------ final mesh
    def finalize(self) -> Mesh:
        return finalize_mesh(self.state.mesh, self.config.postprocess, self.config.seed)

    def records_json(self) -> list[dict]:
        return records_json(self.state.records)

    def config_json(self) -> dict:
        return to_dict(self.config)


def frustum_margin(fusion) -> float:
    """Metres around a view's frustum whose faces go into its renderer, for ``fusion`` (a
    :class:`~text2room.config.FusionConfig`): its method's :meth:`~..method.fusion.FusionMethod.frustum_margin`."""
    return fusion_method(fusion.method).frustum_margin(fusion)


def records_json(records: list[FrameRecord]) -> list[dict]:
    """JSON-ready poses of the frames (see :func:`text2room.exports.formats.pose_record`)."""
    return [pose_record(r.view, index=r.index, stage=r.stage, trajectory=r.trajectory, prompt=r.prompt,
                        new_faces=r.new_faces, removed_faces=r.removed_faces, unobserved_pixels=r.unobserved_pixels)
            for r in records]
