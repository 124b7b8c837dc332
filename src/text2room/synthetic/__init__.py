"""The synthetic world: procedural ground-truth rooms and model ports that need no weights.

>>> from text2room.synthetic import build_room, OracleInpainter, SyntheticDepth  # doctest: +SKIP
>>> room = build_room("a bedroom with a bed and a wardrobe", seed=0)
>>> inpainter, depth = OracleInpainter(room), SyntheticDepth(room, SyntheticConfig(), seed=0)
"""

from .backend import (
    GroundTruthRenderer,
    OracleInpainter,
    SyntheticDepth,
    WorldFrame,
    depth_edges,
    filled_depth,
    low_frequency_field,
    smear_depth_edges,
    synthetic_world,
)
from .layout import CLEAR_RADIUS, WALL_CLEARANCE
from .prompt import FURNITURE_KINDS, ROOM_TYPES, detect_room_type, furniture_in_prompt
from .room import SyntheticRoom, build_room

__all__ = [
    "build_room", "SyntheticRoom", "detect_room_type", "furniture_in_prompt", "FURNITURE_KINDS", "ROOM_TYPES",
    "WALL_CLEARANCE", "CLEAR_RADIUS", "OracleInpainter", "SyntheticDepth", "GroundTruthRenderer",
    "WorldFrame", "synthetic_world", "filled_depth", "low_frequency_field", "depth_edges", "smear_depth_edges",
]
