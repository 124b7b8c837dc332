"""The synthetic-world model ports: an oracle inpainter and a deliberately wrong monocular depth model.

Both render the ground-truth :class:`~text2room.synthetic.room.SyntheticRoom` at the requested view, so the
whole pipeline runs offline without model weights, and its output can be compared with the ground truth.

* :class:`OracleInpainter` fills the masked pixels with the GT render (unmasked pixels come back unchanged).
* :class:`SyntheticDepth` returns the GT z-depth corrupted the way monocular depth is wrong: an absolute
  scale error on the first frame, a per-frame affine change in disparity, smooth distortion (a few cosines
  in the mild profile, several scales in the realistic one), objects misplaced against the room shell,
  smearing across depth discontinuities and per-pixel noise (see :class:`text2room.config.SyntheticConfig`;
  the realistic profile, the default, is calibrated to published error by ``bench/calibrate_depth.py``).

The first frame's scale error ``s`` fixes the scale of the whole scene, as it does with a real model: the
mesh becomes the GT room scaled by ``s`` about the first camera centre ``c0``. The synthetic world then *is*
that scaled room (a :class:`WorldFrame` that the world, :func:`synthetic_world`, makes and hands to both
ports; neither port changes what the other reads): a pipeline camera at ``c`` sees the GT room from
``c0 + (c - c0) / s`` — the picture the scaled room gives at ``c`` — so what the oracle paints continues what
the frame already shows, as a real inpainter's content does. (Painting the unscaled room from the metric
trajectory poses into a mesh of another scale adds a parallax error that no real inpainter makes.)
Evaluation undoes ``s`` with the best single scale about ``c0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np

from ..camera import View
from ..config import SyntheticConfig
from ..method.depth.alignment import harmonic_correction
from ..method.fusion.consensus import depth_edges
from ..method.render import MeshRenderer, RasterRenderer, Render
from .room import SyntheticRoom, build_room

#: depth (metres) given to pixels whose ray misses the GT room when no pixel hits it
MISS_DEPTH = 10.0
#: disparity' is clipped to at least this (1/m), i.e. depth at most 50 m
SYNTHETIC_MIN_DISPARITY = 0.02


@dataclass
class WorldFrame:
    """Where the GT room sits in the pipeline's world: scaled by ``scale`` about ``anchor`` (world coords).

    ``anchor`` is the first camera centre, set once by :meth:`anchor_at`: by the world when it knows the first
    camera in advance (every :func:`text2room.generate` run, resumed or not), else at the first frame (see
    :class:`SyntheticDepth`). ``None`` until then: the identity, which is exact for the first frame's own view."""

    scale: float = 1.0
    anchor: np.ndarray | None = None

    def anchor_at(self, center) -> None:
        """Put the anchor at ``center``, the first camera centre, unless it is already set (the first stays)."""
        if self.anchor is None:
            self.anchor = np.asarray(center, np.float64)

    def gt_view(self, view: View) -> View:
        """The GT camera that sees, in the GT room, what ``view`` sees in the pipeline's world (same
        rotation and intrinsics; centre ``anchor + (c - anchor) / scale``). GT depths are then in GT metres:
        multiply by ``scale`` for the pipeline's units."""
        if self.anchor is None or self.scale == 1.0:
            return view
        E = np.array(view.world_to_camera, np.float64)
        center = self.anchor + (view.center - self.anchor) / self.scale
        E[:3, 3] = -E[:3, :3] @ center
        return View(view.intrinsics, E)


class GroundTruthRenderer:
    """One renderer of a room's GT mesh, with the last render cached (inpainting and depth prediction usually
    ask for the same view one after the other). By default the rasteriser (:class:`RasterRenderer`: the ray
    caster's picture up to float rounding and ties, in under half its time for a 512² view of a room);
    ``renderer``: any other with the same ``render(view)``, e.g. a :class:`MeshRenderer` of ``room.mesh``."""

    def __init__(self, room: SyntheticRoom, renderer: MeshRenderer | RasterRenderer | None = None):
        self.room = room
        self._renderer = renderer
        self._key = None
        self._last: Render | None = None

    @property
    def renderer(self) -> MeshRenderer | RasterRenderer:
        if self._renderer is None:
            self._renderer = RasterRenderer(self.room.mesh)
        return self._renderer

    def render(self, view: View, height: int | None = None, width: int | None = None) -> Render:
        """Render ``view`` (at ``height`` x ``width`` pixels when given: the intrinsics are rescaled)."""
        if height is not None and width is not None and (height, width) != (view.height, view.width):
            view = View(view.intrinsics.scaled(width, height), view.world_to_camera)
        k = view.intrinsics
        key = (view.world_to_camera.tobytes(), k.fx, k.fy, k.cx, k.cy, k.width, k.height)
        if key != self._key:
            self._last = self.renderer.render(view)
            self._key = key
        assert self._last is not None  # (the first call renders: its key is not None)
        return self._last


def _as_gt(room_or_gt, renderer) -> GroundTruthRenderer:
    if isinstance(room_or_gt, GroundTruthRenderer):
        return room_or_gt
    if isinstance(renderer, GroundTruthRenderer):
        return renderer
    return GroundTruthRenderer(room_or_gt, renderer)


def filled_depth(render: Render) -> np.ndarray:
    """GT z-depth with ray misses set to the maximum valid depth (or :data:`MISS_DEPTH`), float64 > 0."""
    depth = render.depth.astype(np.float64)
    valid = ~render.mask & (depth > 0) & np.isfinite(depth)
    if valid.all():
        return depth
    fill = float(depth[valid].max()) if valid.any() else MISS_DEPTH
    return np.where(valid, depth, fill)


class OracleInpainter:
    """Inpainter port: masked pixels become the ground-truth render of ``view``; the rest is kept exactly.

    ``frame``: the run's :class:`WorldFrame` (the one the depth estimator is given too, as
    :func:`synthetic_world` does); it is only read. By default the GT room as it is."""

    def __init__(self, room: SyntheticRoom, renderer: MeshRenderer | RasterRenderer | GroundTruthRenderer | None = None,
                 frame: WorldFrame | None = None):
        self.gt = _as_gt(room, renderer)
        self.room = self.gt.room
        self.frame = frame or WorldFrame()
        self.calls = 0

    def inpaint(self, image: np.ndarray, mask: np.ndarray, prompt: str, negative_prompt: str, view: View) -> np.ndarray:
        image = np.asarray(image)
        mask = np.asarray(mask, bool)
        if image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"image must be (H, W, 3), got {image.shape}")
        if mask.shape != image.shape[:2]:
            raise ValueError(f"mask shape {mask.shape} does not match the image {image.shape[:2]}")
        self.calls += 1
        out = image.astype(np.float32, copy=True)
        if mask.any():
            gt = self.gt.render(self.frame.gt_view(view), *image.shape[:2])
            out[mask] = gt.rgb[mask]
        return out


class SyntheticDepth:
    """Depth-estimator port: the GT z-depth of ``view``, corrupted like a monocular depth model.

    Deterministic for (``seed``, call index). The depth it corrupts is that of the image it is given: the
    ground truth where the image was generated (``known_depth == 0``); where the image shows the existing
    mesh, the true surface when the known depth is within ``same_surface_tolerance`` of it (the picture of the
    mesh looks like the true room) and the mesh's surface otherwise (``known_depth`` divided by the first
    frame's scale, i.e. in the model's own units; the mild profile always takes the mesh's). The first frame
    (no known depth anywhere) gets an absolute scale error; later frames a random affine change in disparity.
    Every frame also gets the smooth warp, the smearing across depth edges and the noise. With
    ``severity == 0`` the output is the exact GT depth.

    ``frame``: the run's :class:`WorldFrame`, whose scale must be :func:`first_frame_scale` (the world,
    :func:`synthetic_world`, makes it); by default one of its own, anchored at ``anchor`` if given. An
    unanchored frame is anchored at the first frame's camera, the frame whose depth fixes the scene's scale.
    """

    def __init__(self, room: SyntheticRoom, config: SyntheticConfig | None = None, seed: int = 0,
                 renderer: MeshRenderer | RasterRenderer | GroundTruthRenderer | None = None, anchor=None,
                 frame: WorldFrame | None = None):
        self.gt = _as_gt(room, renderer)
        self.room = self.gt.room
        self.config = (config or SyntheticConfig()).resolved()
        self.seed = int(seed)
        self.calls = 0
        self.last_params: dict = {}
        self.first_frame_scale = first_frame_scale(self.config, self.seed)
        # the scene takes the first frame's scale (module docstring)
        self.frame = frame if frame is not None else WorldFrame(self.first_frame_scale)
        if anchor is not None:
            self.frame.anchor_at(anchor)

    @property
    def name(self) -> str:
        """``synthetic/<profile>`` (``run.json``)."""
        return f"synthetic/{self.config.profile}"

    def reset(self, frame: int = 0) -> None:
        """Draw the next frame's corruption as frame ``frame`` (the pipeline calls this before each frame,
        so a resumed run repeats an uninterrupted one)."""
        self.calls = int(frame)

    def predict(self, image: np.ndarray, view: View, known_depth: np.ndarray) -> np.ndarray:
        image = np.asarray(image)
        H, W = image.shape[:2]
        call = self.calls
        self.calls += 1
        rng = np.random.default_rng([self.seed & 0xFFFFFFFF, call])
        first = known_depth is None or not np.any(np.asarray(known_depth) > 0)
        if first:
            self.frame.anchor_at(view.center)
        gt_render = self.gt.render(self.frame.gt_view(view), H, W)
        depth = filled_depth(gt_render)  # GT metres
        if not first:
            # a monocular model predicts the depth of the image it is given: where the image shows the
            # existing mesh (known depth), that is the mesh's surface — in the model's own units, which the
            # first frame fixed — not whatever the ground truth holds there (e.g. an object the mesh lacks)
            known = np.asarray(known_depth, np.float64) / self.first_frame_scale
            shows_mesh = known > 0
            tol = _resolved(self.config.same_surface_tolerance)
            if tol > 0:  # ... unless the picture shows the true surface there (see SyntheticConfig)
                shows_mesh &= np.abs(known - depth) > tol * depth
            depth = np.where(shows_mesh, known, depth)
        cfg, sev = self.config, float(self.config.severity)
        params = {"call": call, "first": first}

        # the realistic profile's components draw from a stream of their own (the mild profile's is unchanged)
        rng_r = np.random.default_rng([self.seed & 0xFFFFFFFF, call, 1])
        depth = self._shape_errors(depth, gt_render, rng, rng_r)
        if first:
            if self.first_frame_scale != 1.0:
                depth = depth * self.first_frame_scale
            params["scale"] = self.first_frame_scale
        else:
            r = math.log1p(_resolved(cfg.scale_range)) * sev
            s = math.exp(rng.uniform(-r, r)) if r > 0 else 1.0
            t = rng.uniform(-1.0, 1.0) * _resolved(cfg.shift_range) * sev
            if s != 1.0 or t != 0.0:
                disparity = np.maximum(s / depth + t, SYNTHETIC_MIN_DISPARITY)
                depth = 1.0 / disparity
            params.update(disparity_scale=s, disparity_shift=t)
        depth = self._noise(depth, rng)
        self.last_params = params
        return _finite_depth(depth)

    def _shape_errors(self, depth: np.ndarray, gt_render: Render, rng: np.random.Generator,
                      rng_r: np.random.Generator) -> np.ndarray:
        """``depth`` (H, W) with the profile's errors of shape: objects misplaced against the shell, smearing
        across depth edges and the smooth warps (``rng``: the mild profile's stream, ``rng_r``: the realistic
        profile's)."""
        H, W = depth.shape
        cfg, sev = self.config, float(self.config.severity)
        obj = _resolved(cfg.object_offset) * sev
        if obj > 0 and self.room.face_object is not None:  # each object nearer / farther than the shell
            ids = np.where(gt_render.face_ids >= 0, self.room.face_object[np.maximum(gt_render.face_ids, 0)], 0)
            offset = np.exp(obj * rng_r.standard_normal(int(self.room.face_object.max()) + 1))
            offset[0] = 1.0
            depth = depth * offset[ids]
        sigma = (_resolved(cfg.smear_pixels) + _resolved(cfg.smear_fraction) * W) * sev
        if sigma > 0:
            depth = smear_depth_edges(depth, sigma)
        amp = _resolved(cfg.warp_amplitude) * sev
        if amp > 0:
            depth = depth * (1.0 + amp * low_frequency_field(H, W, rng))
        ms = _resolved(cfg.warp_multiscale) * sev
        if ms > 0:
            depth = depth * np.exp(ms * multiscale_field(H, W, rng_r))
        return depth

    def _noise(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``depth`` with the profile's relative per-pixel noise."""
        std = _resolved(self.config.noise) * float(self.config.severity)
        if std > 0:
            depth = depth * np.clip(1.0 + std * rng.standard_normal(depth.shape), 0.5, 1.5)
        return depth


COMPLETION_MODEL: dict[str, float] = {"error_multiplier": 0.972, "reach": 0.1, "known_error": 0.005}
"""The ``completion`` profile's depth-completion model (:class:`SyntheticCompletionDepth`), frozen:

* ``reach``: its error grows as ``1 - exp(-e / (reach · W))`` with the distance ``e`` (pixels) from the known
  region, ``W`` the image width (set before calibration);
* ``known_error``: the standard deviation of the smooth log-depth error with which it reproduces the known
  depth (set before calibration);
* ``error_multiplier``: the one number calibrated (``bench/calibrate_completion.py``: 0.972), on the realistic
  profile's errors of shape, so that its masked-region MAE is 0.63 times the realistic profile's after the
  least-squares scale and shift to the known region (Invisible Stitch on ScanNet: 0.0816 m against 0.1293 m);
  measured 0.1023 m against 0.1625 m over 8 room types x 2 seeds x 8 trajectory steps at 128 px."""


class SyntheticCompletionDepth(SyntheticDepth):
    """Depth-estimator port of ``synthetic.profile = 'completion'``: a model of a depth-*completion* network
    (the paper's ``d̂ = F_d(I, d)``, IronDepth for inpainting; Invisible Stitch, Prompt Depth Anything) that
    conditions on the known depth (``conditions_on_known_depth``).

    With known depth (pipeline units, metres; 0 = unknown), on the frame's ``reset`` index ``k``:

    * on known pixels it returns the known depth times ``exp(ε)``, ``ε`` a smooth field of standard
      deviation ``known_error``;
    * on unknown pixels the true depth ``t`` times ``exp((1 - w) h + m w E)``: ``h`` the known depth's own
      log-error against the truth, clipped to ``same_surface_tolerance`` and carried harmonically from the
      region's border inwards (the prediction is anchored where it meets the known depth, errors included),
      ``E`` the realistic profile's errors of shape (objects, smearing, the multiscale warp, noise; no
      per-frame scale and shift: the known depth fixes those), ``m`` the calibrated ``error_multiplier``, and
      ``w = 1 - exp(-e / (reach · W))`` growing with the distance ``e`` from the known region.

    With no known depth (the first frame, or the pipeline's unconditioned pass for consensus votes) it is the
    realistic monocular model; for that pass it predicts frame ``k`` exactly as the realistic profile would,
    from what the picture shows (the known depth of its last conditioned call at the same view). The
    conditioned prediction draws from streams of its own.
    """

    conditions_on_known_depth = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._shown: tuple[bytes, np.ndarray] | None = None

    @property
    def multiplier(self) -> float:
        return float(COMPLETION_MODEL["error_multiplier"])

    def reset(self, frame: int = 0) -> None:
        super().reset(frame)
        self._shown = None

    def predict(self, image: np.ndarray, view: View, known_depth: np.ndarray) -> np.ndarray:
        known = None if known_depth is None else np.asarray(known_depth)
        key = np.asarray(view.world_to_camera, np.float64).tobytes()
        if known is None or not np.any(known > 0):  # monocular: the first frame, or the votes' pass
            if self._shown is not None and self._shown[0] == key:
                return super().predict(image, view, self._shown[1])
            return super().predict(image, view, known_depth)
        self._shown = (key, known)
        return self._complete(np.asarray(image), view, known.astype(np.float64))

    def _complete(self, image: np.ndarray, view: View, known: np.ndarray) -> np.ndarray:
        H, W = image.shape[:2]
        call = self.calls  # the frame's index (``reset``); the monocular pass of the same frame uses it too
        seed = self.seed & 0xFFFFFFFF
        rng, rng_r = np.random.default_rng([seed, call, 2]), np.random.default_rng([seed, call, 3])
        gt_render = self.gt.render(self.frame.gt_view(view), H, W)
        truth = filled_depth(gt_render) * (self.frame.scale if self.frame.anchor is not None else 1.0)
        error = np.log(np.maximum(self._noise(self._shape_errors(truth, gt_render, rng, rng_r), rng), 1e-6) / truth)
        is_known = known > 0
        unknown = ~is_known
        tol = math.log1p(max(_resolved(self.config.same_surface_tolerance), 1e-6))
        h = np.clip(np.log(np.where(is_known, known, truth) / truth), -tol, tol)
        ring = (cv2.dilate(unknown.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0) & is_known
        anchored = harmonic_correction(h, ring, unknown)
        distance = cv2.distanceTransform(unknown.astype(np.uint8), cv2.DIST_L2, 3).astype(np.float64)
        reach = float(COMPLETION_MODEL["reach"]) * W
        w = 1.0 - np.exp(-distance / max(reach, 1e-6))
        sev = float(self.config.severity)
        new = truth * np.exp((1.0 - w) * anchored + self.multiplier * w * error)  # (error: severity in it)
        eps = float(COMPLETION_MODEL["known_error"]) * sev * multiscale_field(
            H, W, np.random.default_rng([seed, call, 4]))
        out = np.where(is_known, known * np.exp(eps), new)
        self.last_params = {"call": call, "first": False, "conditioned": True}
        return _finite_depth(out)


def _finite_depth(depth: np.ndarray) -> np.ndarray:
    """float32 depth, finite and >= 1 mm (NaN: :data:`MISS_DEPTH`)."""
    depth = np.nan_to_num(depth, nan=MISS_DEPTH, posinf=1.0 / SYNTHETIC_MIN_DISPARITY, neginf=1e-3)
    return np.maximum(depth, 1e-3).astype(np.float32)


def _resolved(value: float | None) -> float:
    """``float(value)`` of a profile field of a resolved :class:`SyntheticConfig` (:meth:`~SyntheticConfig.resolved`
    leaves none of them None; an unresolved one fails here as ``float(None)`` does)."""
    return float(cast(float, value))


def first_frame_scale(config: SyntheticConfig, seed: int) -> float:
    """The scale error of the first frame's depth (``config``: resolved), which the whole scene takes."""
    sign = 1.0 if np.random.default_rng([int(seed) & 0xFFFFFFFF, 7919]).random() < 0.5 else -1.0
    return 1.0 + sign * _resolved(config.first_frame_scale_error) * float(config.severity)


def low_frequency_field(H: int, W: int, rng: np.random.Generator, n_waves: int = 4) -> np.ndarray:
    """(H, W) smooth random field with max |value| = 1: a sum of a few cosines of 0.25-1.2 cycles per image."""
    y, x = np.mgrid[0:H, 0:W]
    x = (x + 0.5) / W
    y = (y + 0.5) / H
    field = np.zeros((H, W))
    for _ in range(n_waves):
        theta = rng.uniform(0, 2 * np.pi)
        freq = rng.uniform(0.25, 1.2)
        phase = rng.uniform(0, 2 * np.pi)
        field += rng.standard_normal() * np.cos(2 * np.pi * freq * (np.cos(theta) * x + np.sin(theta) * y) + phase)
    peak = float(np.abs(field).max())
    return field / peak if peak > 1e-12 else field


#: grid nodes across the image of each octave of :func:`multiscale_field`, and the octaves' amplitudes (1/f)
MULTISCALE_NODES = (2, 3, 5, 9)
MULTISCALE_WEIGHTS = (1.0, 0.5, 0.25, 0.125)


def multiscale_field(H: int, W: int, rng: np.random.Generator) -> np.ndarray:
    """(H, W) smooth random field with unit standard deviation over random draws: the sum of octaves of
    Gaussian values on 2x2, 3x3, 5x5 and 9x9 grids across the image, each upsampled bicubically, with
    amplitudes falling as 1/f (:data:`MULTISCALE_WEIGHTS`). Not normalised per image, so its size varies
    from frame to frame like a real model's distortion."""
    field = np.zeros((H, W))
    for n, w in zip(MULTISCALE_NODES, MULTISCALE_WEIGHTS, strict=True):
        grid = rng.standard_normal((n, n))
        field += w * cv2.resize(grid, (W, H), interpolation=cv2.INTER_CUBIC)
    return field / math.sqrt(sum(w * w for w in MULTISCALE_WEIGHTS))


def smear_depth_edges(depth: np.ndarray, sigma: float) -> np.ndarray:
    """Replace depth near discontinuities by a Gaussian blur of sigma ``sigma`` pixels (monocular bleeding)."""
    edges = depth_edges(depth)
    if not edges.any():
        return depth
    radius = max(1, int(math.ceil(2 * sigma)))
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    band = cv2.dilate(edges.astype(np.uint8), kernel) > 0
    blurred = cv2.GaussianBlur(depth.astype(np.float64), (0, 0), sigmaX=sigma, sigmaY=sigma,
                               borderType=cv2.BORDER_REFLECT)
    return np.where(band, blurred, depth)


def synthetic_world(prompt: str, config: SyntheticConfig | None = None, seed: int = 0, anchor=None):
    """(room, inpainter, depth estimator) for ``prompt``, sharing one GT renderer and one :class:`WorldFrame`.

    ``anchor``: the run's first camera centre, when known in advance (a resumed run passes it; otherwise the
    depth estimator takes it from its first frame)."""
    room = build_room(prompt, seed)
    gt = GroundTruthRenderer(room)
    resolved = (config or SyntheticConfig()).resolved()
    frame = WorldFrame(first_frame_scale(resolved, seed))
    if anchor is not None:
        frame.anchor_at(anchor)
    model = SyntheticCompletionDepth if resolved.profile == "completion" else SyntheticDepth
    return room, OracleInpainter(room, gt, frame=frame), model(room, config, seed, gt, frame=frame)
