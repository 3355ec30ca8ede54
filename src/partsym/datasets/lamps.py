"""Procedural lamps in PartNet's Lamp hierarchy: chandeliers, tripod floor lamps, table lamps.

Lamps supply the rotation groups of higher order (3 to 8 arms about one axis).
Frame: the lamp's axis is the y axis. Tree (a subset)::

    lamp
    ├── ceiling_lamp ── chandelier ── lamp_body ── ceiling_base, lamp_pole, lamp_body_core
    │                   └── lamp_unit_group ── lamp_unit xN ── lamp_arm, lamp_head ──
    │                                                         lamp_cover, light_bulb
    └── table_or_floor_lamp ── lamp_base ── leg xN | lamp_base_part, foot xN
                               ├── lamp_body ── lamp_pole
                               └── lamp_unit ── lamp_head ── lamp_shade, light_bulb
"""

from __future__ import annotations

import numpy as np

from partsym.datasets.assembly import Assembly, Node
from partsym.datasets.meshes import (
    TriMesh,
    circle_section,
    compose,
    lathe,
    rotation,
    translation,
    tube,
)
from partsym.datasets.parts import chaikin, stem

__all__ = ["LAMP_STYLES", "build_lamp"]

LAMP_STYLES = ("chandelier", "tripod_floor", "table")


def build_lamp(asm: Assembly, rng: np.random.Generator) -> None:
    """Add one lamp to ``asm``; parameters are drawn from ``rng``."""
    style = str(rng.choice(LAMP_STYLES))
    asm.style["style"] = style
    if style == "chandelier":
        _chandelier(asm, rng)
    else:
        _standing(asm, rng, style)


def _bulb(radius: float) -> TriMesh:
    """A light bulb on ``y = 0`` pointing up: a short neck and a round glass."""
    t = np.linspace(0.0, 1.0, 10)
    profile = np.where(t < 0.3, 0.45, np.sqrt(np.clip(1 - ((t - 0.62) / 0.4) ** 2, 0.05, 1)))
    return lathe(radius * profile, t * radius * 2.6, n=14, closed_ends=True)


def _shade(bottom_r: float, top_r: float, height: float) -> TriMesh:
    """A drum or cone lamp shade on ``y = 0`` (a closed frustum)."""
    t = np.linspace(0.0, 1.0, 6)
    return lathe(bottom_r + (top_r - bottom_r) * t, t * height, n=28)


def _chandelier(asm: Assembly, rng) -> None:
    chandelier = asm.node(asm.node(None, "ceiling_lamp"), "chandelier")
    body = asm.node(chandelier, "lamp_body")
    ceiling = float(rng.uniform(0.8, 1.2))
    core_y = float(rng.uniform(0.25, 0.4))
    core_r = float(rng.uniform(0.04, 0.07))
    asm.part(
        body,
        "ceiling_base",
        lathe([0.03, 0.07, 0.06], [ceiling - 0.04, ceiling - 0.02, ceiling], n=24),
    )
    asm.part(body, "lamp_pole", lathe([0.008, 0.008], [core_y + core_r, ceiling - 0.04], n=10))
    s = np.linspace(0.0, 1.0, 12)
    asm.part(
        body,
        "lamp_body_core",
        lathe(
            core_r * np.sqrt(np.clip(1 - (2 * s - 1) ** 2, 0.04, 1)),
            core_y - core_r + 2 * core_r * s,
            n=20,
            closed_ends=True,
        ),
    )

    use_shades = rng.random() < 0.5
    two_tiers = rng.random() < 0.4
    # Keep the shape within 30 leaf parts: each unit has 3 (4 with a shade) parts.
    per_unit = 4 if use_shades else 3
    count = int(rng.integers(3, 1 + min(8, 26 // (per_unit * (2 if two_tiers else 1)))))
    reach = float(rng.uniform(0.22, 0.4))
    rise = float(rng.uniform(0.05, 0.18))
    curl = float(rng.uniform(0.0, 0.08))
    thickness = float(rng.uniform(0.007, 0.012))
    bulb_r = float(rng.uniform(0.015, 0.025))
    units_node = asm.node(chandelier, "lamp_unit_group")
    arms, heads, tips = _chandelier_tier(
        asm, units_node, count, 0.0, core_y, reach, rise, curl, thickness
    )
    asm.style.update(arms=count, shades=bool(use_shades), tiers=1)
    if two_tiers:
        # An upper tier of shorter arms, turned half a step: look-alikes, not copies.
        # Its cups, bulbs and shades are the same as the lower tier's (one group each).
        ratio = float(rng.uniform(0.55, 0.75))
        upper, upper_heads, upper_tips = _chandelier_tier(
            asm,
            units_node,
            count,
            np.pi / count,
            core_y + 0.6 * core_r,
            reach * ratio,
            rise * ratio,
            curl * ratio,
            thickness,
        )
        asm.near_miss(
            arms + upper,
            f"upper-tier arms {round(100 * (1 - ratio))}% shorter than lower-tier arms",
        )
        heads, tips = heads + upper_heads, tips + upper_tips
        asm.style["tiers"] = 2
    # Cups, bulbs and shades are compact; each carries the pin that holds it (the
    # cup's spigot down into the arm, the bulb's contact pin down through the cup, the
    # shade's finial rod up from its fitter), which keeps their d_ICP floor low
    # (parts.stem).
    cup = lathe([0.012, 0.03, 0.034], [0.0, 0.025, 0.03], n=16)
    spigot = stem(0.06, 0.005).transformed(translation(0.0, -0.06, 0.0))
    asm.group(heads, "lamp_cover", [cup, spigot], tips)
    bulb = _bulb(bulb_r).transformed(translation(0.0, 0.03, 0.0))
    pin = stem(0.07, 0.2 * bulb_r).transformed(translation(0.0, -0.035, 0.0))
    asm.group(heads, "light_bulb", [bulb, pin], tips)
    if use_shades:
        shade = _shade(0.07, 0.04, 0.09).transformed(translation(0.0, 0.035, 0.0))
        finial = stem(0.1, 0.004).transformed(translation(0.0, 0.1, 0.0))
        asm.group(heads, "lamp_shade", [shade, finial], tips)


def _chandelier_tier(
    asm: Assembly,
    parent: Node,
    count: int,
    phase: float,
    y: float,
    reach: float,
    rise: float,
    curl: float,
    thickness: float,
):
    """One ring of ``count`` lamp units about the y axis.

    The S-shaped arm lies in the +x half-plane and curls sideways (+z), so it is chiral
    and the arms form a pure rotation group.

    Returns
    -------
    arms : list of Node
        The arm leaves.
    heads : list of Node
        The (still empty) ``lamp_head`` node of each unit.
    tips : list of (4, 4) float
        Where each arm ends (the place of its cup and bulb).
    """
    corners = np.array(
        [
            [0.0, y, 0.0],
            [reach * 0.5, y - 0.1, curl],
            [reach, y - 0.05, curl * 0.5],
            [reach, y + rise, 0.0],
        ]
    )
    arm = tube(chaikin(corners, 3), circle_section(thickness, 10))
    turns = [rotation("y", phase + 2 * np.pi * k / count) for k in range(count)]
    units = [asm.node(parent, "lamp_unit") for _ in range(count)]
    heads = [asm.node(unit, "lamp_head") for unit in units]
    arms = asm.group(units, "lamp_arm", arm, turns)
    tips = [compose(turn, translation(reach, y + rise, 0.0)) for turn in turns]
    return arms, heads, tips


def _standing(asm: Assembly, rng, style: str) -> None:
    lamp = asm.node(None, "table_or_floor_lamp")
    base = asm.node(lamp, "lamp_base")
    floor = style == "tripod_floor"
    height = float(rng.uniform(1.3, 1.7) if floor else rng.uniform(0.4, 0.65))
    if floor:
        count = int(rng.choice([3, 3, 4]))
        apex = height * float(rng.uniform(0.35, 0.55))
        spread = float(rng.uniform(0.25, 0.4))
        t = np.linspace(0.0, 1.0, 10)[:, None]
        # A leg from the apex down to a foot at +x; a slight sideways bow makes it chiral.
        foot = np.array([spread, 0.0, 0.0])
        path = (1 - t) * np.array([0.0, apex, 0.0]) + t * foot
        path[:, 2] += 0.03 * np.sin(np.pi * t[:, 0])
        leg = tube(
            path, circle_section(float(rng.uniform(0.01, 0.016)), 12), scales=1.0 - 0.3 * t[:, 0]
        )
        asm.group(
            base, "leg", leg, [rotation("y", 2 * np.pi * k / count + 0.3) for k in range(count)]
        )
        pole_bottom = apex - 0.05
    else:
        base_r = float(rng.uniform(0.07, 0.12))
        base_h = float(rng.uniform(0.03, 0.08))
        feet_h = 0.012
        s = np.linspace(0.0, 1.0, 8)
        asm.part(
            base, "lamp_base_part", lathe(base_r * (1 - 0.35 * s**2), feet_h + base_h * s, n=28)
        )
        count = int(rng.choice([3, 4]))
        foot = lathe([0.012, 0.014, 0.01], [0.0, feet_h * 0.6, feet_h + 0.002], n=12)
        screw = stem(0.045, 0.003)  # up into the base (parts.stem)
        asm.group(
            base,
            "foot",
            [foot, screw],
            [
                compose(
                    rotation("y", 2 * np.pi * k / count + 0.5), translation(base_r * 0.7, 0.0, 0.0)
                )
                for k in range(count)
            ],
        )
        pole_bottom = feet_h + base_h * 0.8
    shade_h = float(rng.uniform(0.14, 0.3) if floor else rng.uniform(0.12, 0.22))
    shade_bottom = height - shade_h
    body = asm.node(lamp, "lamp_body")
    asm.part(
        body, "lamp_pole", lathe([0.012, 0.01], [pole_bottom, shade_bottom + shade_h * 0.3], n=12)
    )
    head = asm.node(asm.node(lamp, "lamp_unit"), "lamp_head")
    bottom_r = float(rng.uniform(0.1, 0.22) if floor else rng.uniform(0.08, 0.15))
    asm.part(
        head,
        "lamp_shade",
        _shade(bottom_r, bottom_r * float(rng.uniform(0.55, 1.0)), shade_h).transformed(
            translation(0.0, shade_bottom, 0.0)
        ),
    )
    asm.part(
        head,
        "light_bulb",
        _bulb(0.03).transformed(translation(0.0, shade_bottom + shade_h * 0.3, 0.0)),
    )
    asm.style["legs" if floor else "feet"] = count
