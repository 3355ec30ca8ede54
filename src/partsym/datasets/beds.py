"""Procedural beds in PartNet's Bed hierarchy.

Frame: the mattress is centred on the y axis, its head at ``-z``. Tree (a subset)::

    bed
    └── bed_unit
        ├── bed_sleep_area ── mattress, pillow x1-2
        └── bed_frame
            ├── bed_frame_base ── regular_leg_base ── leg x4-6 | surface_base
            ├── bed_side_surface ── bed_side_surface_panel x2, bed_end_rail
            ├── headboard ── bed_post x2, headboard_surface | headboard_vertical_bar*, ...
            └── footboard ── bed_post x2, footboard_surface
"""

from __future__ import annotations

import numpy as np

from partsym.datasets.assembly import Assembly, Node
from partsym.datasets.meshes import (
    TriMesh,
    box,
    compose,
    loft_y,
    reflection,
    rotation,
    rounded_rectangle_section,
    superellipse_section,
    translation,
)
from partsym.datasets.parts import (
    corner_leg_transforms,
    draw_leg_design,
    finial,
    leg_template,
    panel,
    turned_spindle,
)

__all__ = ["BED_STYLES", "build_bed"]

BED_STYLES = ("panel", "spindle", "platform", "four_poster")


def build_bed(asm: Assembly, rng: np.random.Generator) -> None:
    """Add one bed to ``asm``; parameters are drawn from ``rng``."""
    style = str(rng.choice(BED_STYLES))
    double = rng.random() < 0.6
    width = float(rng.uniform(1.35, 1.8) if double else rng.uniform(0.9, 1.05))
    length = float(rng.uniform(1.9, 2.1))
    frame_top = float(rng.uniform(0.25, 0.42))  # top of the side rails
    mattress_h = float(rng.uniform(0.14, 0.26))
    asm.style.update(style=style, double=bool(double))

    unit = asm.node(None, "bed_unit")
    sleep = asm.node(unit, "bed_sleep_area")
    frame = asm.node(unit, "bed_frame")
    rail_t = 0.03
    inner_w = width + 0.01
    mattress_y = frame_top - 0.06
    asm.part(
        sleep,
        "mattress",
        _cushion(width, length, mattress_h, 0.05, 10).transformed(
            translation(0.0, mattress_y, 0.0)
        ),
    )
    pillow_w = float(rng.uniform(0.6, 0.75)) if double else width * 0.75
    # Long pillows (about twice as wide as deep, like king pillows): a squarer, thicker
    # cushion covers a larger normalised area, and its d_ICP resampling floor (two
    # samplings of one pillow) would rise to 0.004 (see parts.stem).
    pillow = _cushion(
        pillow_w,
        pillow_w / float(rng.uniform(1.8, 2.2)),
        float(rng.uniform(0.07, 0.11)),
        0.1,
        6,
    )
    pillow_z = -length / 2 + 0.28
    pillow_y = mattress_y + mattress_h - 0.01
    if double:
        x = width / 4
        asm.group(
            sleep, "pillow", pillow, [translation(sx * x, pillow_y, pillow_z) for sx in (1, -1)]
        )
    else:
        asm.part(sleep, "pillow", pillow.transformed(translation(0.0, pillow_y, pillow_z)))

    frame_base = asm.node(frame, "bed_frame_base")
    rail_h = float(rng.uniform(0.12, 0.22))
    if style == "platform":
        asm.part(
            frame_base,
            "surface_base",
            box((inner_w + 0.06, mattress_y, length + 0.04)).transformed(
                translation(0.0, mattress_y / 2, 0.0)
            ),
        )
        _side_drawers(asm, rng, frame_base, (inner_w + 0.06) / 2, mattress_y, length)
    else:
        _legs(
            asm,
            rng,
            frame_base,
            inner_w / 2 + rail_t / 2,
            length / 2,
            mattress_y,
            many=double and rng.random() < 0.5,
        )
        sides = asm.node(frame, "bed_side_surface")
        rail = box((rail_t, rail_h, length))
        y = frame_top - rail_h / 2
        x = inner_w / 2 + rail_t / 2
        asm.group(
            sides,
            "bed_side_surface_panel",
            rail,
            [translation(x, y, 0.0), compose(translation(-x, y, 0.0), reflection("x"))],
        )
    headboard = asm.node(frame, "headboard")
    head_h = float(rng.uniform(0.85, 1.3))
    z_head = -length / 2 - rail_t / 2
    if style == "platform":
        board = panel(inner_w + 0.08, head_h - mattress_y, 0.08, float(rng.uniform(0.03, 0.2)))
        asm.part(
            headboard,
            "headboard_surface",
            board.transformed(
                translation(0.0, mattress_y + (head_h - mattress_y) / 2, z_head - 0.03)
            ),
        )
        asm.style["posts"] = 0
        return
    post = float(rng.uniform(0.05, 0.09))
    x_post = inner_w / 2 + rail_t - post / 2
    z_foot = length / 2 + rail_t / 2
    if style == "four_poster":
        tall = float(rng.uniform(1.7, 2.1))
        post_mesh = turned_spindle(tall, post / 2, n=14)
        places = [translation(sx * x_post, 0.0, z) for z in (z_head, z_foot) for sx in (1, -1)]
        footboard = asm.node(frame, "footboard")
        asm.group([headboard, headboard, footboard, footboard], "bed_post", post_mesh, places)
        _board_between(
            asm, headboard, "headboard_surface", x_post, post, head_h, z_head, mattress_y
        )
        _board_between(
            asm,
            footboard,
            "footboard_surface",
            x_post,
            post,
            mattress_y + float(rng.uniform(0.2, 0.4)),
            z_foot,
            mattress_y,
        )
        asm.style["posts"] = 4
        return

    # Square posts carry a finial ball (parts.finial): a bare square post lies too
    # close in d_ICP to the side rails, which are slender boards too.
    finial_r = post * float(rng.uniform(0.8, 0.95))

    def square_post(height: float) -> list[TriMesh]:
        ball = finial(finial_r).transformed(translation(0.0, height, 0.0))
        return [box((post, height, post), (0.0, height / 2, 0.0)), ball]

    head_post_meshes = square_post(head_h)
    asm.group(
        headboard, "bed_post", head_post_meshes, [translation(sx * x_post, 0.0, z_head) for sx in (1, -1)]
    )
    if style == "spindle":
        rail_height = 0.07
        asm.part(
            headboard,
            "headboard_horizontal_bar",
            box((2 * x_post, rail_height, 0.04)).transformed(
                translation(0.0, head_h - rail_height / 2 - 0.02, z_head)
            ),
        )
        n_spindles = int(rng.integers(5, 12))
        length_s = head_h - rail_height - mattress_y
        spindle = turned_spindle(length_s, float(rng.uniform(0.012, 0.02)), n=10)
        xs = np.linspace(-x_post, x_post, n_spindles + 2)[1:-1]
        asm.group(
            headboard,
            "headboard_vertical_bar",
            spindle,
            [translation(float(x), mattress_y, z_head) for x in xs],
        )
    else:
        _board_between(
            asm, headboard, "headboard_surface", x_post, post, head_h - 0.05, z_head, mattress_y
        )
    if rng.random() < 0.5:
        # A footboard with shorter posts: look-alikes of the head posts, not copies.
        footboard = asm.node(frame, "footboard")
        ratio = float(rng.uniform(1.35, 2.0))
        foot_h = head_h / ratio
        foot_posts = asm.group(
            footboard,
            "bed_post",
            square_post(foot_h),
            [translation(sx * x_post, 0.0, z_foot) for sx in (1, -1)],
        )
        head_posts = [c for c in headboard.children if c.name == "bed_post"]
        asm.near_miss(
            head_posts + foot_posts,
            f"head posts {round(100 * (ratio - 1))}% taller than foot posts",
        )
        _board_between(
            asm,
            footboard,
            "footboard_surface",
            x_post,
            post,
            foot_h - 0.04,
            z_foot,
            mattress_y - 0.1,
        )
        asm.style["footboard"] = True
    else:
        asm.part(
            asm.node(frame, "bed_side_surface"),
            "bed_end_rail",
            box((2 * x_post, rail_h, rail_t)).transformed(
                translation(0.0, frame_top - rail_h / 2, z_foot)
            ),
        )
    asm.style["posts"] = 2


def _side_drawers(asm: Assembly, rng, frame_base: Node, half_width, height, length) -> None:
    """Storage drawers in both long sides of a platform bed, mirror images of each other.

    The drawer template faces +z; turning it to face +x gives the right side, and the
    left side is its reflection (the handle sits toward the foot on both sides).
    """
    count = int(rng.choice([1, 2]))
    front_w = length * (0.38 if count == 2 else 0.6)
    front_h = height * 0.7
    front = box((front_w, front_h, 0.02))
    handle = box((0.12, 0.02, 0.025))
    handle_at = translation(-front_w / 2 + 0.12, 0.0, 0.0225)  # toward the foot end
    faces_right = rotation("y", np.pi / 2)
    zs = [0.0] if count == 1 else [-length * 0.21, length * 0.21]
    places = []
    for z in zs:
        right = compose(translation(half_width + 0.01, height / 2, z), faces_right)
        left = compose(reflection("x"), right)
        places += [right, left]
    drawers = [asm.node(frame_base, "drawer") for _ in places]
    asm.group(drawers, "drawer_front", front, places)
    asm.group(drawers, "handle", handle.transformed(handle_at), places)
    asm.style["side_drawers"] = len(places)


def _board_between(asm: Assembly, parent: Node, name, x_post, post, top, z, bottom) -> None:
    """A board between two posts at ``z``, from ``bottom`` to ``top``."""
    height = top - bottom
    asm.part(
        parent,
        name,
        box((2 * x_post - post + 0.01, height, 0.025)).transformed(
            translation(0.0, bottom + height / 2, z)
        ),
    )


def _legs(asm: Assembly, rng, frame_base: Node, x, z, top, many: bool) -> None:
    regular = asm.node(frame_base, "regular_leg_base")
    style = str(rng.choice(["straight", "tapered", "round", "turned"]))
    # No thicker than 18 % of their height: stubby legs have a high d_ICP floor.
    design = draw_leg_design(rng, style, (0.04, max(0.045, min(0.08, 0.18 * top))))
    x0, z0 = x - design.thickness / 2, z - design.thickness / 2
    feet = [[x0, 0.0, z0], [-x0, 0.0, z0], [x0, 0.0, -z0], [-x0, 0.0, -z0]]
    if many:
        # Wide beds get two more legs midway along the sides: the same leg, one group.
        feet += [[x0, 0.0, 0.0], [-x0, 0.0, 0.0]]
    asm.group(regular, "leg", leg_template(design, top), corner_leg_transforms(design, feet))
    asm.style.update(leg=design.style, legs=len(feet))


def _cushion(width: float, depth: float, height: float, roundness: float, rings: int) -> TriMesh:
    """A soft block on ``y = 0`` (mattress, pillow): rounded corners, bulging sides.

    Parameters
    ----------
    roundness : float
        Corner radius relative to the smaller of width and depth (plus a bulge).
    rings : int
        Horizontal rings; more gives rounder top and bottom edges.
    """
    s = np.linspace(-1.0, 1.0, rings)
    shrink = 1.0 - 0.12 * np.abs(s) ** 4  # edges round off toward top and bottom
    heights = (s + 1.0) / 2 * height
    if roundness < 0.08:
        base = rounded_rectangle_section(width, depth, roundness * min(width, depth) * 2, 5)
    else:
        base = superellipse_section(width / 2, depth / 2, 5.0, 40)
    sections = base[None] * shrink[:, None, None]
    return loft_y(sections, heights, cap_rings=4)
