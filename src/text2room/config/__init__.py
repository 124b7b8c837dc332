"""One config tree of dataclasses. Defaults are the paper's values, with the section they come from.

A run saves its resolved config as ``config.json``; ``--config FILE`` loads a (partial) JSON of the same
shape over the defaults, and ``--set section.key=value`` sets one value. Variants are ``dataclasses.replace``
edits of :func:`default_config`.

* :mod:`.sections`: the tree, one dataclass per stage (``camera``, ``render``, ``trajectory``, ``masks``,
  ``alignment``, ``fusion``, ``completion``, ``postprocess``, ``output``, ``synthetic``, ``models``);
* :mod:`.fields`: :func:`setting` (a field with its range) and :func:`check_config`;
* :mod:`.tree`: defaults, ``--fast``, overrides and dotted keys.
"""

from __future__ import annotations

from .fields import (  # noqa: F401
    registered, setting, check_config, choices_of, check_value,
)
from .sections import (  # noqa: F401
    FrameRenderer, TextureFormat, Device, DepthOutput, DEVICES, DEPTH_OUTPUTS, CameraConfig, RenderConfig, MaskConfig, AlignmentConfig, FusionConfig, TrajectoryConfig, CompletionConfig, PostprocessConfig, OutputConfig, SYNTHETIC_PROFILES, SyntheticConfig, ModelsConfig, Text2RoomConfig,
)
from .tree import (  # noqa: F401
    default_config, fast_config, to_dict, update, set_keys, get_key, nested, parse_assignment, read_config_file, load_config,
)
