"""Procedural freeform shapes: organic creatures, vessels, knots, CAD blocks, shells.

Real meshes (scans of animals, CAD models, turned and moulded objects) are smooth,
doubly curved and repeat whole features: the legs of an animal by reflection, the
handles of a vase about its axis, the bosses of a machined block along a row. The
furniture categories are boxes and cylinders and ``Mechanical`` covers gears and
wheels; this category supplies the remaining kinds of patch for training, with
exact ground truth like every other category:

* ``creature``: a noise-displaced, mirror-symmetric organic body with limbs, ears
  and horns swept along curves (a quadruped, or a spider with 6 or 8 legs);
* ``vase``: a thin-walled vessel of revolution with a spline profile, handles swept
  along curves, relief bumps and flutes around the axis;
* ``knot``: a torus knot or twisted ring swept along a closed curve, arms swept
  along random smooth curves and small tori, repeated by rotation;
* ``block``: a filleted or chamfered CAD block with bored bosses in a grid and ribs
  in a row (translation) and mounting lugs (reflection);
* ``shell``: a thin bowl with meridian ribs and feet, or a canopy with stays and
  tips under it (rotation);
* ``superquadric``: superquadric parts of different exponents, tilted and repeated
  by one or two mirrors (reflection, mixed).

Parts of different groups differ in shape, not only in size (d_ICP is scale
normalised); copies are exact rigid or reflected copies of one template. Closed
sweeps and bored bosses are genus-1 surfaces (:func:`_ring_surface`), everything
else is a closed genus-0 surface from :func:`~partsym.datasets.meshes.tube_from_rings`.

Frame: y up, +z the front of a creature. Tree::

    freeform
    ├── creature ── creature_body, creature_head, front_leg_group ── front_leg x2,
    │               hind_leg_group ── hind_leg x2, ear_group ── ear x2,
    │               horn_group ── horn x2?, creature_tail
    │           (or) spider_thorax, spider_abdomen, leg_group ── leg x6|8,
    │               palp_group ── palp x2
    ├── vase ── vase_body, handle_group ── handle x2-4?, bump_group ── bump xN?,
    │           flute_group ── flute xN?
    ├── knot ── knot_core, knot_hub, arm_group ── arm xN, eye_group ── eye xN?
    ├── block ── block_base, boss_group ── boss xN?, rib_group ── rib xN?,
    │            lug_group ── lug x2?
    ├── shell ── shell_body, rib_group ── rib xN, foot_group ── foot xN?
    │        (or) canopy_shell, canopy_shaft, stay_group ── stay xN, tip_group ── tip xN
    └── superquadric ── superquadric_body, side_pod_group ── side_pod x2,
                        corner_pod_group ── corner_pod x4?, superquadric_cap?
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from partsym.datasets.assembly import Assembly
from partsym.datasets.meshes import (
    TriMesh,
    circle_section,
    compose,
    loft_y,
    reflection,
    rotation,
    superellipse_section,
    translation,
    tube_from_rings,
    turns_about_y,
)

__all__ = ["FREEFORM_STYLES", "build_freeform"]

FREEFORM_STYLES = ("creature", "vase", "knot", "block", "shell", "superquadric")


def build_freeform(asm: Assembly, rng: np.random.Generator, style: str | None = None) -> None:
    """Add one freeform shape to ``asm``; parameters are drawn from ``rng``.

    Parameters
    ----------
    asm : Assembly
    rng : numpy.random.Generator
    style : str, optional
        One of :data:`FREEFORM_STYLES`; drawn from ``rng`` when ``None`` (the
        dataset's path; tests name a style to build each one).
    """
    if style is None:
        style = str(rng.choice(FREEFORM_STYLES))
    if style not in _STYLES:
        raise ValueError(f"unknown freeform style {style!r}; known: {', '.join(FREEFORM_STYLES)}")
    asm.style["style"] = style
    _STYLES[style](asm, rng)


# --------------------------------------------------------------------------- curves


def _spline(points: np.ndarray, n: int, closed: bool = False) -> np.ndarray:
    """``n`` points of a uniform Catmull-Rom spline through ``(K, d)`` control points.

    The curve passes through every control point, so a profile or path can be
    placed exactly (a handle ending inside a wall). Open curves start and end at
    the first and last control point; closed ones (``closed=True``) return ``n``
    points without repeating the first.
    """
    points = np.asarray(points, dtype=np.float64)
    if closed:
        ctrl = np.concatenate([points[-1:], points, points[:2]])
        segments = len(points)
    else:
        # Reflected end points give the end segments a natural tangent.
        ctrl = np.concatenate(
            [2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]]
        )
        segments = len(points) - 1
    t = np.linspace(0.0, segments, n, endpoint=not closed)
    i = np.minimum(t.astype(int), segments - 1)
    u = (t - i)[:, None]
    p0, p1, p2, p3 = ctrl[i], ctrl[i + 1], ctrl[i + 2], ctrl[i + 3]
    return 0.5 * (
        2 * p1
        + (p2 - p0) * u
        + (2 * p0 - 5 * p1 + 4 * p2 - p3) * u**2
        + (3 * p1 - p0 - 3 * p2 + p3) * u**3
    )


def _frames(
    path: np.ndarray, closed: bool = False, up: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotation-minimising frames ``(tangent, normal, binormal)``, each ``(m, 3)``.

    Parallel transport of a normal along the path. On a closed path the
    transported normal comes back turned by the path's holonomy; that angle is
    spread evenly over the path so the last ring meets the first without a seam.
    """
    if closed:
        tangents = np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)
    else:
        tangents = np.gradient(path, axis=0)
    tangents = tangents / np.linalg.norm(tangents, axis=1, keepdims=True)
    if up is None:
        up = np.eye(3)[int(np.argmin(np.abs(tangents[0])))]
    normal = np.asarray(up, dtype=np.float64)
    normals = np.empty_like(path)
    for index, tangent in enumerate(tangents):
        normal = normal - np.dot(normal, tangent) * tangent
        normal = normal / np.linalg.norm(normal)
        normals[index] = normal
    binormals = np.cross(tangents, normals)
    if closed:
        back = normals[-1] - np.dot(normals[-1], tangents[0]) * tangents[0]
        back /= np.linalg.norm(back)
        angle = np.arctan2(
            np.dot(np.cross(normals[0], back), tangents[0]), np.dot(normals[0], back)
        )
        turn = -angle * np.arange(len(path)) / len(path)
        c, s = np.cos(turn)[:, None], np.sin(turn)[:, None]
        normals, binormals = c * normals + s * binormals, c * binormals - s * normals
    return tangents, normals, binormals


def _sweep_rings(
    path: np.ndarray,
    section: np.ndarray,
    scales: np.ndarray | float = 1.0,
    twist: float = 0.0,
    closed: bool = False,
    up: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Rings ``(m, k, 3)`` of a section swept along a path, and the path's tangents.

    ``scales`` is per ring, ``(m,)`` or ``(m, 2)`` (per section axis); ``twist`` turns
    the section about the path from the first ring to the last (radians).
    """
    path = np.asarray(path, dtype=np.float64)
    m = len(path)
    scales = np.broadcast_to(
        np.asarray(scales, dtype=np.float64).reshape(-1, 1)
        if np.ndim(scales) <= 1
        else np.asarray(scales),
        (m, 2),
    )
    tangents, normals, binormals = _frames(path, closed, up)
    angles = np.linspace(0.0, twist, m, endpoint=not closed)
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    local = section[None] * scales[:, None, :]
    u = c * local[..., 0] - s * local[..., 1]
    v = s * local[..., 0] + c * local[..., 1]
    rings = path[:, None] + u[..., None] * normals[:, None] + v[..., None] * binormals[:, None]
    return rings, tangents


# --------------------------------------------------------------------------- primitives


def _ring_surface(rings: np.ndarray) -> TriMesh:
    """A closed genus-1 surface: ``(m, k, 3)`` rings stitched cyclically both ways.

    A torus, a tube swept along a closed curve, a washer of revolution. The
    orientation is fixed by the sign of the enclosed volume, as for every primitive.
    """
    m, k, _ = rings.shape
    i = np.arange(m)[:, None]
    j = np.arange(k)[None, :]
    a, an = i * k + j, i * k + (j + 1) % k
    b, bn = ((i + 1) % m) * k + j, ((i + 1) % m) * k + (j + 1) % k
    faces = np.concatenate(
        [np.stack([a, b, bn], -1).reshape(-1, 3), np.stack([a, bn, an], -1).reshape(-1, 3)]
    )
    mesh = TriMesh(rings.reshape(-1, 3), faces)
    if mesh.signed_volume() < 0:
        mesh = TriMesh(mesh.vertices, mesh.faces[:, ::-1].copy())
    return mesh


def _closed_sweep(path: np.ndarray, section: np.ndarray, twist_turns: int = 0) -> TriMesh:
    """A section swept along a closed path (no repeated end point): a genus-1 tube.

    ``twist_turns`` half-turns of the section along the loop; a section symmetric
    under a half-turn (an ellipse) still closes up, and the ring becomes chiral.
    """
    rings, _ = _sweep_rings(path, section, twist=np.pi * twist_turns, closed=True)
    return _ring_surface(rings)


def _capsule(
    path: np.ndarray,
    radii: np.ndarray | float,
    section: np.ndarray | None = None,
    up: np.ndarray | None = None,
    twist: float = 0.0,
    n_cap: int = 4,
) -> TriMesh:
    """A tube along an open path with hemispherical ends (a limb, a handle, a rib).

    Parameters
    ----------
    path : (m, 3) float
    radii : float or (m,) or (m, 2) float
        Section scale per ring.
    section : (k, 2) float, optional
        Unit section; a 10-gon circle by default.
    n_cap : int
        Rings per rounded end, the pole included.
    """
    section = circle_section(1.0, 10) if section is None else section
    rings, tangents = _sweep_rings(path, section, radii, twist=twist, up=up)
    path = np.asarray(path, dtype=np.float64)
    r0 = float(np.mean(np.linalg.norm(rings[0] - path[0], axis=1)))
    r1 = float(np.mean(np.linalg.norm(rings[-1] - path[-1], axis=1)))
    angles = np.linspace(0.0, np.pi / 2, n_cap + 1)[1:-1]
    start = [
        path[0] - tangents[0] * r0 * np.sin(a) + np.cos(a) * (rings[0] - path[0])
        for a in angles[::-1]
    ]
    end = [
        path[-1] + tangents[-1] * r1 * np.sin(a) + np.cos(a) * (rings[-1] - path[-1])
        for a in angles
    ]
    rings = np.concatenate(
        [
            np.asarray(start).reshape(-1, *rings.shape[1:]),
            rings,
            np.asarray(end).reshape(-1, *rings.shape[1:]),
        ]
    )
    return tube_from_rings(
        rings, start_pole=path[0] - tangents[0] * r0, end_pole=path[-1] + tangents[-1] * r1
    )


def _organic_field(
    rng: np.random.Generator, amplitude: float, lumps: int = 0
) -> Callable[[np.ndarray], np.ndarray]:
    """A smooth random radial displacement on unit directions, mirror symmetric in x.

    Low-frequency plane waves of ``(x**2, y, z)`` (smooth at ``x = 0``, unlike
    ``|x|``) plus ``lumps`` Gaussian bumps paired across the ``x = 0`` plane, so a
    body swells like a shoulder or a belly and stays left-right symmetric, as an
    animal's does. Returns ``f(d) -> (n,)`` relative radius change.
    """
    waves = 5
    directions = rng.normal(size=(waves, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    frequency = rng.uniform(1.5, 3.5, size=waves)
    phase = rng.uniform(0.0, 2 * np.pi, size=waves)
    weight = rng.normal(size=waves) / np.sqrt(waves)
    centres = rng.normal(size=(lumps, 3))
    centres /= np.maximum(np.linalg.norm(centres, axis=1, keepdims=True), 1e-9)
    heights = rng.uniform(0.08, 0.2, size=lumps)
    widths = rng.uniform(0.15, 0.35, size=lumps)

    def field(d: np.ndarray) -> np.ndarray:
        folded = np.stack([d[:, 0] ** 2, d[:, 1], d[:, 2]], 1)
        value = amplitude * (np.sin(folded @ directions.T * frequency + phase) @ weight)
        for centre, height, width in zip(centres, heights, widths, strict=True):
            for mirrored in (centre, centre * np.array([-1.0, 1.0, 1.0])):
                value = value + height * np.exp(-(1.0 - d @ mirrored) / width)
        return value

    return field


def _blob(
    axes: tuple[float, float, float],
    field: Callable[[np.ndarray], np.ndarray] | None = None,
    n_lat: int = 20,
    n_lon: int = 28,
) -> TriMesh:
    """An ellipsoid with semi-axes ``axes`` (x, y, z), radially displaced by ``field``.

    The poles are on the z axis (a body's long axis), so the long direction gets
    the finer rings.
    """
    theta = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, n_lon, endpoint=False)
    directions = np.stack(
        [
            np.sin(theta)[:, None] * np.cos(phi)[None],
            np.sin(theta)[:, None] * np.sin(phi)[None],
            np.broadcast_to(np.cos(theta)[:, None], (len(theta), n_lon)),
        ],
        -1,
    )
    poles = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    every = np.concatenate([directions.reshape(-1, 3), poles])
    radius = 1.0 + (field(every) if field is not None else np.zeros(len(every)))
    points = every * radius[:, None] * np.asarray(axes)
    rings = points[:-2].reshape(len(theta), n_lon, 3)
    return tube_from_rings(rings, start_pole=points[-2], end_pole=points[-1])


def _spow(x: np.ndarray, power: float) -> np.ndarray:
    """Signed power ``sign(x) |x|^power``, the superquadric's building block."""
    return np.sign(x) * np.abs(x) ** power


def _superquadric(
    axes: tuple[float, float, float], e1: float, e2: float, n_lat: int = 18, n_lon: int = 28
) -> TriMesh:
    """A superquadric with semi-axes ``axes`` and exponents ``e1`` (latitude), ``e2``.

    Exponents below 1 are boxy, 1 is an ellipsoid, near 2 pinched (an octahedron
    at ``e1 = e2 = 2``). The poles are on the y axis.
    """
    eta = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)[1:-1]
    omega = np.linspace(-np.pi, np.pi, n_lon, endpoint=False)
    ce, se = np.cos(eta)[:, None], np.sin(eta)[:, None]
    a, b, c = axes
    x = a * _spow(ce, e1) * _spow(np.cos(omega)[None], e2)
    z = c * _spow(ce, e1) * _spow(np.sin(omega)[None], e2)
    y = np.broadcast_to(b * _spow(se, e1), x.shape)
    rings = np.stack([x, y, z], -1)
    return tube_from_rings(
        rings, start_pole=np.array([0.0, -b, 0.0]), end_pole=np.array([0.0, b, 0.0])
    )


def _revolve(radii: np.ndarray, heights: np.ndarray, n: int, closed: bool = False) -> TriMesh:
    """Revolve a profile ``(r, y)`` about the y axis.

    Open profiles (``closed=False``) are closed by poles on the axis at the first and
    last height (heights need not increase: a thin shell goes up outside and down
    inside). A closed profile (``closed=True``, a loop in the half-plane ``r > 0``)
    gives a genus-1 solid: a washer, a bored boss.
    """
    circle = circle_section(1.0, n)
    radii = np.asarray(radii, dtype=np.float64)
    heights = np.asarray(heights, dtype=np.float64)
    if closed:
        # Ring i is the profile at azimuth i, so the rings close up around the axis.
        rings = np.stack(
            [
                radii[None] * circle[:, :1],
                np.broadcast_to(heights, (n, len(heights))),
                radii[None] * circle[:, 1:],
            ],
            -1,
        )
        return _ring_surface(rings)
    sections = circle[None] * radii[:, None, None]
    return loft_y(
        sections,
        heights,
        start_pole=np.array([0.0, heights[0], 0.0]),
        end_pole=np.array([0.0, heights[-1], 0.0]),
    )


def _densify(points: np.ndarray, step: float) -> np.ndarray:
    """A closed 2D polygon with every edge split into pieces of at most ``step``."""
    out = []
    for a, b in zip(points, np.roll(points, -1, axis=0), strict=True):
        pieces = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out += [a + (b - a) * t for t in np.arange(pieces) / pieces]
    return np.asarray(out)


def _vessel_profile(
    outer: np.ndarray, thickness: float, floor: float, lip_steps: int = 5
) -> tuple[np.ndarray, np.ndarray]:
    """Profile ``(radii, heights)`` of a thin-walled vessel from its outer profile.

    ``outer`` is ``(m, 2)`` ``(r, y)`` from the foot (``y`` increasing) to the rim. The
    inner wall is the outer one offset by ``thickness`` along the profile's normal
    (an even wall, as a moulded or thrown vessel has), joined to it by a
    half-round lip and ending on a floor ``floor`` above the foot.
    """
    tangent = np.gradient(outer, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([tangent[:, 1], -tangent[:, 0]], 1)  # outward: +r on a vertical wall
    inner = outer - thickness * normal
    keep = (inner[:, 1] > floor) & (inner[:, 0] > 0.2 * thickness)
    inner = inner[keep]
    centre = outer[-1] - 0.5 * thickness * normal[-1]
    angles = np.linspace(0.0, np.pi, lip_steps + 2)[1:-1]
    lip = centre + 0.5 * thickness * (
        np.cos(angles)[:, None] * normal[-1] + np.sin(angles)[:, None] * tangent[-1]
    )
    floor_ring = np.array([[inner[0, 0], floor]])
    profile = np.concatenate([outer, lip, inner[::-1], floor_ring])
    return profile[:, 0], profile[:, 1]


def _along_wall(profile: np.ndarray, offset: np.ndarray | float) -> np.ndarray:
    """A path ``(m, 3)`` in the xy plane, ``offset`` along the outward normal of a profile.

    ``profile`` is ``(m, 2)`` ``(r, y)``; a rib whose centre is offset by part of its
    radius stays on the wall without poking through a thin one.
    """
    tangent = np.gradient(profile, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([tangent[:, 1], -tangent[:, 0]], 1)
    points = profile + np.reshape(offset, (-1, 1)) * normal
    return np.stack([points[:, 0], points[:, 1], np.zeros(len(points))], 1)


def _rounded_rect(
    width: float, depth: float, radius: float, n_corner: int = 4, n_side: int = 4
) -> np.ndarray:
    """``(4 (n_corner + n_side - 1), 2)`` counter-clockwise rounded rectangle.

    Unlike :func:`~partsym.datasets.meshes.rounded_rectangle_section`, straight
    sides get interior points, so a flat face has vertices to carry the
    perturbation; the count does not depend on the sizes, so sections of one
    loft match.
    """
    radius = min(radius, 0.499 * min(width, depth))
    hw, hd = width / 2 - radius, depth / 2 - radius
    corners = ((hw, -hd, -0.5 * np.pi), (hw, hd, 0.0), (-hw, hd, 0.5 * np.pi), (-hw, -hd, np.pi))
    points = []
    for index, (cx, cy, start) in enumerate(corners):
        angle = start + np.linspace(0.0, 0.5 * np.pi, n_corner)
        arc = np.stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)], 1)
        points.append(arc)
        nx, ny, nstart = corners[(index + 1) % 4]
        following = np.array([nx + radius * np.cos(nstart), ny + radius * np.sin(nstart)])
        t = np.linspace(0.0, 1.0, n_side + 1)[1:-1, None]
        points.append(arc[-1] + t * (following - arc[-1]))
    return np.concatenate(points)


def _edge_insets(height: float, edge: float, kind: str, bottom: float) -> list[tuple[float, float]]:
    """``(y, inset)`` rings of a slab with a filleted or chamfered top edge.

    A small chamfer ``bottom`` at the foot; the top edge is a quarter-circle of
    radius ``edge`` (``"fillet"``) or a 45-degree cut of ``edge`` (``"chamfer"``).
    """
    rings = [(0.0, bottom), (bottom, 0.0), (0.5 * height, 0.0)]
    if kind == "fillet":
        rings += [
            (height - edge + edge * np.sin(a), edge * (1 - np.cos(a)))
            for a in np.linspace(0.0, np.pi / 2, 5)
        ]
    else:
        rings += [(height - edge, 0.0), (height, edge)]
    return rings


def _mirrored_pair(placement: np.ndarray, axis: str = "x") -> list[np.ndarray]:
    """A placement and its mirror image in the plane normal to ``axis``."""
    return [placement, compose(reflection(axis), placement)]


# --------------------------------------------------------------------------- creature


def _creature(asm: Assembly, rng) -> None:
    node = asm.node(None, "creature")
    if rng.random() < 0.5:
        asm.style["body"] = "quadruped"
        _quadruped(asm, node, rng)
    else:
        asm.style["body"] = "spider"
        _spider(asm, node, rng)


def _quadruped(asm: Assembly, node, rng) -> None:
    leg = float(rng.uniform(0.25, 0.42))
    # The body is long (z at least twice x), the head compact (z at most 1.5 x), so the
    # two blobs differ in shape, not only in size, once d_ICP normalises the scale.
    bx = float(rng.uniform(0.1, 0.16))
    by, bz = bx * float(rng.uniform(0.9, 1.2)), bx * float(rng.uniform(2.2, 3.0))
    body_y = leg + 0.55 * by
    body = _blob((bx, by, bz), _organic_field(rng, float(rng.uniform(0.05, 0.1)), lumps=3))
    asm.part(node, "creature_body", body.transformed(translation(0.0, body_y, 0.0)))
    # The head: a smaller blob of other proportions, pitched down at the front.
    hx = bx * float(rng.uniform(0.5, 0.65))
    hy, hz = hx * float(rng.uniform(0.85, 1.05)), hx * float(rng.uniform(1.2, 1.5))
    head = _blob((hx, hy, hz), _organic_field(rng, 0.05, lumps=1), n_lat=14, n_lon=20)
    head_at = np.array([0.0, body_y + 0.7 * by, bz + 0.6 * hz])
    pitch = float(rng.uniform(0.3, 0.7))
    head_place = compose(translation(*head_at), rotation("x", pitch))
    asm.part(node, "creature_head", head.transformed(head_place))

    # Legs: the template hangs from the hip at the origin and splays outward (+x), so a
    # left leg is the mirror image of a right one. Front legs are near-straight
    # columns with a knee and a hoof; hind legs are thick-thighed Z-shapes (stifle
    # forward, hock back): different shapes, not only different sizes.
    s = np.linspace(0.0, 1.0, 14)
    splay = float(rng.uniform(0.03, 0.08)) * leg
    front_path = _spline(
        np.array(
            [
                [0, 0, 0],
                [0.3 * splay, -0.45 * leg, 0.03 * leg],
                [0.8 * splay, -0.8 * leg, -0.01 * leg],
                [splay, -leg, 0.02 * leg],
            ]
        ),
        len(s),
    )
    thick = float(rng.uniform(0.24, 0.32)) * bx
    front_radii = thick * np.interp(
        s, [0, 0.3, 0.5, 0.8, 0.93, 1], [1.0, 0.75, 0.8, 0.55, 0.7, 0.75]
    )
    front = _capsule(front_path, front_radii)
    hind_path = _spline(
        np.array(
            [
                [0, 0, 0],
                [0.3 * splay, -0.35 * leg, 0.12 * leg],
                [0.7 * splay, -0.72 * leg, -0.14 * leg],
                [splay, -leg, -0.06 * leg],
            ]
        ),
        len(s),
    )
    hind_radii = thick * np.interp(s, [0, 0.25, 0.5, 0.7, 0.9, 1], [1.9, 1.4, 0.75, 0.6, 0.65, 0.7])
    hind = _capsule(hind_path, hind_radii)
    hip_x = 0.55 * bx
    for name, template, z in (("front_leg", front, 0.6 * bz), ("hind_leg", hind, -0.6 * bz)):
        group = asm.node(node, f"{name}_group")
        asm.group(group, name, template, _mirrored_pair(translation(hip_x, body_y - 0.2 * by, z)))

    # Ears: flat, tapered leaves bent backwards, on the sides of the head.
    ear_len = float(rng.uniform(1.1, 1.6)) * hy
    t = np.linspace(0.0, 1.0, 9)
    ear_path = np.stack([0.8 * ear_len * t, 0.3 * ear_len * t, -0.35 * ear_len * t**2], 1)
    ear_section = superellipse_section(1.0, 0.25, 2.0, 10)
    ear = _capsule(
        ear_path,
        0.35 * ear_len * np.sin(np.pi * (0.15 + 0.7 * t)) + 0.01,
        ear_section,
        up=np.array([0.0, 0.0, 1.0]),
    )
    ear_at = head_place @ np.array([0.7 * hx, 0.55 * hy, -0.3 * hz, 1.0])
    group = asm.node(node, "ear_group")
    asm.group(group, "ear", ear, _mirrored_pair(translation(*ear_at[:3])))
    if rng.random() < 0.5:  # horns: tapered cones curling outward and up, then forward
        horn_len = float(rng.uniform(1.0, 1.8)) * hy
        curl = np.array([[0, 0, 0], [0.5, 0.35, -0.05], [0.85, 0.8, 0.1], [0.8, 1.1, 0.4]])
        horn_radii = 0.12 * horn_len * (1.0 - 0.85 * np.linspace(0.0, 1.0, 14))
        horn = _capsule(_spline(curl * horn_len, 14), horn_radii, n_cap=3)
        horn_at = head_place @ np.array([0.35 * hx, 0.85 * hy, -0.1 * hz, 1.0])
        group = asm.node(node, "horn_group")
        asm.group(group, "horn", horn, _mirrored_pair(translation(*horn_at[:3])))
    tail_len = float(rng.uniform(0.6, 1.2)) * leg
    tail_path = _spline(
        np.array([[0, 0, 0], [0, -0.25, -0.25], [0.05, -0.65, -0.35], [0.08, -1.0, -0.3]])
        * tail_len,
        12,
    )
    tail = _capsule(tail_path, 0.025 * tail_len * np.linspace(1.0, 0.5, 12) + 0.004)
    asm.part(
        node, "creature_tail", tail.transformed(translation(0.0, body_y + 0.4 * by, -0.9 * bz))
    )


def _spider(asm: Assembly, node, rng) -> None:
    height = float(rng.uniform(0.14, 0.22))
    tr = float(rng.uniform(0.08, 0.12))
    # A flat, round thorax and a tall, long abdomen: different proportions.
    thorax = _blob((tr, 0.5 * tr, 1.05 * tr), _organic_field(rng, 0.04), n_lat=14, n_lon=20)
    asm.part(node, "spider_thorax", thorax.transformed(translation(0.0, height, 0.0)))
    ar = tr * float(rng.uniform(1.4, 2.0))
    abdomen = _blob((ar, 0.9 * ar, 1.6 * ar), _organic_field(rng, 0.06, lumps=2))
    asm.part(
        node,
        "spider_abdomen",
        abdomen.transformed(translation(0.0, height + 0.5 * ar, -(1.1 * tr + 1.1 * ar))),
    )
    # A leg: up from the thorax to the knee, then down to the ground (y = -height from
    # its root), bent sideways in z so that a left leg (the mirror image) is no
    # rotated copy of a right one.
    span = float(rng.uniform(2.2, 3.2)) * height
    lift = float(rng.uniform(0.4, 0.8)) * height
    bend = float(rng.uniform(0.08, 0.18)) * span
    leg_path = _spline(
        np.array(
            [
                [0.5 * tr, 0.0, 0.0],
                [0.45 * span, lift, 0.6 * bend],
                [0.8 * span, 0.1 * height, bend],
                [span, -height, 0.7 * bend],
            ]
        ),
        18,
    )
    s = np.linspace(0.0, 1.0, 18)
    leg = _capsule(leg_path, 0.12 * tr * np.interp(s, [0, 0.4, 0.5, 1], [1.0, 0.8, 0.9, 0.35]))
    legs = int(rng.choice([6, 8]))
    angles = np.linspace(-0.9, 0.9, legs // 2) + float(rng.uniform(-0.1, 0.1))
    right = [compose(translation(0.0, height, 0.0), rotation("y", a)) for a in angles]
    group = asm.node(node, "leg_group")
    asm.group(group, "leg", leg, right + [compose(reflection("x"), t) for t in right])
    # Palps: short hooked feelers in front, a mirrored pair.
    palp_path = _spline(
        np.array([[0, 0, 0], [0.3, -0.1, 0.6], [0.35, -0.5, 0.9], [0.2, -0.8, 0.95]]) * 1.2 * tr, 10
    )
    palp = _capsule(palp_path, 0.16 * tr * np.linspace(1.0, 0.45, 10), n_cap=3)
    group = asm.node(node, "palp_group")
    asm.group(group, "palp", palp, _mirrored_pair(translation(0.35 * tr, height, 0.9 * tr)))


# --------------------------------------------------------------------------- vase


def _vase(asm: Assembly, rng) -> None:
    node = asm.node(None, "vase")
    height = float(rng.uniform(0.4, 0.8))
    base = float(rng.uniform(0.05, 0.1))
    belly = float(rng.uniform(0.13, 0.22))
    neck = belly * float(rng.uniform(0.3, 0.55))
    lip = neck * float(rng.uniform(1.1, 1.7))
    belly_at = float(rng.uniform(0.3, 0.55))
    control = np.array(
        [
            [base, 0.0],
            [0.5 * (base + belly), 0.12 * height],
            [belly, belly_at * height],
            [0.5 * (belly + neck), 0.72 * height],
            [neck, 0.87 * height],
            [lip, height],
        ]
    )
    outer = _spline(control, 26)
    radius_at = lambda y: float(np.interp(y, outer[:, 1], outer[:, 0]))  # noqa: E731
    thickness = float(rng.uniform(0.012, 0.02))
    radii, heights = _vessel_profile(outer, thickness, floor=2.0 * thickness)
    asm.part(node, "vase_body", _revolve(radii, heights, n=36))

    features = ["handles", "bumps", "flutes"]
    chosen = [f for f in features if rng.random() < 0.55]
    if not chosen:
        chosen = [features[int(rng.integers(3))]]
    if "bumps" in chosen and "flutes" in chosen:  # one relief per vase
        chosen.remove(str(rng.choice(["bumps", "flutes"])))
    asm.style["features"] = chosen
    if "handles" in chosen:
        # A handle: an elliptic-section loop swept from the neck out and down to the
        # belly, both ends buried in the wall.
        y1, y2 = 0.8 * height, float(rng.uniform(0.4, 0.6)) * height
        reach = float(rng.uniform(0.3, 0.6)) * belly
        r1, r2 = radius_at(y1), radius_at(y2)
        control = np.array(
            [
                [r1 - thickness, y1],
                [r1 + 0.7 * reach, y1 + 0.04 * height],
                [max(r1, r2) + reach, 0.5 * (y1 + y2)],
                [r2 + 0.5 * reach, y2 + 0.02 * height],
                [r2 - thickness, y2],
            ]
        )
        path2d = _spline(control, 20)
        path = np.stack([path2d[:, 0], path2d[:, 1], np.zeros(len(path2d))], 1)
        grip = float(rng.uniform(0.012, 0.02))
        section = superellipse_section(1.0, 1.6, 2.0, 10)
        handle = _capsule(path, grip, section, up=np.array([0.0, 0.0, 1.0]))
        count = int(rng.integers(2, 5))
        group = asm.node(node, "handle_group")
        asm.group(group, "handle", handle, turns_about_y(count))
    if "bumps" in chosen:
        # Relief bumps: flattened domes on the belly, sunk half into the wall and
        # tilted with its slope, a ring of them about the axis.
        y = belly_at * height * float(rng.uniform(0.8, 1.1))
        slope = np.gradient(outer[:, 0], outer[:, 1])
        tilt = float(np.arctan(np.interp(y, outer[:, 1], slope)))
        size = float(rng.uniform(0.15, 0.25)) * belly
        bump = _blob((0.45 * size, size, 0.8 * size), n_lat=10, n_lon=16)
        place = compose(translation(radius_at(y) - 0.1 * size, y, 0.0), rotation("z", tilt))
        count = int(rng.integers(6, 15))
        group = asm.node(node, "bump_group")
        asm.group(group, "bump", bump.transformed(place), turns_about_y(count, np.pi / count))
    if "flutes" in chosen:
        # Flutes: thin ribs following the outer profile from the foot to the neck.
        select = (outer[:, 1] > 0.08 * height) & (outer[:, 1] < 0.8 * height)
        # At most the wall's thickness inward, so a flute never shows inside.
        rib = thickness * float(rng.uniform(0.5, 0.8))
        s = np.linspace(0.0, 1.0, int(select.sum()))
        radii = rib * (0.5 + np.sin(np.pi * s))
        flute = _capsule(
            _along_wall(outer[select], 0.5 * radii), radii, circle_section(1.0, 8), n_cap=3
        )
        count = int(rng.integers(8, 17))
        group = asm.node(node, "flute_group")
        asm.group(group, "flute", flute, turns_about_y(count))


# --------------------------------------------------------------------------- knot


def _knot(asm: Assembly, rng) -> None:
    node = asm.node(None, "knot")
    radius = float(rng.uniform(0.25, 0.38))
    level = float(rng.uniform(0.15, 0.25))
    tube_r = float(rng.uniform(0.022, 0.04))
    phi = np.linspace(0.0, 2 * np.pi, 200, endpoint=False)
    if rng.random() < 0.6:
        # A (p, q) torus knot: p turns about the axis, q around the tube.
        p, q = [(2, 3), (3, 2), (2, 5), (3, 4), (3, 5)][int(rng.integers(5))]
        wobble = float(rng.uniform(0.25, 0.4)) * radius
        ring = radius + wobble * np.cos(q * phi)
        path = np.stack(
            [ring * np.cos(p * phi), level + wobble * np.sin(q * phi), ring * np.sin(p * phi)], 1
        )
        core = _closed_sweep(path, circle_section(tube_r, 12))
        asm.style["core"] = f"torus_knot_{p}_{q}"
    else:
        # A wavy ring with an elliptic section twisted along it.
        waves = int(rng.integers(2, 6))
        path = np.stack(
            [
                radius * np.cos(phi),
                level + 0.15 * radius * np.sin(waves * phi),
                radius * np.sin(phi),
            ],
            1,
        )[::2]
        section = superellipse_section(2.2 * tube_r, 0.8 * tube_r, 2.0, 14)
        core = _closed_sweep(path, section, twist_turns=int(rng.integers(1, 5)))
        asm.style["core"] = "twisted_ring"
    asm.part(node, "knot_core", core)
    # A spindle-shaped hub on the axis (a lathed spline profile).
    hub_r = float(rng.uniform(0.05, 0.08))
    bulges = rng.uniform(0.7, 1.0, size=5) * np.array([0.5, 1.0, 0.6, 0.8, 0.3])
    hub_profile = _spline(np.stack([bulges, [0.0, 0.3, 0.6, 0.85, 1.0]], 1), 14)
    asm.part(
        node, "knot_hub", _revolve(hub_r * hub_profile[:, 0], 2 * level * hub_profile[:, 1], n=24)
    )
    # An arm: a tube along a random smooth curve from the hub out past the core; the
    # random bends make it chiral, so only the rotations map one arm onto another.
    count = int(rng.integers(3, 8))
    reach = radius * float(rng.uniform(1.25, 1.5))
    jitter = rng.uniform(-1.0, 1.0, size=(3, 3)) * np.array([0.08, 0.5, 0.6]) * radius
    control = np.array(
        [
            [0.7 * hub_r, level, 0.0],
            [0.35 * reach, level, 0.0],
            [0.65 * reach, level, 0.0],
            [reach, level, 0.0],
        ]
    )
    control[1:] += jitter
    arm_path = _spline(control, 18)
    arm_r = tube_r * float(rng.uniform(0.35, 0.6))
    arm = _capsule(arm_path, arm_r * (1.3 - 0.5 * np.linspace(0.0, 1.0, 18)))
    group = asm.node(node, "arm_group")
    asm.group(group, "arm", arm, turns_about_y(count))
    if rng.random() < 0.6:
        # An eye at the arm's tip: a small torus, tilted to the arm's end tangent.
        eye_r = float(rng.uniform(2.5, 4.0)) * arm_r
        angle = np.linspace(0.0, 2 * np.pi, 20, endpoint=False)
        tangent = arm_path[-1] - arm_path[-2]
        tangent /= np.linalg.norm(tangent)
        side = np.cross(tangent, [0.0, 1.0, 0.0])
        side /= np.linalg.norm(side)
        up = np.cross(side, tangent)
        centre = arm_path[-1] + tangent * eye_r
        loop = centre + eye_r * (np.cos(angle)[:, None] * tangent + np.sin(angle)[:, None] * up)
        eye = _closed_sweep(loop, circle_section(0.5 * arm_r, 8))
        group = asm.node(node, "eye_group")
        asm.group(group, "eye", eye, turns_about_y(count))


# --------------------------------------------------------------------------- block


def _block(asm: Assembly, rng) -> None:
    node = asm.node(None, "block")
    width, depth = float(rng.uniform(0.45, 0.8)), float(rng.uniform(0.25, 0.45))
    height = float(rng.uniform(0.06, 0.14))
    edge = float(rng.uniform(0.15, 0.35)) * height
    kind = str(rng.choice(["fillet", "chamfer"]))
    corner = edge + float(rng.uniform(0.01, 0.06))
    asm.style["edge"] = kind
    rings = _edge_insets(height, edge, kind, bottom=0.08 * height)
    sections = np.stack(
        [
            _rounded_rect(width - 2 * i, depth - 2 * i, max(corner - i, 0.004), 5, 6)
            for _, i in rings
        ]
    )
    base = loft_y(sections, np.array([y for y, _ in rings]), cap_rings=3)
    asm.part(node, "block_base", base)

    layout = str(rng.choice(["bosses", "ribs", "both"]))
    asm.style["layout"] = layout
    top = height - 0.003  # features sink slightly into the top face
    if layout in ("bosses", "both"):
        # A boss with a bore: a genus-1 solid of revolution, filleted on the outside,
        # chamfered at the bore (a counterbored hole in CAD).
        # With ribs too, bosses take the left half and ribs the right, apart; the
        # boss radius is capped by the grid's pitch so that bosses never touch.
        nx, nz = int(rng.integers(2, 4)), int(rng.integers(1, 3))
        low, high = (-0.4, -0.1) if layout == "both" else (-0.38, 0.38)
        xs = np.linspace(low * width, high * width, nx)
        zs = np.linspace(-0.22 * depth, 0.22 * depth, nz) if nz > 1 else np.zeros(1)
        pitch = min(xs[1] - xs[0], 0.44 * depth if nz > 1 else np.inf)
        r_out = min(float(rng.uniform(0.025, 0.045)), 0.38 * pitch)
        r_bore = r_out * float(rng.uniform(0.35, 0.55))
        h_boss = float(rng.uniform(0.5, 1.2)) * r_out
        fillet, chamfer = 0.3 * min(h_boss, r_out - r_bore), 0.25 * (r_out - r_bore)
        arc = [
            (r_out - fillet + fillet * np.cos(a), h_boss - fillet + fillet * np.sin(a))
            for a in np.linspace(0.0, np.pi / 2, 4)
        ]
        loop = np.array(
            [
                (r_bore, 0.0),
                (r_out, 0.0),
                *arc,
                (r_bore + chamfer, h_boss),
                (r_bore, h_boss - chamfer),
            ]
        )
        loop = _densify(loop, 0.4 * (r_out - r_bore))
        boss = _revolve(loop[:, 0], loop[:, 1], n=24, closed=True)
        group = asm.node(node, "boss_group")
        asm.group(group, "boss", boss, [translation(x, top, z) for x in xs for z in zs])
    if layout in ("ribs", "both"):
        # A rib: a thin wall along z with a rounded top, sloping down at both ends.
        thick = float(rng.uniform(0.008, 0.016))
        rib_h = float(rng.uniform(0.5, 1.0)) * height
        length = depth * float(rng.uniform(0.6, 0.85))
        angle = np.linspace(0.0, np.pi, 7)
        section = np.concatenate(
            [
                [[0.5 * thick, 0.0]],
                np.stack([0.5 * thick * np.cos(angle), 1 + 0.5 * thick * np.sin(angle) / rib_h], 1),
                [[-0.5 * thick, 0.0]],
            ]
        )
        zs = np.array([-0.5, -0.35, -0.15, 0.15, 0.35, 0.5]) * length
        lift = np.interp(np.abs(zs), [0.15 * length, 0.5 * length], [1.0, 0.35]) * rib_h
        rings_xyz = np.stack(
            [
                np.stack(
                    [
                        np.broadcast_to(section[:, 0], (6, len(section))),
                        section[None, :, 1] * lift[:, None],
                        np.broadcast_to(zs[:, None], (6, len(section))),
                    ],
                    -1,
                )
            ]
        )[0]
        rib = tube_from_rings(rings_xyz)
        count = int(rng.integers(3, 7))
        low, high = (0.08, 0.42) if layout == "both" else (-0.38, 0.38)
        xs = np.linspace(low * width + thick, high * width - thick, count)
        group = asm.node(node, "rib_group")
        asm.group(group, "rib", rib, [translation(x, top, 0.0) for x in xs])
    if rng.random() < 0.6:
        # Mounting lugs: a D-shaped tab with a filleted top at each end, mirrored in x
        # (placed off-centre in z, so the pair is a reflection of the layout).
        tab_r = float(rng.uniform(0.3, 0.45)) * depth
        tab_len = float(rng.uniform(0.6, 1.2)) * tab_r
        tab_h = float(rng.uniform(0.3, 0.5)) * height
        z0 = float(rng.uniform(-0.1, 0.1)) * depth
        lug_sections = []
        lug_heights = []
        for y, inset in _edge_insets(tab_h, 0.3 * tab_h, "fillet", bottom=0.05 * tab_h):
            tab_arc = np.linspace(-np.pi / 2, np.pi / 2, 9)
            r = tab_r - inset
            d_shape = np.concatenate(
                [
                    np.stack([tab_len + r * np.cos(tab_arc), r * np.sin(tab_arc)], 1),
                    np.stack([np.full(5, -0.02), np.linspace(r, -r, 5)], 1),
                ]
            )
            lug_sections.append(d_shape)
            lug_heights.append(y)
        lug = loft_y(np.stack(lug_sections), np.array(lug_heights))
        group = asm.node(node, "lug_group")
        asm.group(group, "lug", lug, _mirrored_pair(translation(0.5 * width - 0.01, 0.0, z0)))


# --------------------------------------------------------------------------- shell


def _shell(asm: Assembly, rng) -> None:
    node = asm.node(None, "shell")
    if rng.random() < 0.5:
        asm.style["shell"] = "bowl"
        _bowl(asm, node, rng)
    else:
        asm.style["shell"] = "canopy"
        _canopy(asm, node, rng)


def _bowl(asm: Assembly, node, rng) -> None:
    rim = float(rng.uniform(0.25, 0.4))
    height = rim * float(rng.uniform(0.35, 0.7))
    foot = rim * float(rng.uniform(0.25, 0.45))
    lift = float(rng.uniform(0.02, 0.05)) if rng.random() < 0.5 else 0.0
    flare = float(rng.uniform(0.55, 0.8))
    control = np.array(
        [
            [foot, 0.0],
            [foot + flare * (rim - foot), 0.3 * height],
            [rim * 0.95, 0.75 * height],
            [rim, height],
        ]
    ) + np.array([0.0, lift])
    outer = _spline(control, 24)
    thickness = float(rng.uniform(0.012, 0.02))
    radii, heights = _vessel_profile(outer, thickness, floor=lift + 1.5 * thickness)
    asm.part(node, "shell_body", _revolve(radii, heights, n=40))
    # Meridian ribs on the outside, following the wall from the foot to below the rim.
    rib = thickness * float(rng.uniform(0.5, 0.8))
    select = (outer[:, 1] > lift + 0.1 * height) & (outer[:, 1] < lift + 0.93 * height)
    s = np.linspace(0.0, 1.0, int(select.sum()))
    radii = rib * (0.6 + 0.8 * s)
    path = _along_wall(outer[select], 0.5 * radii)
    ribs = int(rng.integers(5, 13))
    # An S-shaped sideways sweep makes the rib chiral and clearly not a straight rod.
    sweep = float(rng.uniform(0.1, 0.4))
    bent = np.stack([path[:, 0] * np.cos(sweep * s), path[:, 1], path[:, 0] * np.sin(sweep * s)], 1)
    group = asm.node(node, "rib_group")
    asm.group(group, "rib", _capsule(bent, radii, n_cap=3), turns_about_y(ribs))
    if lift > 0:
        # Bun feet under the foot ring: squashed superquadrics.
        feet = int(rng.integers(3, 6))
        size = lift * 0.6
        bun = _superquadric((1.4 * size, size, 1.0 * size), 0.6, 1.0, n_lat=8, n_lon=14)
        group = asm.node(node, "foot_group")
        asm.group(group, "foot", bun.transformed(translation(0.8 * foot, size, 0.0)), turns_about_y(feet))


def _canopy(asm: Assembly, node, rng) -> None:
    rim = float(rng.uniform(0.3, 0.45))
    depth = rim * float(rng.uniform(0.3, 0.55))
    top = float(rng.uniform(0.7, 1.0))
    apex = 0.04
    # The dome's outer profile, from the apex ring down to the rim, built as a vessel
    # standing on its apex and then turned upside down.
    control = np.array(
        [[apex, 0.0], [0.55 * rim, 0.25 * depth], [0.88 * rim, 0.65 * depth], [rim, depth]]
    )
    outer = _spline(control, 22)
    thickness = float(rng.uniform(0.008, 0.014))
    radii, heights = _vessel_profile(outer, thickness, floor=thickness)
    flip = compose(translation(0.0, top, 0.0), reflection("y"))
    asm.part(node, "canopy_shell", _revolve(radii, heights, n=40).transformed(flip))
    shaft_r = float(rng.uniform(0.008, 0.015))
    t = np.linspace(0.0, 1.0, 6)
    asm.part(node, "canopy_shaft", _revolve(np.full(6, shaft_r), t * (top + 0.06), n=14))
    # Stays: curved rods under the dome following its inner surface (turned down at
    # the rim), and a bead at each tip.
    stays = int(rng.integers(6, 11))
    stay_r = float(rng.uniform(0.004, 0.007))
    # Just inside the inner wall (offset along the profile's normal, then flipped).
    path = _along_wall(
        outer[(outer[:, 0] > 0.15 * rim) & (outer[:, 0] < 0.97 * rim)], -(thickness + 1.2 * stay_r)
    )
    path[:, 1] = top - path[:, 1]
    stay = _capsule(path, stay_r, n_cap=3)
    group = asm.node(node, "stay_group")
    asm.group(group, "stay", stay, turns_about_y(stays))
    bead = float(rng.uniform(2.5, 4.0)) * stay_r
    tip = _superquadric(
        (bead, 1.6 * bead, bead), 1.0, float(rng.uniform(0.4, 0.7)), n_lat=8, n_lon=12
    )
    tip_at = np.array([rim + 0.3 * bead, top - depth - 0.5 * thickness, 0.0])
    group = asm.node(node, "tip_group")
    asm.group(group, "tip", tip.transformed(translation(*tip_at)), turns_about_y(stays))


# --------------------------------------------------------------------------- superquadric

# Exponent families: boxy, round, pinched. Each group draws from a different family
# (in latitude or longitude), so the parts differ in shape, not only in proportions.
_EXPONENTS = ((0.25, 0.45), (0.85, 1.15), (1.5, 2.0))


def _superquadric_style(asm: Assembly, rng) -> None:
    node = asm.node(None, "superquadric")
    families = rng.permutation(3)
    # A compact body and elongated, flattened pods: besides the exponents, the
    # proportions differ too.
    bx = float(rng.uniform(0.15, 0.28))
    by, bz = bx * float(rng.uniform(0.7, 0.95)), bx * float(rng.uniform(0.9, 1.2))
    centre = by + 0.05
    e = _EXPONENTS[families[0]]
    body = _superquadric((bx, by, bz), float(rng.uniform(*e)), float(rng.uniform(*e)))
    asm.part(node, "superquadric_body", body.transformed(translation(0.0, centre, 0.0)))

    def pod(family: int, scale: float, thin: tuple[float, float]) -> TriMesh:
        e = _EXPONENTS[family]
        axes = (scale, scale * float(rng.uniform(*thin)), scale * float(rng.uniform(0.45, 0.65)))
        shape = _superquadric(
            axes, float(rng.uniform(*e)), float(rng.uniform(*_EXPONENTS[1 - family % 2]))
        )
        # Tilted about two axes: no mirror plane of its own left in the placement,
        # so the mirrored copy is no rotated one.
        tilt = compose(
            rotation("z", float(rng.uniform(0.2, 0.6))), rotation("y", float(rng.uniform(0.2, 0.5)))
        )
        return shape.transformed(tilt)

    side = float(rng.uniform(0.6, 0.9)) * bx
    group = asm.node(node, "side_pod_group")
    side_pod = pod(int(families[1]), side, (0.25, 0.4))
    asm.group(
        group, "side_pod", side_pod, _mirrored_pair(translation(bx + 0.6 * side, centre, 0.0))
    )
    if rng.random() < 0.75:
        corner = float(rng.uniform(0.25, 0.4)) * bz
        template = pod(int(families[2]), corner, (0.6, 0.8))
        place = translation(0.65 * bx, 0.6 * corner, 0.75 * bz)
        placements = [
            place,
            compose(reflection("x"), place),
            compose(reflection("z"), place),
            compose(reflection("x"), reflection("z"), place),
        ]
        group = asm.node(node, "corner_pod_group")
        asm.group(group, "corner_pod", template, placements)
    if rng.random() < 0.5:
        cap_r = float(rng.uniform(0.3, 0.5)) * min(bx, bz)
        e = _EXPONENTS[families[2]]
        cap = _superquadric((cap_r, 0.4 * cap_r, 0.75 * cap_r), float(rng.uniform(*e)), 1.0)
        asm.part(
            node,
            "superquadric_cap",
            cap.transformed(translation(0.0, centre + by + 0.3 * cap_r, 0.0)),
        )


_STYLES: dict[str, Callable[[Assembly, np.random.Generator], None]] = {
    "creature": _creature,
    "vase": _vase,
    "knot": _knot,
    "block": _block,
    "shell": _shell,
    "superquadric": _superquadric_style,
}
