"""What a prompt asks of a synthetic room: its type, the furniture it names (with counts) and the colours
it names for the walls, floor, ceiling or a piece.

Prompts are read as lower-case word tokens (apostrophes dropped: "kid's room" -> ``kids room``).
"""

from __future__ import annotations

import re

import numpy as np

ROOM_TYPES = ("bedroom", "living room", "kitchen", "bathroom", "office", "library", "nursery", "generic")

_ROOM_WORDS = {
    ("bedroom",): "bedroom", ("bedrooms",): "bedroom", ("bed", "room"): "bedroom", ("bedchamber",): "bedroom",
    ("living", "room"): "living room", ("livingroom",): "living room", ("lounge",): "living room",
    ("family", "room"): "living room", ("sitting", "room"): "living room", ("den",): "living room",
    ("kitchen",): "kitchen", ("kitchenette",): "kitchen",
    ("bathroom",): "bathroom", ("bath", "room"): "bathroom", ("restroom",): "bathroom", ("washroom",): "bathroom",
    ("office",): "office", ("study",): "office", ("workspace",): "office", ("workroom",): "office",
    ("library",): "library", ("reading", "room"): "library",
    ("nursery",): "nursery", ("playroom",): "nursery", ("baby", "room"): "nursery", ("babys", "room"): "nursery",
    ("kids", "room"): "nursery", ("kid", "room"): "nursery", ("children", "room"): "nursery",
    ("childrens", "room"): "nursery", ("baby", "bedroom"): "nursery", ("kids", "bedroom"): "nursery",
}

#: canonical furniture kinds this backend can build
FURNITURE_KINDS = (
    "bed", "wardrobe", "sofa", "armchair", "table", "coffee_table", "chair", "desk", "shelf", "lamp", "bathtub",
    "shower", "tv", "counter", "fridge", "toilet", "sink", "fireplace", "nightstand", "dresser", "rug", "plant",
    "crib",
)

_SINGULAR = {
    "bed": "bed", "wardrobe": "wardrobe", "closet": "wardrobe", "armoire": "wardrobe", "cupboard": "wardrobe",
    "sofa": "sofa", "couch": "sofa", "settee": "sofa", "loveseat": "sofa",
    "armchair": "armchair", "recliner": "armchair",
    "table": "table",
    "chair": "chair", "stool": "chair",
    "desk": "desk", "workstation": "desk",
    "shelf": "shelf", "bookshelf": "shelf", "bookcase": "shelf", "shelving": "shelf",
    "lamp": "lamp",
    "bathtub": "bathtub", "tub": "bathtub", "bath": "bathtub",
    "shower": "shower",
    "tv": "tv", "television": "tv", "monitor": "tv", "screen": "tv",
    "counter": "counter", "countertop": "counter", "oven": "counter", "stove": "counter", "dishwasher": "counter",
    "cooktop": "counter",
    "fridge": "fridge", "refrigerator": "fridge", "freezer": "fridge",
    "toilet": "toilet",
    "sink": "sink", "washbasin": "sink", "basin": "sink", "vanity": "sink",
    "fireplace": "fireplace", "furnace": "fireplace", "hearth": "fireplace",
    "nightstand": "nightstand",
    "dresser": "dresser",
    "rug": "rug", "carpet": "rug", "mat": "rug",
    "plant": "plant", "houseplant": "plant",
    "crib": "crib", "cradle": "crib", "cot": "crib",
}
_IRREGULAR_PLURALS = {"shelves": "shelf", "bookshelves": "shelf", "couches": "sofa", "benches": "sofa"}

_PHRASES = {
    ("coffee", "table"): "coffee_table", ("dining", "table"): "table", ("kitchen", "table"): "table",
    ("side", "table"): "nightstand", ("bedside", "table"): "nightstand", ("night", "table"): "nightstand",
    ("night", "stand"): "nightstand", ("end", "table"): "nightstand", ("chest", "of", "drawers"): "dresser",
    ("book", "shelf"): "shelf", ("book", "shelves"): "shelf", ("book", "case"): "shelf",
    ("floor", "lamp"): "lamp", ("tv", "stand"): "tv", ("bath", "tub"): "bathtub", ("wash", "basin"): "sink",
    ("kitchen", "counter"): "counter", ("kitchen", "cabinets"): "counter", ("arm", "chair"): "armchair",
    ("coffee", "tables"): "coffee_table", ("dining", "tables"): "table", ("bedside", "tables"): "nightstand",
    ("side", "tables"): "nightstand", ("night", "stands"): "nightstand", ("floor", "lamps"): "lamp",
    ("bath", "mat"): "rug", ("door", "mat"): "rug", ("bath", "mats"): "rug",
}
_COUNT_STOP = {"and", "with", "or", "in", "on", "near", "by", "beside", "next", "plus"}

_NUMBERS = {"a": 1, "an": 1, "one": 1, "single": 1, "two": 2, "pair": 2, "couple": 2, "three": 3, "four": 4,
            "five": 5, "six": 6, "several": 3, "many": 4, "some": 2, "multiple": 3}
_MAX_COUNT = {"chair": 6, "shelf": 3, "lamp": 3, "plant": 3}

#: room type -> (default kinds, optional extras) when the prompt names no furniture
_DEFAULTS = {
    "bedroom": (["bed", "wardrobe", "nightstand"], ["lamp", "rug", "dresser", "plant"]),
    "living room": (["sofa", "coffee_table", "lamp", "tv"], ["rug", "shelf", "plant", "armchair", "fireplace"]),
    "kitchen": (["counter", "table", "chair", "chair"], ["fridge", "plant"]),
    "bathroom": (["bathtub", "sink", "toilet"], ["shower", "rug", "plant"]),
    "office": (["desk", "chair", "shelf"], ["lamp", "plant", "shelf"]),
    "library": (["shelf", "shelf", "shelf", "table", "chair"], ["armchair", "lamp", "rug"]),
    "nursery": (["crib", "shelf", "rug", "chair"], ["lamp", "dresser", "plant"]),
    "generic": (["table", "chair", "shelf", "lamp"], ["rug", "plant", "sofa"]),
}

COLOR_WORDS = {
    "red": (0.72, 0.14, 0.12), "crimson": (0.62, 0.08, 0.14), "maroon": (0.45, 0.1, 0.12),
    "orange": (0.9, 0.48, 0.15), "coral": (0.95, 0.5, 0.42), "terracotta": (0.75, 0.38, 0.25),
    "yellow": (0.93, 0.8, 0.3), "mustard": (0.8, 0.62, 0.18), "gold": (0.83, 0.68, 0.3),
    "golden": (0.83, 0.68, 0.3), "green": (0.3, 0.55, 0.3), "olive": (0.45, 0.47, 0.22),
    "sage": (0.62, 0.7, 0.56), "mint": (0.66, 0.88, 0.74), "emerald": (0.1, 0.5, 0.32),
    "blue": (0.22, 0.38, 0.7), "navy": (0.12, 0.17, 0.38), "teal": (0.1, 0.5, 0.5),
    "turquoise": (0.25, 0.7, 0.68), "cyan": (0.3, 0.75, 0.85), "purple": (0.45, 0.25, 0.55),
    "violet": (0.55, 0.35, 0.7), "lavender": (0.72, 0.65, 0.85), "pink": (0.92, 0.6, 0.68),
    "white": (0.93, 0.93, 0.91), "ivory": (0.95, 0.93, 0.85), "cream": (0.95, 0.91, 0.8),
    "black": (0.08, 0.08, 0.09), "grey": (0.5, 0.5, 0.52), "gray": (0.5, 0.5, 0.52),
    "silver": (0.75, 0.76, 0.78), "brown": (0.42, 0.27, 0.16), "beige": (0.84, 0.77, 0.64),
    "tan": (0.78, 0.66, 0.48), "wooden": (0.58, 0.4, 0.24), "wood": (0.58, 0.4, 0.24),
    "oak": (0.66, 0.48, 0.3), "walnut": (0.38, 0.25, 0.16),
}
_SHADE_WORDS = {"dark": 0.55, "deep": 0.65, "light": 1.5, "pale": 1.6, "pastel": 1.6, "bright": 1.2}
_SURFACE_WORDS = {"wall": "walls", "walls": "walls", "wallpaper": "walls", "floor": "floor", "floors": "floor",
                  "flooring": "floor", "ceiling": "ceiling", "tiles": "floor", "tile": "floor", "tiled": "floor",
                  "parquet": "floor", "floorboards": "floor"}
_MATERIAL_COLOURS = {"wooden", "wood", "oak", "walnut"}
_ROOM_NOUNS = {"room", "bedroom", "kitchen", "bathroom", "office", "library", "nursery", "lounge", "interior",
               "space", "apartment", "studio", "house", "home"}


def _tokens(prompt: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", prompt.lower().replace("'", ""))


def detect_room_type(prompt: str) -> str:
    """The room type a prompt names (earliest mention; nursery words win), else ``'generic'``."""
    tok = _tokens(prompt)
    found: list[tuple[int, int, str]] = []
    for i in range(len(tok)):
        for n in (3, 2, 1):
            key = tuple(tok[i:i + n])
            if len(key) == n and key in _ROOM_WORDS:
                kind = _ROOM_WORDS[key]
                found.append((0 if kind == "nursery" else 1, i, kind))
                break
    return min(found)[2] if found else "generic"


def _kind_of_token(word: str) -> tuple[str | None, bool]:
    """(kind, is_plural) of a single word."""
    if word in _SINGULAR:
        return _SINGULAR[word], False
    if word in _IRREGULAR_PLURALS:
        return _IRREGULAR_PLURALS[word], True
    for suffix in ("es", "s"):
        if word.endswith(suffix) and word[: -len(suffix)] in _SINGULAR:
            return _SINGULAR[word[: -len(suffix)]], True
    return None, False


def _furniture_mentions(tok: list[str]) -> list[tuple[int, int, str, bool]]:
    """(start, end, kind, plural) of every furniture mention, phrases first, room words skipped."""
    out, i = [], 0
    while i < len(tok):
        matched = False
        for n in (3, 2):
            key = tuple(tok[i:i + n])
            if len(key) < n:
                continue
            if key in _ROOM_WORDS:  # 'bed room', 'bath room', 'kids room'
                i += n
                matched = True
                break
            if key in _PHRASES:
                out.append((i, i + n, _PHRASES[key], key[-1].endswith("s")))
                i += n
                matched = True
                break
        if matched:
            continue
        kind, plural = _kind_of_token(tok[i])
        if kind is not None:
            out.append((i, i + 1, kind, plural))
        i += 1
    return out


def furniture_in_prompt(prompt: str) -> dict[str, int]:
    """Furniture kinds named in a prompt with how many of each are asked for (plurals count 2)."""
    tok = _tokens(prompt)
    counts: dict[str, int] = {}
    for start, _end, kind, plural in _furniture_mentions(tok):
        n = 2 if plural else 1
        for back in (1, 2, 3):
            if start - back < 0:
                break
            w = tok[start - back]
            if w in _COUNT_STOP or _kind_of_token(w)[0] is not None:
                break
            if w.isdigit():
                n = int(w)
                break
            if w in _NUMBERS:
                if not (plural and w in ("a", "an")):  # 'a few chairs', 'a pair of chairs' (pair is nearer)
                    n = _NUMBERS[w]
                break
        n = max(1, min(n, _MAX_COUNT.get(kind, 2)))
        counts[kind] = max(counts.get(kind, 0), n)
    return counts


def _color_hints(prompt: str) -> dict[str, np.ndarray]:
    """Target ('walls', 'floor', 'ceiling' or a furniture kind) -> colour named for it in the prompt."""
    tok = _tokens(prompt)
    mentions = {m[0]: m[2] for m in _furniture_mentions(tok)}
    hints: dict[str, np.ndarray] = {}
    for i, w in enumerate(tok):
        if w not in COLOR_WORDS:
            continue
        col = np.array(COLOR_WORDS[w], float)
        if i > 0 and tok[i - 1] in _SHADE_WORDS:
            f = _SHADE_WORDS[tok[i - 1]]
            col = col * f if f < 1 else 1 - (1 - col) / f
        target = None
        for j in range(i + 1, min(i + 5, len(tok))):
            if j in mentions:
                target = mentions[j]
                break
            if tok[j] in _SURFACE_WORDS:
                target = _SURFACE_WORDS[tok[j]]
                break
            if tok[j] in _ROOM_NOUNS or tok[j] in ("and", "with", "in", "a", "the") and j > i + 1:
                break
            if tok[j] in COLOR_WORDS and tok[j - 1] != "and":
                break
        if target is None and w not in _MATERIAL_COLOURS:
            target = "walls" if "walls" not in hints else None
        if target is not None and target not in hints:
            hints[target] = np.clip(col, 0, 1)
    return hints


#: words that ask for a room that is not a box (see :func:`room_shape`)
_FOOTPRINT_WORDS = {"trapezoid": "trapezoid", "trapezoidal": "trapezoid", "pentagon": "pentagon",
                    "pentagonal": "pentagon", "chamfered": "pentagon", "bay": "bay"}
_CEILING_WORDS = {"attic": "sloped", "gabled": "gabled", "gable": "gabled", "skillion": "sloped",
                  "cathedral": "gabled"}
_SLOPE_WORDS = {"sloped", "sloping", "slanted", "slanting", "angled", "tilted", "pitched", "raked"}
_WALL_NOUNS = {"wall", "walls"}
_CEILING_NOUNS = {"ceiling", "ceilings", "roof"}


def room_shape(prompt: str) -> dict[str, object]:
    """What a prompt asks of the room's shell beyond a box or an L (all keys present, falsy when not asked):

    * ``footprint``: 'trapezoid' ("trapezoid(al)", "angled / slanted wall"), 'pentagon' ("pentagon(al)",
      "chamfered", "cut corner"), 'bay' ("bay", "bay window") or None;
    * ``ceiling``: 'sloped' ("attic", "sloped / slanted / angled ceiling", "mono-pitch", "lean-to",
      "skillion"), 'gabled' ("gabled", "gable", "cathedral", "pitched ceiling / roof") or None;
    * ``curved_wall``: "curved / rounded / round / circular / bowed wall(s)";
    * ``columns``: 0, 1 or 2 ("a round column", "a pillar", "two columns").
    """
    tok = _tokens(prompt)
    footprint = ceiling = None
    curved, columns = False, 0
    for i, w in enumerate(tok):
        nxt = tok[i + 1:i + 3]
        if w in _FOOTPRINT_WORDS and footprint is None:
            footprint = _FOOTPRINT_WORDS[w]
        if w in _CEILING_WORDS and ceiling is None:
            ceiling = _CEILING_WORDS[w]
        if w in _SLOPE_WORDS:
            if set(nxt) & _CEILING_NOUNS and ceiling is None:
                ceiling = "gabled" if w == "pitched" else "sloped"
            elif set(nxt) & _WALL_NOUNS and footprint is None:
                footprint = "trapezoid"
        if w == "cut" and nxt[:1] == ["corner"] and footprint is None:
            footprint = "pentagon"
        if (w == "mono" and nxt[:1] == ["pitch"]) or (w == "lean" and nxt[:1] == ["to"]):
            ceiling = ceiling or "sloped"
        if w in ("curved", "rounded", "round", "circular", "bowed") and set(nxt) & _WALL_NOUNS:
            curved = True
        if w in ("column", "pillar"):
            columns = max(columns, 1)
        if w in ("columns", "pillars"):
            prev = tok[i - 1] if i else ""
            prev = tok[i - 2] if prev in ("round", "circular", "white", "stone") and i > 1 else prev
            columns = max(columns, 1 if prev in ("a", "one", "single") else 2)
    return {"footprint": footprint, "ceiling": ceiling, "curved_wall": curved, "columns": columns}


def asks_for_shape(shape: dict[str, object]) -> bool:
    """True when :func:`room_shape` asked for anything beyond a box or an L."""
    return any(bool(v) for v in shape.values())
