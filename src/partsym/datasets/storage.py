"""Procedural storage furniture (dressers, cabinets, sideboards, bookshelves).

Frame: the carcass is centred on the y axis; +z is the front. Tree (a subset)::

    storage_furniture
    └── cabinet
        ├── cabinet_frame ── vertical_side_panel x2, top_panel, bottom_panel,
        │                    back_panel x1-4, vertical_divider_panel, shelf*
        ├── drawer* ── drawer_box, handle (1-2)
        ├── cabinet_door x1-2 ── cabinet_door_frame, handle
        └── cabinet_base ── foot x4 | plinth

Plain boards of different roles look alike once d_ICP normalises them (it is
scale invariant, and a board's thickness hardly counts): only the ratio of their
two largest extents tells them apart, and by little (``scripts/storage_separation.py``
measures it). So a shape holds at most three roles of plain board, the faces of
its carcass: the uprights (sides, and dividers as their copies), the horizontal
boards (top, bottom and shelves, one template) and the back (in 1-4 equal panels,
the count chosen to set its aspect apart), and its proportions are re-drawn
until their aspects differ by :data:`BOARD_ASPECT_GAP` (:func:`carcass_plan`).
Everything else is built so that it is no board: drawers are a front and its
two sides (one part), doors are open frames (glazed; the glass is not modelled, a pane
would be one more plain board), the plinth is a ring of four boards.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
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

__all__ = [
    "BOARD_ASPECT_GAP",
    "STORAGE_STYLES",
    "CarcassPlan",
    "board_aspect",
    "build_storage",
    "carcass_plan",
]

STORAGE_STYLES = ("dresser", "cabinet", "sideboard", "bookshelf")
_GAP = 0.006  # between drawer fronts and doors
_BACK_T = 0.006
#: Smallest difference of :func:`board_aspect` between two roles of plain board.
#: Measured on 0.02-thick boards at 4096 points (``scripts/storage_separation.py``):
#: a difference of 0.16 gave d_ICP 0.0063-0.0065, 0.14 gave 0.0045-0.0060, against
#: the storage between limit of 0.0055 (``separation.SEPARATION_LIMITS``).
BOARD_ASPECT_GAP = 0.17
#: Back panel counts to choose from: the one whose aspect lies farthest from the others.
BACK_PANELS = (1, 2, 3, 4)
#: Proportion draws before giving up (the shape is then re-drawn whole).
_PLAN_TRIES = 400


def board_aspect(a: float, b: float) -> float:
    """A plain board's shape as d_ICP sees it: its short side once its diagonal is 1.

    ``r / sqrt(1 + r^2)`` for ``r`` the ratio of the two largest extents ``a``, ``b``
    (d_ICP scales a cloud by its largest distance from the centroid, the half
    diagonal of a board).
    """
    short, long = sorted((float(a), float(b)))
    ratio = short / long
    return ratio / float(np.hypot(1.0, ratio))


@dataclass(frozen=True)
class CarcassPlan:
    """Proportions of one carcass whose plain-board roles are told apart by aspect.

    Attributes
    ----------
    width, depth, height, thickness : float
        Outer extents of the carcass (without base) and its board thickness, metres.
    columns : int
        Drawer columns (dressers only; 1 otherwise).
    back_panels : int
        Equal panels the back is made of.
    boards : dict of str to (float, float)
        The two largest extents of each plain-board role (``upright``, ``horizontal``,
        ``back``).
    gap : float
        The smallest :func:`board_aspect` difference between two roles.
    """

    width: float
    depth: float
    height: float
    thickness: float
    columns: int
    back_panels: int
    boards: dict
    gap: float


def carcass_plan(style: str, rng: np.random.Generator) -> CarcassPlan:
    """Draw carcass proportions until its three plain-board roles differ in aspect.

    One column: the sides run the full height and the top, bottom and shelves are one
    board between them. Two columns (dressers wider than 0.8 m): the top and bottom
    run the full width and the sides and the divider are one board between them.

    Raises
    ------
    RuntimeError
        When no draw in :data:`_PLAN_TRIES` separates the roles.
    """
    for _ in range(_PLAN_TRIES):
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
        columns = 2 if style == "dresser" and width > 0.8 else 1
        inner_w, inner_d = width - 2 * t, depth - _BACK_T
        if columns == 1:
            boards = {"upright": (height, depth), "horizontal": (inner_w, inner_d)}
        else:
            boards = {"upright": (height - 2 * t, inner_d), "horizontal": (width, depth)}
        best: tuple[float, int, dict] | None = None
        for k in BACK_PANELS:
            roles = dict(boards, back=(inner_w / k, height - 2 * t))
            aspects = [board_aspect(*extents) for extents in roles.values()]
            gap = min(abs(p - q) for p, q in combinations(aspects, 2))
            if best is None or gap > best[0] + 1e-12:
                best = (gap, k, roles)
        assert best is not None
        if best[0] >= BOARD_ASPECT_GAP:
            return CarcassPlan(width, depth, height, t, columns, best[1], best[2], best[0])
    raise RuntimeError(f"no {style} proportions separate its boards in {_PLAN_TRIES} draws")


def build_storage(asm: Assembly, rng: np.random.Generator) -> None:
    """Add one piece of storage furniture to ``asm``; parameters are drawn from ``rng``."""
    style = str(rng.choice(STORAGE_STYLES))
    asm.style["style"] = style
    plan = carcass_plan(style, rng)
    width, depth, height, t = plan.width, plan.depth, plan.height, plan.thickness
    asm.style.update(
        columns=plan.columns, back_panels=plan.back_panels, board_gap=round(plan.gap, 3)
    )
    cabinet = asm.node(None, "cabinet")
    y0 = _base(asm, rng, cabinet, width, depth)
    frame = asm.node(cabinet, "cabinet_frame")
    inner_w, inner_d = width - 2 * t, depth - _BACK_T
    z_board = _BACK_T / 2  # boards run from the back panel to the front
    opening = (y0 + t, y0 + height - t)  # y range of the front opening
    middle = y0 + height / 2
    x_side = width / 2 - t / 2
    # The horizontal boards: their positions (bottom first, top last) and names.
    board_at = [translation(0.0, y0 + t / 2, 0.0), translation(0.0, y0 + height - t / 2, 0.0)]
    board_names = ["bottom_panel", "top_panel"]
    if plan.columns == 1:
        asm.group(
            frame,
            "vertical_side_panel",
            box((t, height, depth)),
            [
                translation(x_side, middle, 0.0),
                compose(translation(-x_side, middle, 0.0), reflection("x")),
            ],
        )
        board = box((inner_w, t, inner_d), (0.0, 0.0, z_board))
    else:
        # The top and bottom run the full width; the sides and the divider are one
        # board between them (a translation group: a plain board is its own mirror).
        asm.group(
            frame,
            ["vertical_side_panel", "vertical_side_panel", "vertical_divider_panel"],
            box((t, height - 2 * t, inner_d)),
            [translation(x, middle, z_board) for x in (x_side, -x_side, 0.0)],
        )
        board = box((width, t, depth))
    back = box((inner_w / plan.back_panels, height - 2 * t, _BACK_T))
    panel_w = inner_w / plan.back_panels
    _place(
        asm,
        [frame] * plan.back_panels,
        "back_panel",
        back,
        [
            translation(-inner_w / 2 + panel_w * (k + 0.5), middle, -depth / 2 + _BACK_T / 2)
            for k in range(plan.back_panels)
        ],
    )

    z_front = depth / 2
    drawer_depth = inner_d - 0.02
    if style == "dresser":
        _drawer_columns(asm, rng, cabinet, inner_w, t, plan.columns, opening, z_front, drawer_depth)
    elif style == "sideboard":
        drawer_h = float(rng.uniform(0.12, 0.2))
        split = opening[1] - drawer_h - _GAP
        drawer_handles = _drawer_columns(
            asm,
            rng,
            cabinet,
            inner_w,
            t,
            1,
            (split, opening[1]),
            z_front,
            drawer_depth,
            rows=1,
            # Not knobs: a longer knob is a copy of the drawers' under scale.
            styles=tuple(s for s in HANDLE_STYLES if s != "knob"),
        )
        board_at.insert(1, translation(0.0, split - t / 2, 0.0))
        board_names.insert(1, "shelf")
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
            board_at.insert(k, translation(0.0, opening[0] + span * k / (n_shelves + 1), 0.0))
            board_names.insert(k, "shelf")
        if style == "cabinet":
            _doors(asm, rng, cabinet, inner_w, opening, z_front)
    asm.group(frame, board_names, board, board_at)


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
        # A ring of four boards, one part: a solid plinth would be one more plain
        # board, of the bottom panel's aspect.
        w, d, b = width - 0.04, depth - 0.04, 0.018
        y, z = height / 2, -0.01
        asm.part(
            base,
            "plinth",
            [
                box((w, height, b), (0.0, y, z + d / 2 - b / 2)),
                box((w, height, b), (0.0, y, z - d / 2 + b / 2)),
                box((b, height, d - 2 * b), (w / 2 - b / 2, y, z)),
                box((b, height, d - 2 * b), (-w / 2 + b / 2, y, z)),
            ],
        )
    return height


def _drawer_box(width, height, depth, front_t, inner) -> list:
    """A drawer front with the two sides behind it (one part; centred on the front).

    The sides (half the front's height, ``inner`` apart outside, ``depth`` long) make
    the drawer no board: a front alone is one more plain board. A back and a bottom
    are left out: the more compact a part, the larger the d_ICP of two samples of it
    (a 0.3 m cube of a drawer: 0.0050 as a full box, above the copies' limit of 0.0035;
    0.0028 as built; ``scripts/storage_separation.py``).
    """
    wall = 0.012
    side_h = 0.5 * height
    y = -height / 2 + 0.1 * height + side_h / 2
    z = -front_t / 2 - depth / 2
    return [
        box((width, height, front_t)),
        box((wall, side_h, depth), (inner / 2 - wall / 2, y, z)),
        box((wall, side_h, depth), (-inner / 2 + wall / 2, y, z)),
    ]


def _drawer_columns(
    asm: Assembly,
    rng,
    cabinet: Node,
    inner_w,
    t,
    columns,
    opening,
    z_front,
    depth,
    rows: int | None = None,
    styles: tuple[str, ...] = HANDLE_STYLES,
) -> list[Node]:
    """Drawers filling ``opening`` in equal columns, with handles.

    Dressers may have a taller bottom row (a near-miss of the other drawers) and a
    top row with wider handles (a near-miss of the other handles); the handle style
    is one of ``styles``. Returns the (regular) handle leaves.
    """
    if rows is None:
        rows = int(rng.integers(2, 6))
    front_t = 0.02
    cell_w = inner_w / columns
    span = opening[1] - opening[0]
    # Taller by 1.6-2: less and the drawers were within the between limit of each other.
    tall_ratio = float(rng.uniform(1.6, 2.0)) if rows >= 3 and rng.random() < 0.6 else 1.0
    unit = span / (rows - 1 + tall_ratio)
    heights = [unit * tall_ratio] + [unit] * (rows - 1)  # bottom row first
    bottoms = opening[0] + np.concatenate([[0.0], np.cumsum(heights)[:-1]])
    handle_style = str(rng.choice(styles))
    handle_w = float(min(0.16, cell_w * 0.3))
    two_handles = cell_w > 0.6
    # A knob is drawn to scale, so a wider knob is a copy (under scale), not a near miss.
    wide_top = rows >= 3 and rng.random() < 0.35 and handle_style != "knob"
    asm.style.update(drawer_rows=rows, handle=handle_style, handle_width=round(handle_w, 4))

    regular, regular_at, tall, tall_at = [], [], [], []
    handles, handles_at, wide, wide_at = [], [], [], []
    z = z_front + front_t / 2
    for row, (bottom, h) in enumerate(zip(bottoms, heights, strict=True)):
        for c in range(columns):
            drawer = asm.node(cabinet, "drawer")
            x = -inner_w / 2 + cell_w * (c + 0.5)
            at = translation(x, float(bottom) + h / 2, z)
            if row == 0 and tall_ratio > 1.0:
                tall.append(drawer)
                tall_at.append(at)
            else:
                regular.append(drawer)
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
    # Creating the leaves after the loop keeps each drawer's box before its handle.
    front_w = cell_w - _GAP
    inner = cell_w - t - 0.01  # between the carcass sides (and the divider)
    box_leaves = _place(
        asm,
        regular,
        "drawer_box",
        _drawer_box(front_w, unit - _GAP, depth, front_t, inner),
        regular_at,
    )
    if tall:
        tall_leaves = _place(
            asm,
            tall,
            "drawer_box",
            _drawer_box(front_w, unit * tall_ratio - _GAP, depth, front_t, inner),
            tall_at,
        )
        asm.near_miss(
            box_leaves + tall_leaves,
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

    A door is an open frame of two stiles and two rails (glazed; the glass is not
    modelled): a flat door is one more plain board.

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
    # Upright, along the stile it sits on (across, it would reach over the glass).
    handle_pieces = [
        p.transformed(rotation("z", np.pi / 2)) for p in handle_template(handle_style, handle[1])
    ]
    bar = float(min(0.07, 0.2 * door_w, 0.2 * door_h))
    surface = [
        box((bar, door_h, door_t), (door_w / 2 - bar / 2, 0.0, 0.0)),
        box((bar, door_h, door_t), (-door_w / 2 + bar / 2, 0.0, 0.0)),
        box((door_w - 2 * bar, bar, door_t), (0.0, door_h / 2 - bar / 2, 0.0)),
        box((door_w - 2 * bar, bar, door_t), (0.0, -door_h / 2 + bar / 2, 0.0)),
    ]
    # The right door's handle sits on its left (inner) stile; the left door mirrors it.
    inset = bar / 2
    if n_doors == 2:
        doors = [asm.node(cabinet, "cabinet_door"), asm.node(cabinet, "cabinet_door")]
        x = inner_w / 4
        right, left = translation(x, y, z), compose(translation(-x, y, z), reflection("x"))
        asm.group(doors, "cabinet_door_frame", surface, [right, left])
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
            door, "cabinet_door_frame", [p.transformed(translation(0.0, y, z)) for p in surface]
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
