"""A run: one generation from its checked inputs to its published outputs.

:class:`Run` owns what a run has besides the pipeline: its output folder and staging folder with their lock
(:mod:`.folder`), the checkpoint it resumes from and saves (:mod:`.checkpoint`), its fingerprint (the run id), the
background writer, its timings, face counts and outputs (:mod:`.outputs`). :func:`text2room.generate` composes it
with the backend and the pipeline::

    with Run(prompt, config, frames, out_dir, resume=resume, overwrite=overwrite) as run:
        run.check_folder()                    # the folder's refusals, a checkpoint to resume: nothing written
        backend = run.load_backend("synthetic")
        run.open()                            # the staging folder, locked; the background writer
        result = run.execute(backend)         # stages 1 and 2, the final surface, the outputs

Leaving the ``with`` block waits for nothing and releases the lock; a run that fails keeps its staging folder (and
checkpoint) for ``resume``, except after an :class:`EmptyMeshError`, which no resume can mend.
"""

from __future__ import annotations

import logging
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from ..config import Text2RoomConfig
from ..errors import Text2RoomError
from ..exports.formats import BackgroundWriter, frame_writer, write_json, write_ply
from ..mesh import Mesh
from ..method.fusion import FusedMesh
from ..method.surface import finalize_mesh, is_watertight
from ..models.ports import Closeable, DepthEstimator, Inpainter
from .backends import Backend, build_backend
from .checkpoint import Checkpointer, load_checkpoint, run_fingerprint
from .folder import STAGING, check_out_dir, clear, prepare_out_dir, publish, unlock_staging
from .outputs import run_record, write_result_files
from .pipeline import PipelineState, Text2RoomPipeline

log = logging.getLogger("text2room")


@dataclass
class GenerationResult:
    mesh: Mesh
    """The final (Poisson, watertight) mesh."""
    paths: dict
    """Output name -> path."""
    timings: dict
    """Stage -> seconds."""
    n_frames: int
    watertight: bool


class EmptyMeshError(Text2RoomError):
    """The fused or final mesh came out empty (or too small to be a room): the settings or the depth cannot
    make one. The message names the stage and the likely cause."""


MIN_FACES = 100
"""Fewer faces than this after a stage is not a room (the --fast bedroom has about 300k after stage 1)."""
MIN_RESOLUTION = 64
"""Frames smaller than this (pixels, the shorter side) are the likely cause of an empty mesh."""
MIN_DEPTH_M, MAX_DEPTH_M = 0.05, 100.0
"""A median aligned depth outside this range (metres) is the likely cause of an empty mesh."""


def check_mesh(mesh: Mesh, stage: str, config: Text2RoomConfig, depth_medians: list) -> None:
    """Raise :class:`EmptyMeshError` if ``mesh`` (after ``stage``) has fewer than :data:`MIN_FACES` faces,
    naming the likely cause: frames too small, or depth the fusion cannot use (``depth_medians``: the median
    aligned depth of each fused frame, metres)."""
    if mesh.n_faces >= MIN_FACES:
        return
    w, h = config.camera.width, config.camera.height
    causes = []
    if min(w, h) < MIN_RESOLUTION:
        causes.append(f"the frames are too small ({w}x{h} px: use --resolution {MIN_RESOLUTION} or more)")
    d = float(np.median(depth_medians)) if depth_medians else None
    if d is None or not MIN_DEPTH_M <= d <= MAX_DEPTH_M or not causes:
        seen = f"median {d:.3g} m" if d is not None else "no frame fused"
        causes.append(f"the depth is unusable ({seen}; it must be z-depth in metres, about {MIN_DEPTH_M:g} to "
                      f"{MAX_DEPTH_M:g}: uint16 millimetres must be divided by 1000)")
    raise EmptyMeshError(f"the mesh is empty after {stage} ({mesh.n_faces} faces): likely " + ", or ".join(causes))


class Run:
    """One run of ``prompt`` with the resolved ``config`` over ``frames`` (the stage-1 frames), into ``out_dir``
    (None: nothing is written, only the mesh returned).

    ``resume``: continue the unfinished run in ``out_dir`` from its checkpoint; ``overwrite``: remove the files of
    the text2room run ``out_dir`` holds first (nothing else); ``progress``: progress bars; ``started``: the
    ``time.perf_counter()`` the run's total time counts from (default: now)."""

    def __init__(self, prompt: str, config: Text2RoomConfig, frames: list, out_dir: str | Path | None = None, *,
                 resume: bool = False, overwrite: bool = False, progress: bool = True,
                 started: float | None = None):
        self.prompt, self.config, self.frames = prompt, config, frames
        self.out = Path(out_dir) if out_dir is not None else None
        self.resume, self.overwrite, self.progress = resume, overwrite, progress
        self.started = time.perf_counter() if started is None else started
        self.fingerprint = run_fingerprint(prompt, config)
        """The run id (``run.json``'s ``run_id``, the PLY headers'): a hash of the prompt and the config."""
        self.staging: Path | None = None
        """The staging folder the run writes into until it is finished (None: not yet, or no ``out_dir``)."""
        self.state: PipelineState | None = None
        """The checkpoint's pipeline state of a run resumed (:meth:`check_folder`), else None."""
        self.writer: BackgroundWriter | None = None
        self.timings: dict = {}
        """Stage -> seconds: ``models``, ``stage1_generation``, ``stage2_completion``, ``postprocess``, ``glb``,
        ``outputs``, ``total``."""
        self.paths: dict = {}
        """Output name -> path (in the staging folder until published, then in ``out_dir``)."""
        self.faces: dict = {}
        """Faces after ``stage1``, ``stage2`` and of the ``final`` mesh."""
        self._depth_medians: list = []  # the median aligned depth of each fused frame (an empty mesh's message)
        self._steps: dict = {}  # the final surface's steps -> seconds

    def __enter__(self) -> Run:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.writer is not None:
            self.writer.close(raise_errors=False)  # (after a failure; a finished run has waited for its writes)
        if self.staging is None:
            return
        unlock_staging(self.staging)
        if isinstance(exc, EmptyMeshError):  # no resume can help: the same settings give the same empty mesh
            shutil.rmtree(self.staging, ignore_errors=True)
            assert self.out is not None  # (staging is only made in an out folder)
            if self.out.is_dir() and not any(self.out.iterdir()):
                self.out.rmdir()

    @property
    def first_camera_center(self) -> np.ndarray:
        """(3,) world position of the first camera (the first frame is never moved: it anchors the scale)."""
        return np.linalg.inv(self.frames[0].world_to_camera)[:3, 3]

    def check_folder(self) -> None:
        """The output folder's refusals (:func:`~.folder.check_out_dir`) and, with ``resume``, the checkpoint of the
        unfinished run there (locked, loaded and checked): all before the models load; nothing new is written."""
        if self.out is None:
            return
        check_out_dir(self.out, resume=self.resume, overwrite=self.overwrite)
        if self.resume and (self.out / STAGING).is_dir():
            self.staging = prepare_out_dir(self.out, resume=self.resume, overwrite=self.overwrite)
            frames_dir = self.staging / "frames" if self.config.output.save_frames else None
            self.state = load_checkpoint(self.staging, self.fingerprint, len(self.frames), frames_dir)

    def load_backend(self, name: str, *, inpainter=None, depth_estimator=None) -> Backend:
        """The backend ``name``'s ports (or your own: :func:`~.backends.build_backend`), timed as ``models``."""
        t0 = time.perf_counter()
        backend = build_backend(name, self.prompt, self.config, self.first_camera_center, inpainter=inpainter,
                                depth_estimator=depth_estimator)
        self.timings["models"] = time.perf_counter() - t0
        return backend

    def open(self) -> None:
        """The staging folder, made and locked (if :meth:`check_folder` did not), and the background writer that
        frames, checkpoints and the stage-1 mesh go to (the same bytes; done with before Poisson)."""
        if self.out is not None and self.staging is None:
            self.staging = prepare_out_dir(self.out, resume=self.resume, overwrite=self.overwrite)
        self.writer = BackgroundWriter() if self.staging is not None else None

    def execute(self, backend: Backend) -> GenerationResult:
        """Stages 1 (the trajectories) and 2 (completion), the final surface and the outputs."""
        pipe = self.pipeline(backend)
        self.generation(pipe)
        stage2, n_completion = self.completion(pipe, backend)
        final = self.final_surface(stage2)
        del stage2
        watertight = is_watertight(final)
        if self.staging is not None:
            self.write_outputs(pipe, final, backend, n_completion=n_completion, watertight=watertight)
        else:
            self.timings["total"] = time.perf_counter() - self.started
        return GenerationResult(final, {k: Path(v) for k, v in self.paths.items()}, self.timings,
                                len(pipe.state.records), watertight)

    def pipeline(self, backend: Backend) -> Text2RoomPipeline:
        """The pipeline on the backend's ports, with the checkpoint's state when resuming, and the frames written
        to the staging folder (when the config saves them)."""
        medians = self._depth_medians
        on_frame = [lambda record, image, mask, depth: medians.append(float(np.median(depth[::8, ::8])))]
        if self.staging is not None and self.config.output.save_frames:
            on_frame.append(frame_writer(self.staging / "frames", self.writer))
        # (the pipeline checks at run time that they have inpaint() / predict())
        pipe = Text2RoomPipeline(self.config, cast(Inpainter, backend.inpainter),
                                 cast(DepthEstimator, backend.depth_estimator), progress=self.progress,
                                 on_frame=on_frame)
        if self.state is not None:
            pipe.state = self.state
            log.info("resuming at frame %d of %d", self.state.next_frame, len(self.frames))
        elif self.staging is not None:  # an unfinished run that died before its first checkpoint: start it afresh
            clear(self.staging)
        return pipe

    def generation(self, pipe: Text2RoomPipeline) -> None:
        """Stage 1, checkpointed; its mesh is written on the background thread during stage 2."""
        save = (Checkpointer(self.staging, self.fingerprint, len(self.frames), self.writer)
                if self.staging is not None else None)
        t0 = time.perf_counter()
        pipe.run_generation(self.frames, checkpoint=save)
        self.timings["stage1_generation"] = time.perf_counter() - t0
        stage1 = pipe.state.mesh
        check_mesh(stage1, "stage 1", self.config, self._depth_medians)
        self.faces["stage1"] = stage1.n_faces
        if self.staging is not None:  # its copy is not kept through Poisson
            assert self.writer is not None  # (made with the staging folder)
            self.paths["mesh_stage1"] = self.staging / "mesh_stage1.ply"
            self.writer.submit(write_ply, stage1.compact(), self.paths["mesh_stage1"], self.fingerprint)

    def completion(self, pipe: Text2RoomPipeline, backend: Backend) -> tuple[Mesh, int]:
        """Stage 2: the stage-2 mesh and the number of completion frames. The fusion buffers and the models are
        freed after it (before Poisson), and the writer's queue is done with."""
        t0 = time.perf_counter()
        c = self.config
        n_completion = pipe.run_completion(self.prompt, c.negative_prompt, c.seed)
        self.timings["stage2_completion"] = time.perf_counter() - t0
        stage2 = pipe.state.mesh
        self.faces["stage2"] = stage2.n_faces
        check_mesh(stage2, "stage 2", c, self._depth_medians)
        pipe.state.fused = FusedMesh()
        for model in (backend.inpainter, backend.depth_estimator):
            if isinstance(model, Closeable):
                model.close()
        if self.staging is not None:
            assert self.writer is not None
            self.writer.wait()
            self.paths["mesh_stage2"] = write_ply(stage2.compact(), self.staging / "mesh_stage2.ply",
                                                  self.fingerprint)
        return stage2, n_completion

    def final_surface(self, stage2: Mesh) -> Mesh:
        """Poisson reconstruction and cleanup of the stage-2 mesh (its steps' seconds kept for ``run.json``)."""
        t0 = time.perf_counter()
        try:
            final = finalize_mesh(stage2, self.config.postprocess, self.config.seed, self._steps)
        except ValueError as err:  # e.g. Poisson on a mesh the cleanup emptied
            if isinstance(err, Text2RoomError) or "empty" not in str(err):
                raise
            final = Mesh()
        check_mesh(final, "the final surface (Poisson and cleanup)", self.config, self._depth_medians)
        self.timings["postprocess"] = time.perf_counter() - t0
        return final

    def write_outputs(self, pipe: Text2RoomPipeline, final: Mesh, backend: Backend, *, n_completion: int,
                      watertight: bool) -> dict:
        """The outputs, into the staging folder, then ``run.json`` last and the set published into ``out_dir``;
        returns (and keeps in :attr:`paths`) output name -> path there."""
        assert self.staging is not None and self.out is not None
        t_out = time.perf_counter()
        steps = {"postprocess": self._steps}
        files = write_result_files(self.staging, pipe, final, backend.extra_meshes, prompt=self.prompt,
                                   fingerprint=self.fingerprint, timings=self.timings, steps=steps,
                                   progress=self.progress)
        paths = {"mesh": files["mesh"], **self.paths, **files}
        self.timings["outputs"] = time.perf_counter() - t_out - self.timings.get("glb", 0.0)  # all but the GLB
        self.timings["total"] = time.perf_counter() - self.started
        self.faces["final"] = final.n_faces
        record = run_record(pipe, prompt=self.prompt, fingerprint=self.fingerprint, faces=self.faces,
                            n_completion=n_completion, watertight=watertight, timings=self.timings,
                            info={**backend.info, "steps_s": steps})
        paths["run"] = write_json(record, self.staging / "run.json")
        publish(self.staging, self.out)
        self.paths = {k: self.out / Path(v).relative_to(self.staging) for k, v in paths.items()}
        return self.paths
