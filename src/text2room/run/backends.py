"""Model backends: what builds a run's two ports (:mod:`text2room.models.ports`) from its config, by name.

``backend = "synthetic"`` (the offline synthetic world), ``"diffusers"`` (the real models of
:mod:`text2room.models`) or one registered with :func:`register_backend`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from ..config import ModelsConfig, Text2RoomConfig
from ..errors import PortContractError, Text2RoomError
from ..models.ports import conditions_on_known_depth
from ..registry import lookup, register

log = logging.getLogger("text2room")


@dataclass
class Backend:
    """The two model ports plus what a backend wants written beside the result (e.g. its ground truth)."""

    inpainter: object
    depth_estimator: object
    extra_meshes: dict = field(default_factory=dict)
    """name -> Mesh, written as ``<name>.ply``."""
    info: dict = field(default_factory=dict)
    """Merged into ``run.json``."""


def synthetic_backend(prompt: str, config: Text2RoomConfig, first_camera_center=None) -> Backend:
    """The synthetic world; ``first_camera_center`` anchors the scene's scale (so a resumed run sees the
    same world as an uninterrupted one)."""
    from ..synthetic import synthetic_world

    room, inpainter, depth = synthetic_world(prompt, config.synthetic, seed=config.seed, anchor=first_camera_center)
    info = {
        "room": {
            "room_type": room.room_type,
            "furniture": list(room.furniture),
            **room.shell_info(),  # floor_y, ceiling_y, footprint, ceiling_planes, columns, planes
        },
        # the first frame's absolute scale error: the mesh is the GT room scaled by it about the first camera
        "first_frame_scale": float(depth.first_frame_scale),
    }
    return Backend(inpainter, depth, {"ground_truth": room.mesh}, info)


def diffusers_backend(prompt: str, config: Text2RoomConfig, first_camera_center=None) -> Backend:
    """The real models, loaded with the options of the ``models`` config section."""
    from ..models import load_backend

    options = dataclasses.asdict(config.models)
    inpainter, depth = load_backend(seed=config.seed, **options)
    return Backend(inpainter, depth, {}, {"models": {k: v for k, v in options.items() if k.endswith("model")}})


BACKENDS: dict[str, Callable[..., Backend]] = {"synthetic": synthetic_backend, "diffusers": diffusers_backend}
"""``backend`` -> the function that builds its :class:`Backend` (see :func:`register_backend`)."""


def register_backend(name: str, factory: Callable[..., Backend]) -> None:
    """Make ``backend = name`` (``generate(backend=name)``, or ``backend`` in a config) build its ports with
    ``factory(prompt, config, first_camera_center) -> Backend``: ``config`` is the run's resolved config (the
    ``models`` section holds the model options), ``first_camera_center`` the (3,) centre of the first camera.
    A name registered again replaces the earlier factory; 'custom' is reserved (your own ports, see
    :func:`generate`)."""
    if name == "custom":
        raise Text2RoomError("the backend name 'custom' is reserved for runs with your own ports")
    register(BACKENDS, name, factory, "backend")


def make_backend(name: str, prompt: str, config: Text2RoomConfig, first_camera_center=None) -> Backend:
    """The :class:`Backend` of the registered backend ``name`` (a one-line error for an unknown name)."""
    return lookup(BACKENDS, name, "backend")(prompt, config, first_camera_center)


def warn_unused_options(config: Text2RoomConfig, backend: str, own_ports: bool) -> None:
    """One warning line for the ``models`` settings a run does not use (they are set, but the backend is
    'synthetic', or both ports are the caller's), e.g. ``--start-image`` with the synthetic backend. (A
    backend you registered may read them: no warning.)"""
    if backend != "synthetic" and not own_ports:
        return
    default = ModelsConfig()
    unused = [f.name for f in dataclasses.fields(ModelsConfig)
              if f.name != "resolution" and getattr(config.models, f.name) != getattr(default, f.name)]
    if unused:
        who = "your own ports" if own_ports else f"the {backend} backend"
        flags = ", ".join("--" + n.replace("_", "-") for n in unused)
        log.warning("warning: %s not used by %s (only by --backend diffusers): ignored", flags, who)


def build_backend(name: str, prompt: str, config: Text2RoomConfig, first_camera_center, *, inpainter=None,
                  depth_estimator=None) -> Backend:
    """The run's :class:`Backend`: the registered backend ``name``'s, with ``inpainter`` / ``depth_estimator``
    (your own ports) in place of its own when given (with both given, no backend is built). Refused
    (PortContractError) if a port lacks its method or its ``conditions_on_known_depth`` is not a bool."""
    own = inpainter is not None and depth_estimator is not None
    be = Backend(None, None) if own else make_backend(name, prompt, config, first_camera_center)
    be.inpainter = inpainter or be.inpainter
    be.depth_estimator = depth_estimator or be.depth_estimator
    for what, port, method in (("inpainter", be.inpainter, "inpaint"),
                               ("depth estimator", be.depth_estimator, "predict")):
        if not callable(getattr(port, method, None)):
            raise PortContractError(f"the {name} backend's {what} has no {method}() method")
    conditions_on_known_depth(be.depth_estimator)  # a flag that is not a bool breaks the contract here
    return be
