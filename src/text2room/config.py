"""One config tree of dataclasses. Defaults are the paper's values, with the section they come from.

A run saves its resolved config as ``config.json``; ``--config FILE`` loads a (partial) JSON of the same
shape over the defaults. Variants are ``dataclasses.replace`` edits of :func:`default_config`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class CameraConfig:
    fov_deg: float = 55.0
    """Horizontal field of view in degrees (reference implementation)."""
    width: int = 512
    """Frame width in pixels (Stable Diffusion 2 inpainting works at 512)."""
    height: int = 512
    """Frame height in pixels."""


@dataclass
class MaskConfig:
    """Inpainting-mask cleaning (supplement, 'Importance of Mask Dilation in Completion')."""

    telea_radius: float = 3.0
    """Radius in pixels of OpenCV's Telea inpainting for the small holes."""
    erode_kernel: int = 3
    """Erosion kernel: holes that vanish under it are 'small' and filled by Telea."""
    dilate_kernel: int = 7
    """Dilation kernel applied to the remaining holes."""
    dilate_iterations: int = 1
    """Dilations in the generation stage (the completion stage uses CompletionConfig.dilate_iterations)."""
    keep_border: int = 1
    """Image border rows/columns (pixels) whose mask values are kept as rendered."""


@dataclass
class AlignmentConfig:
    """Depth alignment (§3.2 and supplement)."""

    method: str = "harmonic"
    """'harmonic' (default: the paper's least-squares scale and shift in disparity plus a smooth correction
    field that carries the residual at the observed pixels into the new region; it beat the paper's on seam
    error and F-score in bench/ablation.py), 'least_squares' (the paper, §3.2) or 'none' (ablation)."""
    smooth_kernel: int = 5
    """Gaussian kernel (pixels) applied to the aligned depth at the mask edges."""
    smooth_band: int = 2
    """Half-width in pixels of the band around the mask edge that is smoothed."""
    min_observed_pixels: int = 100
    """Below this many observed pixels, no fit is made (first frame: depth is used as predicted)."""
    shift_prior: float = 0.003
    """κ of a ridge prior on the disparity shift, relative to the mean disparity (see
    ``alignment.fit_scale_shift``): when the observed pixels span little depth, scale and shift cannot be
    told apart and the fit prefers scale only. 0 is the paper's plain least squares; ``bench/ablation.py``
    compares the two."""


#: ``fusion.method`` values: ours (:mod:`text2room.consensus`) and the paper's first-come mesh fusion
FUSION_METHODS = ("consensus", "mesh")


@dataclass
class FusionConfig:
    """Mesh fusion (§3.3, §4 'Implementation Details')."""

    edge_threshold: float = 0.1
    """δ_edge in metres: faces with any edge longer than this are dropped."""
    surface_normal_threshold: float = 0.1
    """δ_sn: faces with n·v <= δ_sn are dropped (v: unit direction from the face to the camera)."""
    stretch_removal: bool = True
    """Apply the two filters at all (off only for the ablation 'w/o stretch removal')."""
    method: str = "consensus"
    """'consensus' (default): new content is fused as in the paper, and every later frame that sees a vertex
    again moves it towards its own prediction, in a running mean weighted by how reliable that prediction is
    (``text2room.consensus``); 'mesh': the paper's fusion, where the first frame that sees a surface fixes it."""
    max_weight: float = 50.0
    """Consensus: a vertex's accumulated weight is capped here (in units of one head-on observation at 1 m
    far from depth edges), so late frames still move it a little."""
    edge_radius: float = 0.02
    """Consensus: a prediction's weight falls linearly to 0 towards its depth edges over this fraction of the
    image width (depth bleeds across them)."""


@dataclass
class TrajectoryConfig:
    """Generation stage (§3.4 'Generation Stage')."""

    trajectory: str = "auto"
    """A preset name (see `text2room presets`), a path to a trajectory JSON, or 'auto' (pick a preset from
    the words of the prompt)."""
    n_images: int | None = None
    """Override the frames per trajectory (the presets use 10)."""
    max_trajectories: int | None = None
    """Use only the first N trajectories (None: all)."""
    adaptive_distance: bool = True
    """Move each pose that is too close to the geometry back along its look-at direction, T <- T - step·L,
    while the mean rendered depth grows (§3.4); trajectories with `adaptive` args step those args instead."""
    adaptive_step: float = 0.3
    """Step in metres of the move-back (the paper: 0.3)."""
    adaptive_min_depth: float = 1.0
    """A pose whose mean rendered depth (metres) is below this is too close to the geometry and moves back;
    if it is still too close after the last step, it is discarded."""
    adaptive_max_steps: int = 10
    """At most this many steps (the paper: 10)."""


@dataclass
class CompletionConfig:
    """Completion stage (§3.4 'Completion Stage')."""

    enabled: bool = True
    voxel_size: float = 1.0
    """Edge length in metres of the cells the scene's bounding box is divided into."""
    samples_per_cell: int = 12
    """Random poses sampled in each cell."""
    min_distance: float = 0.4
    """Candidates closer than this (metres) to the mesh are discarded."""
    min_unobserved_pixels: int = 200
    """A chosen pose must see at least this many unobserved pixels (at full resolution)."""
    max_unobserved_ratio: float = 0.5
    """... and at most this fraction of its image unobserved (else it looks out of the scene)."""
    score_resolution: int = 128
    """Candidates are scored by rendering at this width (faster than full resolution)."""
    dilate_iterations: int = 5
    """7x7 dilations of the completion masks (supplement)."""
    removal_depth_tolerance: float = 0.05
    """Faces in the dilated region within this relative depth of the render are removed and replaced."""
    max_poses: int = 60
    """At most this many completion poses."""
    rounds: int = 1
    """Repeat selection + inpainting this many times."""


@dataclass
class PostprocessConfig:
    """Final mesh (§3.4 end): cleaning, Poisson, decimation."""

    min_component_faces: int = 50
    """Connected components with fewer faces are removed before Poisson."""
    poisson: bool = True
    poisson_depth: int = 9
    """Octree depth of Poisson surface reconstruction (9: about 1 cm cells in a 5 m room, ~2M faces; 10
    quadruples the faces and the time)."""
    poisson_density_quantile: float = 0.0
    """Vertices below this density quantile are trimmed (0 keeps the result watertight)."""
    max_points: int = 2_000_000
    """Poisson input points are subsampled to at most this many."""
    decimate_faces: int | None = None
    """Quadric decimation of the final mesh to this many faces (None: off)."""


@dataclass
class OutputConfig:
    save_frames: bool = True
    """Write per-frame rgb / mask / depth images under frames/."""
    transforms_views: int = 30
    """Renders of the final mesh written with transforms.json (nerfstudio)."""


SYNTHETIC_PROFILES: dict[str, dict[str, float]] = {
    # session-1 liar: AbsRel about 1.1 % after the best per-frame affine fit in disparity
    "mild": dict(first_frame_scale_error=0.1, scale_range=0.5, shift_range=0.05, warp_amplitude=0.015,
                 warp_multiscale=0.0, object_offset=0.0, smear_pixels=2.0, smear_fraction=0.0, noise=0.003,
                 same_surface_tolerance=0.0),
    # the size of published monocular depth error: AbsRel 4.5 % after the best per-frame affine fit (Depth
    # Anything on NYUv2: 4.3 % relative, 5.6 % metric indoor; Marigold ~5.5 %); see README 'The synthetic
    # depth model'. Calibrated once by bench/calibrate_depth.py (one multiplier), then frozen.
    "realistic": dict(first_frame_scale_error=0.1, scale_range=0.5, shift_range=0.05, warp_amplitude=0.0,
                      warp_multiscale=0.0739, object_offset=0.1108, smear_pixels=0.0, smear_fraction=0.015,
                      noise=0.0074, same_surface_tolerance=0.2),
}
"""Error sizes of the synthetic depth model per ``synthetic.profile``: every field of
:class:`SyntheticConfig` that is left ``None`` takes its profile's value."""


@dataclass
class SyntheticConfig:
    """The synthetic world backend (no weights). Fields left ``None`` take the value of ``profile``
    (:data:`SYNTHETIC_PROFILES`); :meth:`resolved` fills them in."""

    profile: str = "realistic"
    """'realistic' (default: AbsRel 4.5 % after the best per-frame affine fit, the size of published monocular
    depth error) or 'mild' (AbsRel about 1.1 %, the synthetic model before it was calibrated)."""
    severity: float = 1.0
    """Multiplies every depth corruption (0 = perfect depth)."""
    first_frame_scale_error: float | None = None
    """The first frame's absolute scale is off by this fraction (like a metric depth model)."""
    scale_range: float | None = None
    """Per-frame disparity scale is drawn log-uniformly from [1/(1+r), 1+r]."""
    shift_range: float | None = None
    """Per-frame disparity shift (1/m) is drawn from [-r, r]."""
    warp_amplitude: float | None = None
    """Relative peak amplitude of a smooth warp made of a few cosines (the mild profile's)."""
    warp_multiscale: float | None = None
    """Standard deviation of a smooth log-depth distortion summed over several scales (the realistic
    profile's): octaves of 2, 3, 5 and 9 grid nodes across the image, amplitudes falling as 1/f."""
    object_offset: float | None = None
    """Standard deviation of a per-object relative depth error, drawn anew each frame: a piece of furniture
    (or a fixture) is predicted nearer or farther than the room shell around it by this fraction."""
    smear_pixels: float | None = None
    """Blur radius (pixels) of depth across discontinuities."""
    smear_fraction: float | None = None
    """Blur radius across discontinuities as a fraction of the image width (added to ``smear_pixels``)."""
    noise: float | None = None
    """Relative per-pixel Gaussian noise."""
    same_surface_tolerance: float | None = None
    """What the model predicts where the image shows existing geometry (known depth): the depth of the
    content the picture shows. A render of the mesh from a camera near the one that painted it looks like the
    true room (for a pure rotation it is the same picture, whatever depth the mesh has), so the model predicts
    the true surface where the known depth is within this relative tolerance of it (the same surface), and the
    mesh's surface elsewhere (the mesh shows something the truth does not have there). 0: always the mesh's
    surface (the mild profile: a model that could see the mesh's depth errors in the picture)."""

    def resolved(self) -> "SyntheticConfig":
        """This config with every ``None`` field set from its profile."""
        if self.profile not in SYNTHETIC_PROFILES:
            raise ValueError(f"config: synthetic.profile = {self.profile!r}, must be one of "
                             f"{', '.join(sorted(SYNTHETIC_PROFILES))}")
        base = SYNTHETIC_PROFILES[self.profile]
        return dataclasses.replace(self, **{k: float(v) for k, v in base.items() if getattr(self, k) is None})


@dataclass
class Text2RoomConfig:
    seed: int = 0
    backend: str = "synthetic"
    camera: CameraConfig = field(default_factory=CameraConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    masks: MaskConfig = field(default_factory=MaskConfig)
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    completion: CompletionConfig = field(default_factory=CompletionConfig)
    postprocess: PostprocessConfig = field(default_factory=PostprocessConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
    negative_prompt: str = "blurry, bad art, blurred, text, watermark, plant, nature"
    """Default negative prompt for trajectory entries that give none (reference implementation)."""


def check_config(cfg: Text2RoomConfig) -> None:
    """Raise ValueError, naming the dotted key, for a choice setting that is not one of its values (before
    any work starts, so a bad run leaves nothing behind)."""
    if cfg.fusion.method not in FUSION_METHODS:
        raise ValueError(f"config: fusion.method = {cfg.fusion.method!r}, must be one of {', '.join(FUSION_METHODS)}")
    cfg.synthetic.resolved()  # synthetic.profile


def default_config() -> Text2RoomConfig:
    return Text2RoomConfig()


def fast_config(cfg: Text2RoomConfig | None = None) -> Text2RoomConfig:
    """`--fast`: fewer and smaller frames, for a quick try."""
    cfg = cfg or default_config()
    return dataclasses.replace(
        cfg,
        camera=dataclasses.replace(cfg.camera, width=128, height=128),
        trajectory=dataclasses.replace(cfg.trajectory, n_images=cfg.trajectory.n_images or 4),
        completion=dataclasses.replace(cfg.completion, samples_per_cell=6, max_poses=20, score_resolution=64,
                                       min_unobserved_pixels=20),
        postprocess=dataclasses.replace(cfg.postprocess, poisson_depth=8),
        output=dataclasses.replace(cfg.output, transforms_views=8),
    )


def to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def update(cfg, overrides: dict[str, Any], _path: str = ""):
    """Return ``cfg`` with a (nested, partial) dict of overrides applied; unknown keys raise ValueError."""
    if not isinstance(overrides, dict):
        raise ValueError(f"config{_path or ''}: expected an object, got {type(overrides).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    changes = {}
    for key, value in overrides.items():
        where = f"{_path}.{key}" if _path else key
        if key not in fields:
            raise ValueError(f"config: unknown setting '{where}' (known: {', '.join(sorted(fields))})")
        current = getattr(cfg, key)
        if dataclasses.is_dataclass(current):
            changes[key] = update(current, value, where)
        else:
            declared = str(fields[key].type)
            if current is None and value is not None and declared.split(" ")[0] in ("float", "int"):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ValueError(f"config: '{where}' must be {declared}, got {value!r}")
                value = float(value) if declared.startswith("float") else value
            if current is not None and value is not None and not isinstance(value, type(current)):
                if isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                else:
                    raise ValueError(f"config: '{where}' must be {type(current).__name__}, got {value!r}")
            changes[key] = value
    return dataclasses.replace(cfg, **changes)


def load_config(path: str | Path, base: Text2RoomConfig | None = None) -> Text2RoomConfig:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"config file not found: {path}") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"config file {path} is not valid JSON: {err.msg} at line {err.lineno}") from None
    return update(base or default_config(), data)
