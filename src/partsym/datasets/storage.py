"""Procedural storage furniture (dressers, cabinets, sideboards, bookshelves).

Frame: the carcass is centred on the y axis; +z is the front. Tree (a subset)::

    storage_furniture
    └── cabinet
        ├── cabinet_frame ── vertical_side_panel x2, top_panel, bottom_panel, back_panel,
        │                    vertical_divider_panel, shelf*
        ├── drawer* ── drawer_front, handle (1-2)
        ├── cabinet_door x1-2 ── cabinet_door_surface, handle
        └── cabinet_base ── foot x4 | base_side_panel
"""

from __future__ import annotations

from typing import cast

import numpy as np

from partsym.datasets.assembly import Assembly, Node
from partsym.datasets.meshes import box, compose, lathe, reflection, rotation, translation
from partsym.datasets.parts import (
    HANDLE_STYLES,
    LegDesign,
    corner_leg_transforms,
    handle_template,
    leg_template,
    stem,
)

__all__ = ["STORAGE_STYLES", "build_storage"]

STORAGE_STYLES = ("dresser", "cabinet", "sideboard", "bookshelf")
_GAP = 0.006  # between drawer fronts and doors


def build_storage(asm: Assembly, rng: np.random.Generator) -> None:
    """Add one piece of storage furniture to ``asm``; parameters are drawn from ``rng``."""
    style = str(rng.choice(STORAGE_STYLES))
    asm.style["style"] = style
    width = float(rng.uniform(0.5, 1.4))
    depth = float(rng.uniform(0.3, 0.55))
    height = float(
        {
            "dresser": rng.uniform(0.7, 1.3),
            "cabinet": rng.uniform(0.7, 1.9),
            "sideboard": rng.uniform(0.7, 0.95),
            "bookshelf": rng.uniform(0.9, 1.9),
        }[style]
    )
    t = float(rng.uniform(0.015, 0.025))
    cabinet = asm.node(None, "cabinet")
    base_height = _base(asm, rng, cabinet, width, depth)
    frame = asm.node(cabinet, "cabinet_frame")

    side_height = height - t
    y0 = base_height
    # each side with a pilaster down its front outer edge (an L section: the plain
    # sides and the divider were the same board but for its depth)
    stile = float(rng.uniform(0.015, 0.025))
    side = [
        box((t, side_height, depth), (0.0, side_height / 2, 0.0)),
        box((stile, side_height, t), (t / 2 + stile / 2, side_height / 2, depth / 2 - t / 2)),
    ]
    x_side = width / 2 - t / 2
    asm.group(
        frame,
        "vertical_side_panel",
        side,
        [translation(x_side, y0, 0.0), compose(translation(-x_side, y0, 0.0), reflection("x"))],
    )
    overhang = float(rng.uniform(0.02, 0.05))
    top_t = t * float(rng.uniform(1.2, 1.8))  # a thicker, overhanging top
    asm.part(
        frame,
        "top_panel",
        [
            piece.transformed(translation(0.0, y0 + side_height + top_t / 2, overhang / 2))
            for piece in _top_with_apron(width + 2 * overhang, top_t, depth + overhang, rng)
        ],
    )
    back_t = 0.006
    asm.part(
        frame,
        "back_panel",
        [
            piece.transformed(
                translation(0.0, y0 + t + (side_height - t) / 2, -depth / 2 + back_t / 2)
            )
            for piece in _battened_back(width - 2 * t, side_height - t, back_t)
        ],
    )

    inner_w = width - 2 * t
    inner_d = depth - back_t
    opening = (y0 + t, y0 + side_height)  # y range of the front opening
    # The bottom panel and the shelves are one board (a translation group).
    board = box((inner_w, t, inner_d))
    board_at = [translation(0.0, y0 + t / 2, back_t / 2)]
    board_names = ["bottom_panel"]
    z_front = depth / 2
    columns = 1
    if style in ("dresser", "sideboard") and width > 0.8:
        columns = 2 if style == "dresser" else int(rng.choice([2, 3]))
    if style in ("cabinet", "bookshelf") and width > 1.0 and rng.random() < 0.5:
        columns = 2
    if columns > 1:
        # Equal dividers, one board per inner column boundary.
        cell = inner_w / columns
        xs = [-inner_w / 2 + cell * k for k in range(1, columns)]
        # Dividers stop short of the front, so they are clearly no copies of the sides.
        divider_d = inner_d * 0.8
        divider = box((t, side_height - t, divider_d))
        at = [
            translation(x, opening[0] + (side_height - t) / 2, -depth / 2 + back_t + divider_d / 2)
            for x in xs
        ]
        if len(at) == 1:
            asm.part(frame, "vertical_divider_panel", divider.transformed(at[0]))
        else:
            asm.group(frame, "vertical_divider_panel", divider, at)
    asm.style["columns"] = columns

    if style == "dresser":
        _drawer_columns(asm, rng, cabinet, inner_w, columns, opening, z_front)
    elif style == "sideboard":
        drawer_h = float(rng.uniform(0.12, 0.2))
        split = opening[1] - drawer_h - _GAP
        drawer_handles = _drawer_columns(
            asm, rng, cabinet, inner_w, columns, (split, opening[1]), z_front, rows=1
        )
        board_at.append(translation(0.0, split - t / 2, back_t / 2))
        board_names.append("shelf")
        # The doors take the drawers' handle style, longer: look-alikes, not copies.
        ratio = float(rng.uniform(1.3, 1.7))
        door_handles = _doors(
            asm,
            rng,
            cabinet,
            inner_w,
            (opening[0], split - t),
            z_front,
            # Set by the drawers above: the style's name and its width.
            handle=(
                cast(str, asm.style["handle"]),
                cast(float, asm.style["handle_width"]) * ratio,
            ),
        )
        asm.near_miss(
            drawer_handles + door_handles,
            f"door handles {round(100 * (ratio - 1))}% longer than drawer handles",
        )
    else:
        n_shelves = int(rng.integers(1, 4) if style == "cabinet" else rng.integers(2, 6))
        span = opening[1] - opening[0]
        for k in range(1, n_shelves + 1):
            board_at.append(translation(0.0, opening[0] + span * k / (n_shelves + 1), back_t / 2))
            board_names.append("shelf")
        if style == "cabinet":
            _doors(asm, rng, cabinet, inner_w, opening, z_front)
    if columns > 1:
        # The bottom panel spans the carcass; shelves run between the dividers, so
        # they are cut per column (and are no longer copies of the bottom panel).
        asm.part(frame, "bottom_panel", board.transformed(board_at[0]))
        cell = inner_w / columns
        shelf = box((cell - t, t, inner_d))
        shelf_at = [
            compose(translation(-inner_w / 2 + cell * (c + 0.5), 0.0, 0.0), at)
            for at in board_at[1:]
            for c in range(columns)
        ]
        if shelf_at:
            _place(asm, [frame] * len(shelf_at), "shelf", shelf, shelf_at)
    else:
        _place(asm, [frame] * len(board_at), board_names, board, board_at)


def _top_with_apron(width, thickness, depth, rng) -> list:
    """The top board and the apron under its front and side edges (centred on the board).

    The carcass is made of boards, and plain boards of near aspect look alike once
    normalised (d_ICP is scale invariant: a top and a bottom panel were 0.0018
    apart, below δ_sym): the apron gives the top an inverted-U section of its own.
    """
    apron = thickness * float(rng.uniform(1.5, 2.5))
    lip = 0.6 * thickness
    below = -thickness / 2 - apron / 2
    return [
        box((width, thickness, depth)),
        box((width, apron, lip), (0.0, below, depth / 2 - lip / 2)),
        box((lip, apron, depth - lip), (width / 2 - lip / 2, below, -lip / 2)),
        box((lip, apron, depth - lip), (-width / 2 + lip / 2, below, -lip / 2)),
    ]


def _battened_back(width, height, thickness) -> list:
    """The back panel and the two battens across its rear face (centred on the panel).

    A thin board alone came within δ_sym of the shelves (0.0022); the battens, at a
    quarter and three quarters of its height, give it ridges no board has.
    """
    batten = (width - 0.02, min(0.05, 0.15 * height), 0.012)
    z = -thickness / 2 - batten[2] / 2
    return [box((width, height, thickness))] + [
        box(batten, (0.0, y * height, z)) for y in (-0.25, 0.25)
    ]


def _fielded(width, height, thickness) -> list:
    """A front board with a raised field on its face (centred on the board).

    A flat drawer front, once normalised, looked like a flat pull handle (0.0019).
    """
    border = min(0.03, 0.2 * height, 0.2 * width)
    field = 0.006
    return [
        box((width, height, thickness)),
        box((width - 2 * border, height - 2 * border, field), (0.0, 0.0, thickness / 2 + field / 2)),
    ]


def _base(asm: Assembly, rng, cabinet: Node, width, depth) -> float:
    """Feet or a plinth under the carcass; returns the carcass's bottom height."""
    base = asm.node(cabinet, "cabinet_base")
    kind = str(rng.choice(["bun_feet", "tapered_feet", "plinth"]))
    asm.style["base"] = kind
    height = float(rng.uniform(0.04, 0.14))
    x0, z0 = width / 2 - 0.04, depth / 2 - 0.04
    feet = np.array([[x0, 0.0, z0], [-x0, 0.0, z0], [x0, 0.0, -z0], [-x0, 0.0, -z0]])
    # Each foot carries the dowel that fixes it, up into the carcass (see parts.stem).
    if kind == "bun_feet":
        s = np.linspace(0.0, 1.0, 9)
        radius = float(rng.uniform(0.025, 0.045))
        foot = lathe(radius * (0.6 + 0.4 * np.sin(np.pi * (0.15 + 0.7 * s))), s * height, n=16)
        dowel = stem(1.6 * max(height, 2 * radius), 0.2 * radius).transformed(
            translation(0.0, 0.5 * height, 0.0)
        )
        asm.group(base, "foot", [foot, dowel], [translation(*f) for f in feet])
    elif kind == "tapered_feet":
        design = LegDesign("tapered", float(rng.uniform(0.035, 0.06)), taper=0.55)
        dowel = stem(1.6 * max(height, 2 * design.thickness), 0.15 * design.thickness)
        dowel = dowel.transformed(translation(0.0, 0.5 * height, 0.0))  # the top's centre
        asm.group(
            base,
            "foot",
            [leg_template(design, height), dowel],
            corner_leg_transforms(design, feet),
        )
    else:
        asm.part(
            base,
            "base_side_panel",
            box((width - 0.04, height, depth - 0.04)).transformed(
                translation(0.0, height / 2, -0.01)
            ),
        )
    return height


def _drawer_columns(
    asm: Assembly, rng, cabinet: Node, inner_w, columns, opening, z_front, rows: int | None = None
) -> list[Node]:
    """Drawer fronts filling ``opening`` in equal columns, with handles.

    Dressers may have a taller bottom row (a near-miss of the other fronts) and a
    top row with wider handles (a near-miss of the other handles). Returns the
    (regular) handle leaves.
    """
    if rows is None:
        rows = int(rng.integers(2, 6))
    front_t = 0.02
    cell_w = inner_w / columns
    span = opening[1] - opening[0]
    tall_ratio = float(rng.uniform(1.3, 1.8)) if rows >= 3 and rng.random() < 0.6 else 1.0
    unit = span / (rows - 1 + tall_ratio)
    heights = [unit * tall_ratio] + [unit] * (rows - 1)  # bottom row first
    bottoms = opening[0] + np.concatenate([[0.0], np.cumsum(heights)[:-1]])
    handle_style = str(rng.choice(HANDLE_STYLES))
    handle_w = float(min(0.16, cell_w * 0.3))
    two_handles = cell_w > 0.6
    wide_top = rows >= 3 and rng.random() < 0.35
    asm.style.update(drawer_rows=rows, handle=handle_style, handle_width=round(handle_w, 4))

    regular_fronts, regular_at, tall_fronts, tall_at = [], [], [], []
    handles, handles_at, wide, wide_at = [], [], [], []
    z = z_front + front_t / 2
    for row, (bottom, h) in enumerate(zip(bottoms, heights, strict=True)):
        for c in range(columns):
            drawer = asm.node(cabinet, "drawer")
            x = -inner_w / 2 + cell_w * (c + 0.5)
            at = translation(x, float(bottom) + h / 2, z)
            if row == 0 and tall_ratio > 1.0:
                tall_fronts.append(drawer)
                tall_at.append(at)
            else:
                regular_fronts.append(drawer)
                regular_at.append(at)
            offsets = (-cell_w / 4, cell_w / 4) if two_handles else (0.0,)
            for dx in offsets:
                place = translation(x + dx, float(bottom) + h / 2, z + front_t / 2)
                if wide_top and row == rows - 1:
                    wide.append(drawer)
                    wide_at.append(place)
                else:
                    handles.append(drawer)
                    handles_at.append(place)
    # Creating the leaves after the loop keeps each drawer's front before its handle.
    front_w, front_h = cell_w - _GAP, unit - _GAP
    front_leaves = _place(
        asm, regular_fronts, "drawer_front", _fielded(front_w, front_h, front_t), regular_at
    )
    if tall_fronts:
        tall = _place(
            asm,
            tall_fronts,
            "drawer_front",
            _fielded(front_w, unit * tall_ratio - _GAP, front_t),
            tall_at,
        )
        asm.near_miss(
            front_leaves + tall,
            f"bottom drawer {round(100 * (tall_ratio - 1))}% taller than the others",
        )
        asm.style["tall_bottom_drawer"] = round(tall_ratio, 3)
    handle_leaves = _place(
        asm, handles, "handle", handle_template(handle_style, handle_w), handles_at
    )
    if wide:
        ratio = float(rng.uniform(1.3, 1.6))
        odd = _place(asm, wide, "handle", handle_template(handle_style, handle_w * ratio), wide_at)
        asm.near_miss(
            handle_leaves + odd,
            f"top drawer handle {round(100 * (ratio - 1))}% wider than the other handles",
        )
    return handle_leaves


def _place(asm: Assembly, parents: list[Node], name, template, transforms) -> list[Node]:
    """A group when there are two or more copies, else a single part."""
    if len(transforms) >= 2:
        return asm.group(parents, name, template, transforms)
    pieces = [template] if not isinstance(template, list) else template
    name = name if isinstance(name, str) else name[0]
    return [asm.part(parents[0], name, [p.transformed(transforms[0]) for p in pieces])]


def _doors(
    asm: Assembly,
    rng,
    cabinet: Node,
    inner_w,
    opening,
    z_front,
    handle: tuple[str, float] | None = None,
) -> list[Node]:
    """One door, or a mirrored pair with handles near the meeting edge.

    Parameters
    ----------
    handle : (style, width), optional
        The handle to use; by default a random style sized to the door.

    Returns
    -------
    list of Node
        The handle leaves.
    """
    door_t = 0.02
    n_doors = 2 if inner_w > 0.5 else 1
    door_w = inner_w / n_doors - _GAP
    door_h = opening[1] - opening[0] - _GAP
    y = (opening[0] + opening[1]) / 2
    z = z_front + door_t / 2
    if handle is None:
        handle = (str(rng.choice(HANDLE_STYLES)), float(min(0.18, door_h * 0.25)))
    handle_style = handle[0]
    vertical = handle_style in ("bar", "bow") and rng.random() < 0.6
    handle_pieces = handle_template(handle_style, handle[1])
    if vertical:
        handle_pieces = [p.transformed(rotation("z", np.pi / 2)) for p in handle_pieces]
    surface = _fielded(door_w, door_h, door_t)
    # The right door's handle sits near its left (inner) edge; the left door mirrors it.
    inset = 0.06
    if n_doors == 2:
        doors = [asm.node(cabinet, "cabinet_door"), asm.node(cabinet, "cabinet_door")]
        x = inner_w / 4
        right, left = translation(x, y, z), compose(translation(-x, y, z), reflection("x"))
        asm.group(doors, "cabinet_door_surface", surface, [right, left])
        hx = x - door_w / 2 + inset
        handles = asm.group(
            doors,
            "handle",
            handle_pieces,
            [
                translation(hx, y, z + door_t / 2),
                compose(translation(-hx, y, z + door_t / 2), reflection("x")),
            ],
        )
    else:
        door = asm.node(cabinet, "cabinet_door")
        asm.part(
            door, "cabinet_door_surface", [p.transformed(translation(0.0, y, z)) for p in surface]
        )
        hx = door_w / 2 - inset
        handles = [
            asm.part(
                door,
                "handle",
                [p.transformed(translation(hx, y, z + door_t / 2)) for p in handle_pieces],
            )
        ]
    asm.style.update(doors=n_doors, door_handle=handle_style)
    return handles
