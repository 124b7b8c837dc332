"""The packaged trajectory presets (``src/text2room/presets/*.json``) and the choice of one for a prompt.

``original/<room>`` (``src/text2room/presets/original/*.json``): the original Text2Room code's 11 example
rooms, vendored unchanged with its MIT licence (``presets/original/LICENSE``), read in its dialect
(:mod:`.original`)."""

from __future__ import annotations

import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

from .schema import TrajectoryEntry, TrajectoryError, load_trajectory

#: (preset, regex of the room words that choose it), first match wins: matched on the raw lower-case prompt,
#: unlike :data:`text2room.synthetic.prompt._ROOM_WORDS` (word tokens -> room type, earliest mention wins)
_PRESET_PATTERNS = [
    ("kitchen_living_room", r"kitchens?"),
    ("bathroom", r"bath ?rooms?|restrooms?|washrooms?|showers?|toilets?"),
    ("bedroom", r"bed ?rooms?|dormitory|dorm room"),
    ("library", r"librar(?:y|ies)|reading rooms?|bookstores?"),
    ("office", r"offices?|workspaces?|studys?|studio"),
    ("living_room", r"living ?rooms?|lounges?|sitting rooms?"),
]


#: subfolders of ``presets`` whose files are presets named ``<folder>/<file stem>``
_PRESET_FOLDERS = ("original",)


def list_presets() -> list[str]:
    """Names of the packaged trajectory presets: ours, then the original's (``original/<room>``)."""
    folder = resources.files("text2room") / "presets"
    names = sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))
    for sub in _PRESET_FOLDERS:
        names += sorted(f"{sub}/{p.name[:-5]}" for p in (folder / sub).iterdir() if p.name.endswith(".json"))
    return names


def load_preset(name: str) -> list[TrajectoryEntry]:
    """The entries of the packaged preset ``name`` (see :func:`list_presets`)."""
    presets = list_presets()
    if name not in presets:
        raise TrajectoryError(f"unknown trajectory preset '{name}' (presets: {', '.join(presets)})")
    resource = resources.files("text2room") / "presets"
    for part in name.split("/")[:-1]:
        resource = resource / part
    text = (resource / f"{name.split('/')[-1]}.json").read_text()
    try:
        data = json.loads(text)
    except json.JSONDecodeError as e:
        raise TrajectoryError(f"preset {name}: invalid JSON: {e.msg} at line {e.lineno}, column {e.colno}") from None
    return load_trajectory_data(data, f"preset {name}")


def load_trajectory_data(data: Any, source: str) -> list[TrajectoryEntry]:
    """:func:`load_trajectory` of loaded JSON data, naming ``source`` in error messages."""
    try:
        return load_trajectory(data)
    except TrajectoryError as e:
        raise TrajectoryError(f"{source}: {e}") from None


def preset_for_prompt(prompt: str) -> str:
    """The preset whose room type the prompt names (kitchen -> kitchen_living_room; default living_room)."""
    text = prompt.lower()
    for name, pattern in _PRESET_PATTERNS:
        if re.search(rf"\b(?:{pattern})\b", text):
            return name
    return "living_room"


def resolve_trajectory(spec: str, prompt: str) -> list[TrajectoryEntry]:
    """Entries for ``spec``: 'auto' (preset chosen from the room words of ``prompt``), a preset name, or a
    path to a trajectory JSON file."""
    if spec == "auto":
        return load_preset(preset_for_prompt(prompt))
    if spec in list_presets():
        return load_preset(spec)
    path = Path(spec)
    if path.exists() or spec.endswith(".json") or "/" in spec or "\\" in spec:
        return load_trajectory(path)
    raise TrajectoryError(f"unknown trajectory '{spec}': not 'auto', a preset ({', '.join(list_presets())}) "
                          f"or an existing JSON file")
