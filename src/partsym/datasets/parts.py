"""Part templates shared by the category builders: legs, bars, boards, handles, wheels.

Each template is built in its own canonical frame, documented per function; the
builders place copies with the transforms of :mod:`partsym.datasets.meshes`.
Conventions: metres, y up, +z is the front of a piece of furniture.

Some templates are deliberately *chiral* (no mirror symmetry), so a copy placed by
a reflection is not also a rotated copy: the ``twisted`` leg (a barley twist), and
the arm parts of chairs (see ``chairs.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from partsym.datasets.meshes import (
    TriMesh,
    box,
    circle_section,
    compose,
    extrude_y,
    lathe,
    loft_y,
    rectangle_section,
    reflection,
    rotation,
    rounded_rectangle_section,
    translation,
    tube,
)

__all__ = [
    "ARCH_RISE",
    "HANDLE_STYLES",
    "LEG_STYLES",
    "LegDesign",
    "arched_bar",
    "bar",
    "chaikin",
    "corner_leg_transforms",
    "draw_leg_design",
    "finial",
    "handle_template",
    "leg_template",
    "panel",
    "shaped_apron",
    "split_section_x",
    "stem",
    "turned_spindle",
    "wheel",
]

LEG_STYLES = ("straight", "tapered", "round", "turned", "splayed", "twisted")

#: Rise of an arched stretcher over its length (:func:`arched_bar`). Why it is this
#: large: d_ICP scales every part to its largest extent, so two straight bars of
#: different lengths and thicknesses lie only 0.0005-0.002 apart, below the resampling
#: floor of compact parts; an arch of 12-16 % of the length puts an arched bar
#: 0.005-0.009 away from any straight one (measured with annotate's sampling).
ARCH_RISE = (0.12, 0.16)
HANDLE_STYLES = ("knob", "bar", "bow", "pull")


@dataclass(frozen=True)
class LegDesign:
    """How a shape's legs look; the length is given per leg.

    Attributes
    ----------
    style : str
        One of :data:`LEG_STYLES`.
    thickness : float
        Side (square legs) or diameter (round legs) at the top, metres.
    taper : float
        Bottom size over top size, in ``(0, 1]``.
    splay : float
        Horizontal offset of the foot along the outward diagonal (``splayed``), metres.
    twist : float
        Total twist of the section (``twisted``), radians.
    """

    style: str
    thickness: float
    taper: float = 1.0
    splay: float = 0.0
    twist: float = 0.0


def draw_leg_design(rng: np.random.Generator, style: str, thickness: tuple[float, float]):
    """Draw a :class:`LegDesign` of the given style with a thickness in ``thickness``."""
    size = float(rng.uniform(*thickness))
    if style == "tapered":
        return LegDesign(style, size, taper=float(rng.uniform(0.5, 0.75)))
    if style == "round":
        return LegDesign(style, size, taper=float(rng.uniform(0.65, 1.0)))
    if style == "splayed":
        return LegDesign(
            style, size, taper=float(rng.uniform(0.7, 0.95)), splay=float(rng.uniform(0.03, 0.07))
        )
    if style == "twisted":
        return LegDesign(style, size * 1.1, twist=float(rng.uniform(0.6, 1.2) * np.pi))
    return LegDesign(style, size)


def leg_template(design: LegDesign, length: float) -> TriMesh:
    """A leg whose top is centred at ``(0, length, 0)``, standing on ``y = 0``.

    The foot is below the top, at the origin, except for ``splayed`` legs, whose
    foot is out at ``(splay, 0, splay)``. Asymmetric styles point their *outer* corner
    toward ``+x, +z``: ``tapered`` legs taper on the two inner faces only,
    ``splayed`` legs lean out along the ``(+x, +z)`` diagonal, ``twisted`` legs are
    right-handed barley twists.

    Parameters
    ----------
    design : LegDesign
    length : float
        Height of the leg, metres.
    """
    s = design.thickness
    n_rings = int(np.clip(np.ceil(length / 0.05), 4, 14)) + 1
    t = np.linspace(0.0, 1.0, n_rings)  # 0 at the foot
    heights = t * length
    if design.style == "straight":
        return box((s, length, s), (0.0, length / 2, 0.0), edge=min(0.03, s / 2))
    if design.style == "tapered":
        square = rectangle_section(1.0, 1.0, edge=0.5)  # corners at +-0.5, 8 points
        sizes = design.taper + (1.0 - design.taper) * t  # bottom -> top
        # Keep the outer corner (+s/2, +s/2) fixed: the inner faces move in.
        sections = [(square * w * s) + (0.5 * s * (1 - w)) for w in sizes]
        return loft_y(np.asarray(sections), heights)
    if design.style == "round":
        radii = 0.5 * s * (design.taper + (1.0 - design.taper) * t)
        return lathe(radii, heights, n=16)
    if design.style == "turned":
        return turned_spindle(length, s / 2)
    if design.style == "splayed":
        foot = np.array([design.splay, 0.0, design.splay])
        path = np.outer(1.0 - t, foot) + np.outer(t, [0.0, length, 0.0])
        scales = design.taper + (1.0 - design.taper) * t
        return tube(path[::-1], circle_section(s / 2, 16), scales=scales[::-1])
    if design.style == "twisted":
        section = rounded_rectangle_section(s, 0.72 * s, 0.25 * s, n_corner=3)
        path = np.stack(
            [np.zeros(n_rings * 2), np.linspace(0, length, n_rings * 2), np.zeros(n_rings * 2)], 1
        )
        return tube(path, section, twist=design.twist, up=np.array([1.0, 0.0, 0.0]))
    raise ValueError(f"unknown leg style {design.style!r}")


def corner_leg_transforms(design: LegDesign, corners: npt.ArrayLike) -> list[np.ndarray]:
    """Placements of a leg template at the given corners of a base.

    Symmetric styles are translated; ``tapered`` legs are rotated about their axis so
    the inner faces look inward; ``splayed`` legs are mirrored in x and/or z so the
    foot points outward; ``twisted`` legs are mirrored in x on the left (``x < 0``),
    as furniture makers pair left- and right-handed twists.

    Parameters
    ----------
    design : LegDesign
    corners : (k, 3) float
        Where each template's origin goes: the point on the floor straight below the
        top of the leg (the foot itself for all but splayed legs).

    Returns
    -------
    list of (4, 4) float
    """
    result = []
    for corner in np.asarray(corners, dtype=np.float64):
        sx = 1.0 if corner[0] >= 0 else -1.0
        sz = 1.0 if corner[2] >= 0 else -1.0
        place = translation(*corner)
        if design.style == "tapered":
            # Azimuth atan2(x, z): the template's outer corner sits at 45 degrees.
            angle = np.arctan2(sx, sz) - np.arctan2(1.0, 1.0)
            result.append(compose(place, rotation("y", angle)))
        elif design.style == "splayed":
            mirror = np.diag([sx, 1.0, sz, 1.0])
            result.append(compose(place, mirror))
        elif design.style == "twisted" and sx < 0:
            result.append(compose(place, reflection("x")))
        else:
            result.append(place)
    return result


def turned_spindle(length: float, radius: float, n: int = 12) -> TriMesh:
    """A lathe-turned spindle on the origin up to ``y = length``: beads and a waist."""
    t = np.linspace(0.0, 1.0, 17)
    profile = 0.72 + 0.28 * np.cos(2 * np.pi * t) ** 2  # beads at both ends and middle
    profile[[0, -1]] = 0.85
    return lathe(radius * profile, t * length, n=n)


def stem(length: float, radius: float, n: int = 8) -> TriMesh:
    """A thin round pin from the origin up to ``y = length``: a dowel, a bolt, a caster's stem.

    Compact parts (bun feet, glides, knobs, caster wheels, lamp cups and bulbs) carry
    one where real ones are fixed by a pin; it hides in the part it joins. It also
    gives the part a long axis, and that matters for the d_ICP ground truth: d_ICP
    normalises a part by its largest extent, its resampling floor (two samplings of one
    part) grows with the part's *normalised* area, and a bare compact body covers a
    large one (floor 0.005-0.007 for a bun foot or a wheel, against 0.001 for a leg),
    which would force δ_sym above the distance of thin parts of different templates.
    A pin about twice the body's radius long brings the floor to 0.001-0.002.
    """
    return lathe([radius, radius], [0.0, length], n=n)


def finial(radius: float, n: int = 12) -> TriMesh:
    """A turned finial from ``y = 0`` up: a neck under a ball of ``radius``, on a post's top.

    A bed's square posts carry one. Why: a square post and a long side rail are both
    slender boards once d_ICP has scaled them to their largest extent, and lie
    0.0009-0.0016 apart; with the ball at one end they lie 0.0018-0.0045 apart
    (measured on three draws), which the separation check's re-draws can work with.
    """
    t = np.linspace(0.0, 1.0, 9)
    radii = radius * np.array([0.55, 0.45, 0.6, 0.9, 1.0, 0.95, 0.75, 0.45, 0.2])
    return lathe(radii, t * 2.4 * radius, n=n, closed_ends=True)


def bar(length: float, size: float, round_section: bool, n: int = 12) -> TriMesh:
    """A straight bar along x, centred at the origin.

    Parameters
    ----------
    length : float
    size : float
        Diameter (round) or side (square).
    round_section : bool
    """
    if round_section:
        path = np.stack([np.linspace(-length / 2, length / 2, 6), np.zeros(6), np.zeros(6)], 1)
        return tube(path, circle_section(size / 2, n))
    return box((length, size, size), edge=min(0.03, size))


def arched_bar(
    length: float, size: float, rise: float, round_section: bool, n: int = 12
) -> TriMesh:
    """A bar along x arched upward (``+y``) by ``rise`` at its middle; its ends at the origin's height.

    An arched stretcher, as in Queen Anne and William and Mary furniture; see
    :data:`ARCH_RISE` for why the arch is pronounced.

    Parameters
    ----------
    length : float
        Distance between the ends, metres.
    size : float
        Diameter (round) or side (square) of the section.
    rise : float
        Height of the middle above the ends, metres.
    round_section : bool
    """
    x = np.linspace(-length / 2, length / 2, 17)
    path = np.stack([x, rise * (1 - (2 * x / length) ** 2), np.zeros_like(x)], 1)
    section = (
        circle_section(size / 2, n) if round_section else rectangle_section(size, size, edge=size)
    )
    return tube(path, section, up=np.array([0.0, 1.0, 0.0]))


def shaped_apron(length: float, height: float, thickness: float, cut: float) -> TriMesh:
    """An apron board along x whose lower edge is cut in an arch, centred at the origin.

    The top edge is straight at ``y = height / 2``; the bottom edge rises from
    ``-height / 2`` at the ends by ``cut`` at the middle (a shaped apron). The cut keeps
    a shaped apron clearly apart in d_ICP from straight aprons and rails of other lengths.

    Parameters
    ----------
    length, height, thickness : float
        Along x, y and z, metres.
    cut : float
        Depth of the arch at the middle, below ``height``.
    """
    x = np.linspace(-length / 2, length / 2, 17)
    bottom = -height / 2 + cut * (1 - (2 * x / length) ** 2)
    path = np.stack([x, (height / 2 + bottom) / 2, np.zeros_like(x)], 1)
    section = rectangle_section(1.0, thickness, edge=0.25)  # first axis: y, scaled per ring
    scales = np.stack([height / 2 - bottom, np.ones_like(x)], 1)
    return tube(path, section, scales=scales, up=np.array([0.0, 1.0, 0.0]))


def panel(width: float, height: float, thickness: float, corner: float = 0.0) -> TriMesh:
    """A board in the xy plane, centred at the origin, ``thickness`` along z.

    Parameters
    ----------
    corner : float
        Radius of the rounded corners; 0 gives a subdivided rectangle.
    """
    if corner > 0:
        section = rounded_rectangle_section(width, height, corner, n_corner=5)
        board = extrude_y(section, -thickness / 2, thickness / 2, cap_rings=3)
        # Rotating about x maps the section plane (xz) to xy and y to z.
        return board.transformed(rotation("x", np.pi / 2))
    return box((width, height, thickness), edge=0.04)


def split_section_x(section: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut a convex counter-clockwise ``(k, 2)`` polygon at ``x = 0``.

    Returns
    -------
    left, right : (k_l, 2), (k_r, 2) float
        The parts with ``x <= 0`` and ``x >= 0``, both convex and counter-clockwise.
    """

    def clip(points: np.ndarray, sign: float) -> np.ndarray:
        out = []
        for p, q in zip(points, np.roll(points, -1, axis=0), strict=True):
            p_in, q_in = sign * p[0] >= 0, sign * q[0] >= 0
            if p_in:
                out.append(p)
            if p_in != q_in:
                f = p[0] / (p[0] - q[0])
                out.append(p + f * (q - p))
        return np.asarray(out)

    return clip(section, -1.0), clip(section, 1.0)


def wheel(radius: float, width: float, n: int = 14) -> TriMesh:
    """A caster wheel: a short cylinder with its axle along z, centred at the origin."""
    half = width / 2
    t = np.linspace(-half, half, 4)
    radii = radius * np.sqrt(1.0 - 0.5 * (t / half) ** 2)  # rounded tread
    spun = lathe(radii, t, n=n)
    return spun.transformed(rotation("x", np.pi / 2))


def chaikin(points: np.ndarray, iterations: int = 2) -> np.ndarray:
    """Chaikin corner cutting of an open polyline, ``(m, 3) -> (~2^i m, 3)``; ends kept."""
    for _ in range(iterations):
        p, q = points[:-1], points[1:]
        cut = np.stack([0.75 * p + 0.25 * q, 0.25 * p + 0.75 * q], axis=1).reshape(-1, 3)
        points = np.concatenate([points[:1], cut, points[-1:]])
    return points


def handle_template(style: str, width: float) -> list[TriMesh]:
    """A handle on a front face: base at ``z = 0``, sticking out toward ``+z``, along x.

    Parameters
    ----------
    style : str
        ``"knob"`` (a turned knob and its screw: two objs), ``"bar"`` (a bar on two posts: three objs, as
        PartNet often splits a handle), ``"bow"`` (an arched pull), ``"pull"`` (a
        flat edge pull).
    width : float
        Overall width along x, metres (a knob's diameter is a third of it).

    Returns
    -------
    list of TriMesh
        The handle's pieces (one obj each).
    """
    to_front = rotation("x", np.pi / 2)  # the lathe axis y becomes z
    if style == "knob":
        r = width / 6
        t = np.linspace(0.0, 1.0, 7)
        radii = r * np.array([0.45, 0.4, 0.45, 0.8, 1.0, 0.95, 0.6])
        knob = lathe(radii, t * 2.2 * r, n=14, closed_ends=True).transformed(to_front)
        # The screw that holds it, back through the front (see stem()).
        screw = stem(3.0 * r, 0.15 * r).transformed(rotation("x", -np.pi / 2))
        return [knob, screw]
    if style == "bar":
        post_length, thickness = 0.028, 0.011
        posts = [
            lathe([thickness / 2] * 2, [0.0, post_length], n=10).transformed(
                compose(translation(x, 0.0, 0.0), to_front)
            )
            for x in (-0.4 * width, 0.4 * width)
        ]
        rod = bar(width, thickness * 1.1, round_section=True, n=10).transformed(
            translation(0.0, 0.0, post_length)
        )
        return [rod, *posts]
    if style == "bow":
        angle = np.linspace(0.0, np.pi, 15)
        path = np.stack(
            [
                -0.5 * width * np.cos(angle),
                np.zeros_like(angle),
                0.32 * width * np.sin(angle) - 0.004,
            ],
            1,
        )
        section = rounded_rectangle_section(0.012, 0.008, 0.003, n_corner=3)
        return [tube(path, section, up=np.array([0.0, 1.0, 0.0]))]
    if style == "pull":
        # an edge pull: a plate on the front and a lip standing out from its top edge
        # (an L section: a flat lip alone looked like a flat drawer front once normalised)
        plate = box((width, 0.03, 0.004), (0.0, 0.0, 0.002), edge=0.02)
        lip = box((width, 0.004, 0.025), (0.0, 0.013, 0.004 + 0.0125), edge=0.02)
        return [plate, lip]
    raise ValueError(f"unknown handle style {style!r}")
