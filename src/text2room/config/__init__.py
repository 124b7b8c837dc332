"""One config tree of dataclasses. Defaults are the paper's values, with the section they come from.

A run saves its resolved config as ``config.json``; ``--config FILE`` loads a (partial) JSON of the same
shape over the defaults, and ``--set section.key=value`` sets one value. Variants are ``dataclasses.replace``
edits of :func:`default_config`.

* :mod:`.sections`: the tree, one dataclass per stage (``camera``, ``render``, ``trajectory``, ``masks``,
  ``alignment``, ``fusion``, ``completion``, ``postprocess``, ``output``, ``synthetic``, ``models``);
* :mod:`.fields`: :func:`setting` (a field with its range) and :func:`check_config`;
* :mod:`.tree`: defaults, ``--fast``, overrides and dotted keys;
* :mod:`.layers`: :func:`layered`, a run's config as the CLI, the API and batch build it (defaults < file <
  ``--fast`` < flags < ``--set``).

Each module imports only the ones above it in this list (and :mod:`text2room.errors`).
"""

from __future__ import annotations

from .fields import (  # noqa: F401
    check_config,
    check_value,
    choices_of,
    registered,
    setting,
)
from .layers import absolute_paths, apply_overrides, layered, load_config  # noqa: F401
from .sections import (  # noqa: F401
    DEPTH_OUTPUTS,
    DEVICES,
    SYNTHETIC_PROFILES,
    AlignmentConfig,
    CameraConfig,
    CompletionConfig,
    DepthOutput,
    Device,
    FrameRenderer,
    FusionConfig,
    MaskConfig,
    ModelsConfig,
    OutputConfig,
    PostprocessConfig,
    RenderConfig,
    StructureConfig,
    SyntheticConfig,
    Text2RoomConfig,
    TextureFormat,
    TrajectoryConfig,
)
from .tree import (  # noqa: F401
    default_config,
    fast_config,
    get_key,
    nested,
    parse_assignment,
    read_config_file,
    set_keys,
    to_dict,
    update,
)
