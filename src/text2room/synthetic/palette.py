"""Colours and materials of the synthetic rooms: the room's palette, drawn from the room type and the prompt's
colour and material words, and the :class:`_Style` each piece is built in.

Colours are (3,) RGB floats in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .prompt import COLOR_WORDS


@dataclass
class _Style:
    """The colours a piece is built in: ``main`` (its own, jittered per piece) and the room's shared ones."""

    main: np.ndarray
    wood: np.ndarray
    fabric: np.ndarray
    metal: np.ndarray
    white: np.ndarray
    dark: np.ndarray
    accent: np.ndarray


def _jitter(rng, col, amount=0.05):
    """``col`` scaled per channel by ``1 + amount * N(0, 1)``, clipped to [0, 1]."""
    return np.clip(np.asarray(col, float) * (1 + amount * rng.standard_normal(3)), 0, 1)


def _palette(rng, room_type: str, style_type: str, hints: dict, prompt_tokens: set):
    """The room's colours ('walls', 'floor', 'floor_c2', 'wall_c2', 'ceiling', 'wood', 'floor_wood', 'fabric',
    'accent', 'metal', 'white', 'dark') and its floor and wall materials ('floor_mat', 'wall_mat': shader names),
    from the style type, the prompt's material words and the colours ``hints`` names for walls, floor, ceiling."""
    walls = [(0.93, 0.92, 0.88), (0.86, 0.82, 0.74), (0.8, 0.8, 0.8), (0.7, 0.8, 0.9), (0.72, 0.8, 0.7),
             (0.95, 0.88, 0.68), (0.93, 0.8, 0.8), (0.85, 0.9, 0.92)]
    woods = [(0.66, 0.48, 0.3), (0.4, 0.26, 0.16), (0.8, 0.68, 0.52), (0.56, 0.32, 0.2), (0.72, 0.56, 0.38)]
    fabrics = [(0.2, 0.27, 0.45), (0.5, 0.5, 0.52), (0.8, 0.62, 0.2), (0.12, 0.45, 0.47), (0.5, 0.13, 0.18),
               (0.82, 0.76, 0.64), (0.42, 0.45, 0.25), (0.75, 0.4, 0.3), (0.82, 0.6, 0.64), (0.2, 0.38, 0.25)]
    pick = lambda lst: _jitter(rng, lst[int(rng.integers(len(lst)))], 0.04)  # noqa: E731
    pal = {
        "walls": pick(walls), "floor_wood": pick(woods), "wood": pick(woods), "fabric": pick(fabrics),
        "accent": pick(fabrics), "ceiling": _jitter(rng, (0.95, 0.95, 0.93), 0.01),
        "metal": np.array([0.7, 0.71, 0.73]), "white": np.array([0.94, 0.94, 0.92]),
        "dark": np.array([0.12, 0.12, 0.13]),
    }
    if "wooden" in prompt_tokens or "wood" in prompt_tokens:
        pal["wood"] = pal["floor_wood"] = np.array(COLOR_WORDS["wooden"])
    # floor material
    if style_type in ("bathroom",):
        floor = "tiles"
    elif style_type == "kitchen":
        floor = "checker" if rng.random() < 0.35 else "tiles"
    elif style_type in ("bedroom", "nursery") and rng.random() < 0.3:
        floor = "carpet"
    else:
        floor = "planks"
    if prompt_tokens & {"tile", "tiles", "tiled", "mosaic"}:
        floor = "tiles"
    if prompt_tokens & {"marble"}:
        floor = "marble"
    if prompt_tokens & {"checkered", "checkerboard"}:
        floor = "checker"
    if prompt_tokens & {"carpeted", "carpeting"}:
        floor = "carpet"
    if prompt_tokens & {"wooden", "hardwood", "parquet", "floorboards", "laminate"}:
        floor = "planks"
    u = rng.random()
    wall_mat = "paint" if u < 0.5 else "stripes" if u < 0.8 else "dots"
    if style_type == "bathroom" and rng.random() < 0.6:
        wall_mat = "tiles"
    if prompt_tokens & {"wallpaper", "striped", "stripes"}:
        wall_mat = "stripes"
    if prompt_tokens & {"brick", "bricks", "industrial", "loft"}:
        wall_mat = "brick"
    floor_col = {"planks": pal["floor_wood"], "tiles": pick([(0.85, 0.85, 0.83), (0.7, 0.7, 0.72), (0.8, 0.74, 0.64)]),
                 "checker": np.array([0.92, 0.92, 0.9]), "marble": np.array([0.9, 0.9, 0.88]),
                 "carpet": pick([(0.6, 0.55, 0.5), (0.5, 0.55, 0.6), (0.75, 0.7, 0.62)])}[floor]
    for key in ("walls", "floor", "ceiling"):
        if key in hints:
            if key == "floor":
                floor_col = hints[key]
            else:
                pal[key] = hints[key]
    floor_c2 = {"planks": floor_col, "tiles": np.array([0.6, 0.6, 0.58]), "checker": np.array([0.12, 0.12, 0.13]),
                "marble": np.array([0.45, 0.45, 0.47]), "carpet": floor_col}[floor]
    wall_c2 = {"paint": pal["walls"], "stripes": pal["walls"] * 0.82, "dots": pal["walls"] * 0.78 + 0.2 * pal["accent"],
               "tiles": np.array([0.65, 0.65, 0.63]), "brick": np.array([0.78, 0.75, 0.7])}[wall_mat]
    if wall_mat == "brick" and "walls" not in hints:
        pal["walls"] = pick([(0.6, 0.3, 0.22), (0.7, 0.4, 0.3)])
    pal.update(floor_mat=floor, floor=np.clip(floor_col, 0, 1), floor_c2=floor_c2, wall_mat=wall_mat,
               wall_c2=np.clip(wall_c2, 0, 1))
    return pal


def _kind_style(kind: str, pal: dict, hints: dict, rng) -> _Style:
    """Style of a piece of furniture: the main colour of its kind (or the one the prompt names for it)."""
    main = {
        "bed": pal["fabric"], "sofa": pal["fabric"], "armchair": pal["accent"], "lamp": np.array([0.95, 0.9, 0.75]),
        "bathtub": pal["white"], "toilet": pal["white"], "sink": pal["white"], "shower": pal["white"],
        "fridge": np.array([0.78, 0.79, 0.8]) if rng.random() < 0.5 else pal["white"],
        "counter": [pal["white"], pal["wood"], np.array([0.45, 0.55, 0.6]),
                    np.array([0.3, 0.33, 0.3])][int(rng.integers(4))],
        "fireplace": np.array([0.62, 0.3, 0.22]) if rng.random() < 0.6 else np.array([0.7, 0.68, 0.64]),
        "rug": pal["accent"], "plant": np.array([0.22, 0.5, 0.2]),
        "crib": pal["white"] if rng.random() < 0.5 else pal["wood"],
        "wardrobe": pal["wood"] if rng.random() < 0.7 else pal["white"],
    }.get(kind, pal["wood"])
    main = np.asarray(main, float)
    if kind in hints:
        main = hints[kind]
    return _Style(main=_jitter(rng, main, 0.03), wood=pal["wood"], fabric=pal["fabric"], metal=pal["metal"],
                  white=pal["white"], dark=pal["dark"], accent=pal["accent"] if kind != "rug" else pal["fabric"])


def _fixture_style(pal: dict, rng) -> _Style:
    """Style of a door, window or painting: a main colour of jittered wood or white."""
    return _Style(main=_jitter(rng, pal["wood"], 0.05) if rng.random() < 0.5 else pal["white"] * 0.97,
                  wood=pal["wood"], fabric=pal["fabric"], metal=pal["metal"], white=pal["white"],
                  dark=pal["dark"], accent=pal["accent"])


def _style_type(room_type: str, kinds: list[str]) -> str:
    """The room type that picks the materials: a generic room with a bathtub is styled as a bathroom, etc."""
    if room_type != "generic":
        return room_type
    ks = set(kinds)
    for rt, words in (("bathroom", {"bathtub", "shower", "toilet"}), ("kitchen", {"counter", "fridge"}),
                      ("nursery", {"crib"}), ("bedroom", {"bed"}), ("office", {"desk"}),
                      ("living room", {"sofa", "fireplace", "tv"})):
        if ks & words:
            return rt
    return "generic"
