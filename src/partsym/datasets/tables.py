"""Procedural tables in PartNet's Table hierarchy.

Frame: the top is centred on the y axis; +z is the front (the side with drawers).
Tree (a subset per shape)::

    table
    ├── tabletop ── tabletop_surface ── board (1 or 2 objs)
    └── table_base
        ├── regular_leg_base ── leg xN, tabletop_connector*, bar_stretcher*, shelf, foot x2
        ├── star_leg_base ── central_support, leg xN
        ├── pedestal_base ── central_support, pedestal
        └── drawer_base ── drawer x1-3 ── drawer_front, handle
"""

from __future__ import annotations

import numpy as np

from partsym.datasets.assembly import Assembly, Node
from partsym.datasets.meshes import (
    box,
    circle_section,
    compose,
    extrude_y,
    lathe,
    rectangle_section,
    rotation,
    rounded_rectangle_section,
    superellipse_section,
    translation,
    tube,
)
from partsym.datasets.parts import (
    HANDLE_STYLES,
    LEG_STYLES,
    bar,
    corner_leg_transforms,
    draw_leg_design,
    handle_template,
    leg_template,
    split_section_x,
    stem,
)

__all__ = ["TOP_SHAPES", "build_table"]

TOP_SHAPES = ("rectangle", "rounded_rectangle", "oval", "round", "square", "octagon")
_CENTRED_TOPS = ("round", "square", "octagon")  # legs placed by rotations about y


def build_table(asm: Assembly, rng: np.random.Generator) -> None:
    """Add one table to ``asm``; parameters are drawn from ``rng``."""
    shape = str(rng.choice(TOP_SHAPES))
    coffee = rng.random() < 0.2
    height = float(rng.uniform(0.40, 0.50) if coffee else rng.uniform(0.70, 0.78))
    if shape in _CENTRED_TOPS:
        width = depth = float(rng.uniform(0.6, 1.2))
    else:
        depth = float(rng.uniform(0.55, 1.0))
        width = depth * float(rng.uniform(1.25, 2.0))
    thickness = float(rng.uniform(0.02, 0.05))
    asm.style.update(top=shape, coffee_table=bool(coffee))

    section = _top_section(shape, width, depth, rng)
    top = asm.node(asm.node(None, "tabletop"), "tabletop_surface")
    y0 = height - thickness
    if rng.random() < 0.25:
        # A top glued from two boards: one part, two objs (as PartNet often has).
        asm.part(
            top,
            "board",
            [extrude_y(half, y0, height, cap_rings=3) for half in split_section_x(section)],
        )
    else:
        asm.part(top, "board", extrude_y(section, y0, height, cap_rings=4))

    base = asm.node(None, "table_base")
    if shape in _CENTRED_TOPS or shape == "oval":
        style = str(rng.choice(["legs", "pedestal", "star"], p=[0.5, 0.25, 0.25]))
    else:
        style = str(rng.choice(["legs", "trestle"], p=[0.8, 0.2]))
    asm.style["base"] = style
    if style == "legs" and shape in _CENTRED_TOPS:
        _centred_legs(asm, rng, base, shape, width, y0)
    elif style == "legs":
        _corner_legs(asm, rng, base, shape, width, depth, y0)
    elif style == "pedestal":
        _pedestal(asm, rng, base, width, y0)
    elif style == "star":
        _star(asm, rng, base, width, y0)
    else:
        _trestle(asm, rng, base, width, depth, y0)


def _top_section(shape: str, width: float, depth: float, rng) -> np.ndarray:
    if shape in ("rectangle", "square"):
        return rectangle_section(width, depth, edge=0.1)
    if shape == "rounded_rectangle":
        return rounded_rectangle_section(width, depth, float(rng.uniform(0.05, 0.2)), 8)
    if shape == "oval":
        return superellipse_section(width / 2, depth / 2, float(rng.uniform(2.0, 3.0)), 48)
    if shape == "round":
        return circle_section(width / 2, 48)
    # A regular octagon with flat sides facing the axes (corners at 22.5 + 45k degrees).
    angle = (np.arange(8) + 0.5) * np.pi / 4
    return width / 2 / np.cos(np.pi / 8) * np.stack([np.cos(angle), np.sin(angle)], 1)


def _corner_legs(asm: Assembly, rng, base: Node, shape, width, depth, top_y) -> None:
    regular = asm.node(base, "regular_leg_base")
    design = draw_leg_design(rng, str(rng.choice(LEG_STYLES)), (0.035, 0.07))
    inset = float(rng.uniform(0.03, 0.1)) + design.thickness / 2
    if shape == "oval":
        x0, z0 = 0.8 * width / 2 / np.sqrt(2), 0.8 * depth / 2 / np.sqrt(2)
    else:
        x0, z0 = width / 2 - inset, depth / 2 - inset
    if design.style == "splayed":
        x0, z0 = x0 - design.splay / 2, z0 - design.splay / 2
    feet = np.array([[x0, 0.0, z0], [-x0, 0.0, z0], [x0, 0.0, -z0], [-x0, 0.0, -z0]])
    asm.group(regular, "leg", leg_template(design, top_y), corner_leg_transforms(design, feet))
    asm.style["leg"] = design.style

    if design.style == "splayed":
        return  # splayed legs meet the top directly
    apron_height = float(rng.uniform(0.06, 0.12))
    apron_t = 0.02
    y = top_y - apron_height / 2
    z_apron, x_apron = z0 - design.thickness / 4, x0 - design.thickness / 4
    desk = rng.random() < 0.45 and not asm.style["coffee_table"]
    asm.style["drawers"] = 0
    if desk:
        # The front apron holds the drawers; the back apron and the sides stay.
        asm.part(
            regular,
            "tabletop_connector",
            box((2 * x0, apron_height, apron_t)).transformed(translation(0.0, y, -z_apron)),
        )
        _desk_drawers(asm, rng, base, x0 - design.thickness / 2, apron_height, y, z_apron)
    else:
        asm.group(
            regular,
            "tabletop_connector",
            box((2 * x0, apron_height, apron_t)),
            [translation(0.0, y, sz * z_apron) for sz in (1, -1)],
        )
    asm.group(
        regular,
        "tabletop_connector",
        box((2 * z0, apron_height, apron_t)),
        [compose(translation(sx * x_apron, y, 0.0), rotation("y", np.pi / 2)) for sx in (1, -1)],
    )

    lower = str(rng.choice(["none", "h", "shelf"], p=[0.5, 0.3, 0.2]))
    asm.style["lower"] = lower
    y_low = float(rng.uniform(0.08, 0.2)) * top_y / 0.74
    size = design.thickness * 0.5
    if lower == "h":
        asm.group(
            regular,
            "bar_stretcher",
            bar(2 * z0, size, design.style != "straight"),
            [compose(translation(sx * x0, y_low, 0.0), rotation("y", np.pi / 2)) for sx in (1, -1)],
        )
        asm.part(
            regular,
            "bar_stretcher",
            bar(2 * x0, size, design.style != "straight").transformed(translation(0.0, y_low, 0.0)),
        )
    elif lower == "shelf":
        asm.part(
            regular, "shelf", box((2 * x0, 0.02, 2 * z0)).transformed(translation(0.0, y_low, 0.0))
        )


def _desk_drawers(asm: Assembly, rng, base: Node, half_span, height, y, z_front) -> None:
    drawers = asm.node(base, "drawer_base")
    count = int(rng.choice([1, 2, 3], p=[0.2, 0.3, 0.5]))
    asm.style["drawers"] = count
    gap = 0.01
    front_t = 0.02
    z = z_front + front_t / 2
    handle_style = str(rng.choice(HANDLE_STYLES))
    front_h = height - 2 * gap
    nodes = [asm.node(drawers, "drawer") for _ in range(count)]
    if count == 3:
        # Two equal side drawers and a wider centre drawer (a near-miss).
        ratio = float(rng.uniform(1.4, 2.0))
        side_w = (2 * half_span - 4 * gap) / (2 + ratio)
        centre_w = side_w * ratio
        xs = [-(centre_w + side_w) / 2 - gap, 0.0, (centre_w + side_w) / 2 + gap]
        sides = asm.group(
            [nodes[0], nodes[2]],
            "drawer_front",
            box((side_w, front_h, front_t)),
            [translation(xs[0], y, z), translation(xs[2], y, z)],
        )
        centre = asm.part(
            nodes[1],
            "drawer_front",
            box((centre_w, front_h, front_t)).transformed(translation(0.0, y, z)),
        )
        asm.near_miss(
            [*sides, centre],
            f"centre drawer {round(100 * (ratio - 1))}% wider than the side drawers",
        )
        handle_w = min(0.12, side_w * 0.5)
    else:
        drawer_w = (2 * half_span - (count + 1) * gap) / count
        xs = [-half_span + gap + drawer_w * (k + 0.5) + gap * k for k in range(count)]
        front = box((drawer_w, front_h, front_t))
        if count == 1:
            asm.part(nodes[0], "drawer_front", front.transformed(translation(xs[0], y, z)))
        else:
            asm.group(nodes, "drawer_front", front, [translation(x, y, z) for x in xs])
        handle_w = min(0.14, drawer_w * 0.4)
    handle = handle_template(handle_style, handle_w)
    placements = [translation(x, y, z + front_t / 2) for x in xs]
    if count == 1:
        asm.part(nodes[0], "handle", [piece.transformed(placements[0]) for piece in handle])
    else:
        asm.group(nodes, "handle", handle, placements)
    asm.style["handle"] = handle_style


def _centred_legs(asm: Assembly, rng, base: Node, shape, width, top_y) -> None:
    regular = asm.node(base, "regular_leg_base")
    design = draw_leg_design(rng, str(rng.choice(LEG_STYLES)), (0.035, 0.07))
    count = int(rng.choice([3, 4])) if shape == "round" else 4
    radius = width / 2 * float(rng.uniform(0.55, 0.8))
    if design.style == "splayed":
        radius -= design.splay
    # The template's outer corner points along azimuth 45 degrees; turn it to +z, put
    # it at the radius, then turn it to each leg's azimuth.
    start = np.pi / 4 if count == 4 else 0.0
    turns = [rotation("y", start + 2 * np.pi * k / count) for k in range(count)]
    outward = rotation("y", -np.pi / 4)
    leg = leg_template(design, top_y)
    asm.group(
        regular,
        "leg",
        leg,
        [compose(turn, translation(0.0, 0.0, radius), outward) for turn in turns],
    )
    asm.style.update(leg=design.style, legs=count)
    if design.style == "splayed":
        return
    # Aprons between neighbouring legs, and optionally low spokes to a centre.
    apron_height = float(rng.uniform(0.05, 0.1))
    chord = 2 * radius * np.sin(np.pi / count)
    inward = radius * np.cos(np.pi / count)
    apron = box((chord, apron_height, 0.02))
    between = [rotation("y", start + 2 * np.pi * (k + 0.5) / count) for k in range(count)]
    asm.group(
        regular,
        "tabletop_connector",
        apron,
        [compose(turn, translation(0.0, top_y - apron_height / 2, inward)) for turn in between],
    )
    if rng.random() < 0.4:
        y_low = float(rng.uniform(0.1, 0.2)) * top_y / 0.74
        spoke = bar(radius, design.thickness * 0.45, True).transformed(
            compose(rotation("y", np.pi / 2), translation(-radius / 2, 0.0, 0.0))
        )
        asm.group(
            regular,
            "bar_stretcher",
            spoke,
            [compose(turn, translation(0.0, y_low, 0.0)) for turn in turns],
        )
        asm.style["spokes"] = True


def _pedestal(asm: Assembly, rng, base: Node, width, top_y) -> None:
    pedestal = asm.node(base, "pedestal_base")
    radius = float(rng.uniform(0.04, 0.08))
    t = np.linspace(0.0, 1.0, 12)
    bulge = 1.0 + 0.5 * np.exp(-(((t - float(rng.uniform(0.2, 0.5))) / 0.12) ** 2))
    asm.part(pedestal, "central_support", lathe(radius * bulge, 0.03 + t * (top_y - 0.03), n=20))
    foot_r = width / 2 * float(rng.uniform(0.45, 0.7))
    glide_h = 0.012
    asm.part(
        pedestal,
        "pedestal",
        lathe(
            [foot_r, foot_r, foot_r * 0.8, radius * 1.2],
            np.array([0.0, 0.015, 0.03, 0.06]) + glide_h,
            n=32,
        ),
    )
    # Levelling glides under the disc, placed by rotations about the axis.
    count = int(rng.choice([3, 4, 6]))
    glide = lathe([0.018, 0.016, 0.01], [0.0, glide_h * 0.7, glide_h + 0.002], n=12)
    bolt = stem(0.055, 0.004)  # its levelling bolt, up into the disc (see parts.stem)
    asm.group(
        pedestal,
        "foot",
        [piece.transformed(translation(foot_r * 0.8, 0.0, 0.0)) for piece in (glide, bolt)],
        [rotation("y", 2 * np.pi * k / count) for k in range(count)],
    )
    asm.style["glides"] = count


def _star(asm: Assembly, rng, base: Node, width, top_y) -> None:
    star = asm.node(base, "star_leg_base")
    radius = float(rng.uniform(0.035, 0.06))
    asm.part(
        star,
        "central_support",
        lathe([radius, radius * 0.8, radius * 0.8, radius], [0.08, 0.2, top_y - 0.1, top_y], n=20),
    )
    count = int(rng.choice([3, 4, 5]))
    reach = width / 2 * float(rng.uniform(0.55, 0.8))
    s = np.linspace(0.0, 1.0, 14)
    # A foot curving from the column down to the floor along +x.
    path = np.stack([s * reach, 0.013 + 0.15 * np.cos(0.5 * np.pi * s) ** 2, np.zeros_like(s)], 1)
    section = rounded_rectangle_section(0.05, 0.035, 0.01, 3)
    foot = tube(
        path, section, scales=np.stack([1 - 0.4 * s, 1 - 0.3 * s], 1), up=np.array([0.0, 0.0, 1.0])
    )
    asm.group(star, "leg", foot, [rotation("y", 2 * np.pi * k / count) for k in range(count)])
    asm.style["feet"] = count


def _trestle(asm: Assembly, rng, base: Node, width, depth, top_y) -> None:
    regular = asm.node(base, "regular_leg_base")
    x0 = width / 2 - float(rng.uniform(0.1, 0.2))
    upright_w = float(rng.uniform(0.08, 0.16))
    foot_len = depth * float(rng.uniform(0.7, 0.9))
    foot_h = 0.06
    upright = box((0.05, top_y - foot_h, upright_w), (0.0, foot_h + (top_y - foot_h) / 2, 0.0))
    foot = box((0.07, foot_h, foot_len), (0.0, foot_h / 2, 0.0))
    places = [translation(x0, 0.0, 0.0), translation(-x0, 0.0, 0.0)]
    asm.group(regular, "leg", upright, places)
    asm.group(regular, "foot", foot, places)
    asm.part(
        regular,
        "bar_stretcher",
        box((2 * x0, 0.06, 0.04)).transformed(
            translation(0.0, float(rng.uniform(0.15, 0.3)) * top_y, 0.0)
        ),
    )
