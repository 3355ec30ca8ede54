"""Procedural mechanical parts: gears, fans, spoked wheels and bolted flanges.

The furniture categories are boxes and cylinders; real meshes (CAD parts, scans)
are curved, filleted and repeat small features around an axis. This category
supplies those patches for training, with exact ground truth like every other
category: surfaces of revolution with fillets and chamfers (hubs, rims, tori),
sweeps along curves (spokes, twisted blades), gear teeth, hexagonal bolt heads,
and rotation groups of order 3 to 24. It is not in the default category list of
the benchmark (PartNet has no such category); a training pool names it.

Frame: the part's axis is the y axis. Tree::

    mechanical
    ├── gear ── gear_body, tooth_group ── tooth xN
    ├── fan ── fan_hub, blade_group ── blade xN, fan_ring?
    ├── wheel ── wheel_rim, wheel_hub, spoke_group ── spoke xN
    └── flange ── flange_ring, flange_neck, bolt_group ── bolt xN
"""

from __future__ import annotations

import numpy as np

from partsym.datasets.assembly import Assembly
from partsym.datasets.meshes import (
    TriMesh,
    circle_section,
    compose,
    extrude_y,
    lathe,
    translation,
    tube,
    turns_about_y,
)

__all__ = ["MECHANICAL_STYLES", "build_mechanical"]

MECHANICAL_STYLES = ("gear", "fan", "wheel", "flange")


def build_mechanical(asm: Assembly, rng: np.random.Generator) -> None:
    """Add one mechanical part to ``asm``; parameters are drawn from ``rng``."""
    style = str(rng.choice(MECHANICAL_STYLES))
    asm.style["style"] = style
    {"gear": _gear, "fan": _fan, "wheel": _wheel, "flange": _flange}[style](asm, rng)


def _circle_path(radius: float, height: float, n: int) -> np.ndarray:
    """``(n, 3)`` closed horizontal circle about the y axis at ``y = height`` (first = last)."""
    angle = np.linspace(0.0, 2 * np.pi, n)
    return np.stack([radius * np.cos(angle), np.full_like(angle, height), radius * np.sin(angle)], 1)


def _filleted_profile(r_in: float, r_out: float, y0: float, y1: float, fillet: float, n: int = 4):
    """Profile ``(radii, heights)`` of a disc with a bore and filleted outer edges.

    From the bore's edge at the bottom out to the rim, a quarter-circle fillet of
    radius ``fillet`` at each outer corner, and back in to the bore at the top;
    heights increase along it, as :func:`lathe` needs (the caps close the bore).
    """
    angles = np.linspace(0.0, np.pi / 2, n)
    bottom = [(r_out - fillet + fillet * np.sin(a), y0 + fillet - fillet * np.cos(a)) for a in angles]
    top = [(r_out - fillet + fillet * np.cos(a), y1 - fillet + fillet * np.sin(a)) for a in angles]
    points = [(r_in, y0 - 1e-4)] + bottom + top + [(r_in, y1 + 1e-4)]
    radii, heights = zip(*points, strict=True)
    return np.asarray(radii), np.asarray(heights)


def _hub(asm: Assembly, parent, name: str, r_in: float, r_out: float, y0: float, y1: float,
         fillet: float, n: int = 48) -> None:  # fmt: skip
    radii, heights = _filleted_profile(r_in, r_out, y0, y1, fillet)
    asm.part(parent, name, lathe(radii, heights, n=n))


def _gear(asm: Assembly, rng) -> None:
    gear = asm.node(None, "gear")
    teeth = int(rng.integers(10, 25))
    radius = float(rng.uniform(0.35, 0.5))
    width = float(rng.uniform(0.08, 0.2))
    pitch = 2 * np.pi * radius / teeth
    _hub(asm, gear, "gear_body", radius * float(rng.uniform(0.15, 0.3)), radius, 0.0, width,
         fillet=min(0.2 * width, 0.02))  # fmt: skip
    # An involute-like tooth: a tapered, tip-rounded section in the xz plane, pointing +x.
    depth = pitch * float(rng.uniform(0.7, 1.0))
    root_half, tip_half = 0.28 * pitch, 0.14 * pitch
    flank = np.linspace(0.0, 1.0, 5)
    tip = np.linspace(-np.pi / 2, np.pi / 2, 5)
    lower = np.stack([radius - 0.02 * pitch + flank * depth, -(root_half + (tip_half - root_half) * flank)], 1)
    cap = np.stack([radius + depth + tip_half * 0.5 * np.cos(tip), tip_half * np.sin(tip)], 1)
    upper = lower[::-1] * np.array([1.0, -1.0])
    section = np.vstack([lower, cap[1:-1], upper])
    tooth = extrude_y(section, 0.0, width, n_rings=3)
    group = asm.node(gear, "tooth_group")
    asm.group(group, "tooth", tooth, turns_about_y(teeth))


def _fan(asm: Assembly, rng) -> None:
    fan = asm.node(None, "fan")
    blades = int(rng.integers(3, 10))
    hub_r = float(rng.uniform(0.07, 0.12))
    length = float(rng.uniform(0.3, 0.45))
    hub_h = float(rng.uniform(0.06, 0.1))
    # A domed hub (surface of revolution with a rounded end).
    t = np.linspace(0.0, 1.0, 10)
    asm.part(fan, "fan_hub", lathe(hub_r * np.sqrt(np.clip(1 - t**3, 0.05, 1)), t * hub_h * 1.6,
                                   n=40, closed_ends=True))  # fmt: skip
    # A twisted, tapered blade swept along a gently curved path from the hub outwards.
    s = np.linspace(0.0, 1.0, 12)
    sweep = float(rng.uniform(0.0, 0.15))
    path = np.stack([hub_r * 0.8 + s * length, 0.5 * hub_h + 0.02 * np.sin(np.pi * s),
                     sweep * length * s**2], 1)  # fmt: skip
    chord = float(rng.uniform(0.08, 0.14))
    u = np.linspace(0.0, 2 * np.pi, 14, endpoint=False)
    airfoil = np.stack([0.5 * chord * np.cos(u), 0.06 * chord * np.sin(u) * (1 + 0.6 * np.cos(u))], 1)
    taper = np.stack([1.0 - 0.45 * s, 1.0 - 0.3 * s], 1)
    blade = tube(path, airfoil, scales=taper, twist=float(rng.uniform(0.3, 0.9)),
                 up=np.array([0.0, 0.0, 1.0]))  # fmt: skip
    group = asm.node(fan, "blade_group")
    asm.group(group, "blade", blade, turns_about_y(blades))
    if rng.random() < 0.5:  # a shroud ring: a torus-like tube around the blade tips
        ring_path = _circle_path(hub_r * 0.8 + length + 0.03, 0.5 * hub_h, 73)
        asm.part(fan, "fan_ring", tube(ring_path, circle_section(0.015, 10)))


def _wheel(asm: Assembly, rng) -> None:
    wheel = asm.node(None, "wheel")
    spokes = int(rng.integers(3, 13))
    radius = float(rng.uniform(0.35, 0.5))
    rim_w = float(rng.uniform(0.06, 0.14))
    tire = float(rng.uniform(0.03, 0.07))
    # The rim: a torus with an elliptic section (a tyre), swept around the axis.
    rim_path = _circle_path(radius, 0.5 * rim_w, 97)
    asm.part(wheel, "wheel_rim", tube(rim_path, circle_section(1.0, 16),
                                      scales=np.tile([tire, 0.5 * rim_w], (len(rim_path), 1))))  # fmt: skip
    hub_r = float(rng.uniform(0.05, 0.09))
    _hub(asm, wheel, "wheel_hub", 0.3 * hub_r, hub_r, 0.0, rim_w * 1.3, fillet=0.2 * hub_r)
    # A spoke: a tapered round bar, bent in the plane or straight.
    s = np.linspace(0.0, 1.0, 10)
    bend = float(rng.uniform(-0.08, 0.08))
    path = np.stack([hub_r * 0.9 + s * (radius - hub_r * 0.9 - 0.2 * tire),
                     np.full_like(s, 0.5 * rim_w), bend * np.sin(np.pi * s)], 1)  # fmt: skip
    thickness = float(rng.uniform(0.012, 0.025))
    spoke = tube(path, circle_section(thickness, 10), scales=1.0 - 0.35 * s)
    group = asm.node(wheel, "spoke_group")
    asm.group(group, "spoke", spoke, turns_about_y(spokes))


def _hex_bolt(size: float, height: float) -> TriMesh:
    """A hexagonal bolt head with a chamfered top, standing on ``y = 0``."""
    angle = np.linspace(0.0, 2 * np.pi, 7)[:-1] + np.pi / 6
    hexagon = np.stack([size * np.cos(angle), size * np.sin(angle)], 1)
    return extrude_y(hexagon, 0.0, height, n_rings=3)


def _flange(asm: Assembly, rng) -> None:
    flange = asm.node(None, "flange")
    bolts = int(rng.integers(4, 13))
    radius = float(rng.uniform(0.35, 0.5))
    thickness = float(rng.uniform(0.05, 0.1))
    _hub(asm, flange, "flange_ring", radius * float(rng.uniform(0.35, 0.5)), radius, 0.0,
         thickness, fillet=0.3 * thickness)  # fmt: skip
    neck_r = radius * float(rng.uniform(0.45, 0.6))
    neck_h = float(rng.uniform(0.15, 0.35))
    # A neck that flares into the ring with a concave fillet (a surface of revolution).
    t = np.linspace(0.0, 1.0, 12)
    asm.part(flange, "flange_neck", lathe(neck_r * (1 + 0.35 * (1 - t) ** 3),
                                          thickness + t * neck_h, n=48))  # fmt: skip
    size = float(rng.uniform(0.025, 0.045))
    bolt = _hex_bolt(size, float(rng.uniform(0.6, 1.0)) * size)
    circle_r = 0.5 * (neck_r * 1.35 + radius) + 0.5 * size
    placements = [compose(turn, translation(circle_r, thickness, 0.0)) for turn in turns_about_y(bolts)]
    group = asm.node(flange, "bolt_group")
    asm.group(group, "bolt", bolt, placements)
