"""text2room: textured, watertight 3D room meshes from a text prompt (Text2Room, ICCV 2023).

>>> import text2room
>>> result = text2room.generate("a bedroom with a bed and a wardrobe", "outputs/bedroom", fast=True)  # doctest: +SKIP
"""

from .api import Backend, GenerationResult, Text2RoomError, generate
from .camera import Intrinsics, View
from .config import Text2RoomConfig, default_config, fast_config, load_config
from .mesh import Mesh
from .models.ports import DepthEstimator, Inpainter
from .run.pipeline import Text2RoomPipeline

__all__ = [
    "generate", "GenerationResult", "Backend", "Text2RoomError", "Text2RoomConfig", "default_config",
    "fast_config", "load_config", "Inpainter", "DepthEstimator", "Intrinsics", "View", "Mesh", "Text2RoomPipeline",
]
__version__ = "0.1.0"
