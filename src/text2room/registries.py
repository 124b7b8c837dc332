"""The plug-in registries, by name: where the config reads the valid names of ``alignment.method``,
``fusion.method``, ``structure.planes`` and ``backend`` when a value is checked (:func:`text2room.config.registered`),
so that a name registered later is valid too.

The config (floor 1) reaches this module by name, at check time: the one arrow that points up a floor
(docs/architecture.md). Everything imported here points down. Each entry is the registry itself (the same dict
its ``register_*`` function fills), not a copy.
"""

from __future__ import annotations

from .method.depth.alignment import ALIGNMENT_METHODS
from .method.fusion import FUSION_METHODS
from .method.structure import PLANE_SOURCES
from .run.backends import BACKENDS

REGISTRIES: dict[str, dict] = {"alignment method": ALIGNMENT_METHODS, "fusion method": FUSION_METHODS,
                               "plane source": PLANE_SOURCES, "backend": BACKENDS}
"""Registry name -> the registry (name -> what it stands for)."""
