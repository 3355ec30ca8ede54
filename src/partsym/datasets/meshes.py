"""Closed triangle meshes for the synthetic dataset: primitives and rigid transforms.

Every primitive is built from a sequence of *rings* (closed polygons in 3D) that are
stitched into a tube and closed at both ends by concentric cap rings and a pole, so
each primitive is a single closed, consistently oriented surface. The orientation is
fixed afterwards by the sign of the enclosed volume, so normals always point out.

Transforms are homogeneous ``(4, 4)`` matrices acting on column vectors
(``x' = R x + t``); :meth:`TriMesh.transformed` flips the face winding when the
linear part has a negative determinant, so a reflected copy keeps outward normals.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = [
    "TriMesh",
    "box",
    "circle_section",
    "compose",
    "concatenate",
    "extrude_y",
    "lathe",
    "loft_y",
    "rectangle_section",
    "reflection",
    "rotation",
    "rounded_rectangle_section",
    "superellipse_section",
    "translation",
    "tube",
    "tube_from_rings",
]


@dataclass(frozen=True)
class TriMesh:
    """A triangle mesh.

    Parameters
    ----------
    vertices : (n, 3) float64
        Vertex positions in metres.
    faces : (m, 3) int64
        Vertex indices of each triangle, counter-clockwise seen from outside.
    """

    vertices: np.ndarray
    faces: np.ndarray

    def __post_init__(self) -> None:
        vertices = np.ascontiguousarray(self.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if vertices.ndim != 2 or vertices.shape[1] != 3:
            raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"faces must have shape (m, 3), got {faces.shape}")
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "faces", faces)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    def transformed(self, matrix: np.ndarray) -> TriMesh:
        """The mesh moved by a homogeneous transform.

        Parameters
        ----------
        matrix : (4, 4) float
            ``[[R, t], [0, 1]]``; ``R`` may be any invertible matrix. When
            ``det(R) < 0`` (a reflection) the winding is flipped so normals stay outward.

        Returns
        -------
        TriMesh
        """
        matrix = np.asarray(matrix, dtype=np.float64)
        vertices = self.vertices @ matrix[:3, :3].T + matrix[:3, 3]
        faces = self.faces[:, ::-1] if np.linalg.det(matrix[:3, :3]) < 0 else self.faces
        return TriMesh(vertices, faces.copy())

    def signed_volume(self) -> float:
        """Enclosed volume; positive when the faces are oriented outward."""
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)

    def area(self) -> float:
        a, b, c = (self.vertices[self.faces[:, k]] for k in range(3))
        return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())

    def bounds(self) -> np.ndarray:
        """Axis-aligned bounding box, ``(2, 3)``: minimum corner, maximum corner."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])


def concatenate(meshes: Sequence[TriMesh]) -> TriMesh:
    """One mesh holding all the given meshes (vertex indices shifted)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    vertices = np.concatenate([m.vertices for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)])
    return TriMesh(vertices, faces)


# --------------------------------------------------------------------------- transforms


def translation(x: float, y: float, z: float) -> np.ndarray:
    """``(4, 4)`` translation by ``(x, y, z)``."""
    matrix = np.eye(4)
    matrix[:3, 3] = (x, y, z)
    return matrix


def rotation(axis: str, angle: float) -> np.ndarray:
    """``(4, 4)`` right-handed rotation by ``angle`` radians about ``"x"``, ``"y"`` or ``"z"``.

    About y, a vector at azimuth ``atan2(x, z)`` moves to azimuth ``atan2(x, z) + angle``.
    """
    c, s = np.cos(angle), np.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    matrix = np.eye(4)
    matrix[i, i] = c
    matrix[i, j] = -s
    matrix[j, i] = s
    matrix[j, j] = c
    return matrix


def turns_about_y(count: int, phase: float = 0.0) -> list[np.ndarray]:
    """``count`` rotations about y, evenly spaced from ``phase``: a rotation group's placements."""
    return [rotation("y", phase + 2 * np.pi * k / count) for k in range(count)]


def reflection(axis: str) -> np.ndarray:
    """``(4, 4)`` mirror in the plane through the origin normal to ``axis``."""
    matrix = np.eye(4)
    matrix["xyz".index(axis), "xyz".index(axis)] = -1.0
    return matrix


def compose(*matrices: np.ndarray) -> np.ndarray:
    """Product ``M1 @ M2 @ ...``: the rightmost transform is applied first."""
    result = np.eye(4)
    for matrix in matrices:
        result = result @ matrix
    return result


# --------------------------------------------------------------------------- sections


def circle_section(radius: float, n: int = 16) -> np.ndarray:
    """``(n, 2)`` counter-clockwise circle."""
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)


def superellipse_section(a: float, b: float, exponent: float = 2.0, n: int = 32) -> np.ndarray:
    """``(n, 2)`` counter-clockwise superellipse ``|x/a|^e + |y/b|^e = 1``.

    ``exponent = 2`` is an ellipse; large exponents approach a rectangle with rounded
    corners (a "squircle").
    """
    angle = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    c, s = np.cos(angle), np.sin(angle)
    power = 2.0 / exponent
    return np.stack([a * np.sign(c) * np.abs(c) ** power, b * np.sign(s) * np.abs(s) ** power], 1)


def rectangle_section(width: float, height: float, edge: float = 0.03, max_per_side: int = 16):
    """``(k, 2)`` counter-clockwise rectangle centred at the origin, sides subdivided.

    Parameters
    ----------
    width, height : float
        Side lengths along the first and second coordinate.
    edge : float
        Target edge length; each side gets ``ceil(length / edge)`` segments, at most
        ``max_per_side``.
    """
    nw = int(np.clip(np.ceil(width / edge), 1, max_per_side))
    nh = int(np.clip(np.ceil(height / edge), 1, max_per_side))
    hw, hh = width / 2.0, height / 2.0
    bottom = np.stack([np.linspace(-hw, hw, nw, endpoint=False), np.full(nw, -hh)], 1)
    right = np.stack([np.full(nh, hw), np.linspace(-hh, hh, nh, endpoint=False)], 1)
    top = np.stack([np.linspace(hw, -hw, nw, endpoint=False), np.full(nw, hh)], 1)
    left = np.stack([np.full(nh, -hw), np.linspace(hh, -hh, nh, endpoint=False)], 1)
    return np.concatenate([bottom, right, top, left])


def rounded_rectangle_section(width: float, height: float, radius: float, n_corner: int = 5):
    """``(4 * n_corner, 2)`` counter-clockwise rectangle with circular corners."""
    radius = min(radius, 0.499 * min(width, height))
    hw, hh = width / 2.0 - radius, height / 2.0 - radius
    points = []
    for cx, cy, start in (
        (hw, -hh, -0.5 * np.pi),
        (hw, hh, 0.0),
        (-hw, hh, 0.5 * np.pi),
        (-hw, -hh, np.pi),
    ):
        angle = start + np.linspace(0.0, 0.5 * np.pi, n_corner)
        points.append(np.stack([cx + radius * np.cos(angle), cy + radius * np.sin(angle)], 1))
    return np.concatenate(points)


# --------------------------------------------------------------------------- builders


def tube_from_rings(
    rings: np.ndarray,
    cap_rings: int = 1,
    start_pole: np.ndarray | None = None,
    end_pole: np.ndarray | None = None,
) -> TriMesh:
    """Stitch rings into a closed surface.

    Parameters
    ----------
    rings : (m, k, 3) float
        ``m >= 1`` closed polygons with corresponding vertices; each must be star-shaped
        around the segment from its centroid to its pole (true for convex sections).
    cap_rings : int
        Concentric rings per end cap (``1``: a plain fan); more rings give large flat
        ends (table tops) interior vertices.
    start_pole, end_pole : (3,) float, optional
        Apex of each cap; by default the centroid of the end ring (a flat cap).

    Returns
    -------
    TriMesh
        Closed, outward oriented.
    """
    rings = np.asarray(rings, dtype=np.float64)
    m, k, _ = rings.shape
    first, last = rings[0], rings[-1]
    start_pole = first.mean(axis=0) if start_pole is None else np.asarray(start_pole, float)
    end_pole = last.mean(axis=0) if end_pole is None else np.asarray(end_pole, float)
    # Inner cap rings shrink the end ring toward its pole; putting them into the ring
    # sequence makes the caps part of one tube, so every face is oriented alike.
    fractions = 1.0 - np.arange(1, cap_rings) / cap_rings
    start_inner = [start_pole + f * (first - start_pole) for f in fractions[::-1]]
    end_inner = [end_pole + f * (last - end_pole) for f in fractions]
    sequence = np.concatenate(
        [np.asarray(start_inner).reshape(-1, k, 3), rings, np.asarray(end_inner).reshape(-1, k, 3)]
    )
    n_rings = len(sequence)
    vertices = np.concatenate([sequence.reshape(-1, 3), start_pole[None], end_pole[None]])
    pole0, pole1 = n_rings * k, n_rings * k + 1

    j = np.arange(k)
    jn = (j + 1) % k
    ring = np.arange(n_rings - 1)[:, None]
    a, an = ring * k + j, ring * k + jn
    b, bn = a + k, an + k
    side = np.concatenate(
        [np.stack([a, b, bn], -1).reshape(-1, 3), np.stack([a, bn, an], -1).reshape(-1, 3)]
    )
    cap0 = np.stack([np.full(k, pole0), j, jn], 1)
    last_ring = (n_rings - 1) * k
    cap1 = np.stack([np.full(k, pole1), last_ring + jn, last_ring + j], 1)
    mesh = TriMesh(vertices, np.concatenate([side, cap0, cap1]))
    if mesh.signed_volume() < 0:
        mesh = TriMesh(mesh.vertices, mesh.faces[:, ::-1].copy())
    return mesh


def _frames(path: np.ndarray, up: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Rotation-minimising frames ``(normal, binormal)``, each ``(m, 3)``, along a path."""
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    if up is None:
        up = np.array([0.0, 0.0, 1.0]) if abs(tangents[0, 1]) > 0.9 else np.array([0, 1.0, 0])
    normal = np.asarray(up, dtype=np.float64) - np.dot(up, tangents[0]) * tangents[0]
    normals, binormals = [], []
    for tangent in tangents:
        # Project the previous normal onto the new normal plane (parallel transport).
        normal = normal - np.dot(normal, tangent) * tangent
        normal /= np.linalg.norm(normal)
        normals.append(normal)
        binormals.append(np.cross(tangent, normal))
    return np.asarray(normals), np.asarray(binormals)


def tube(
    path: np.ndarray,
    section: np.ndarray,
    scales: np.ndarray | float = 1.0,
    twist: float = 0.0,
    up: np.ndarray | None = None,
    cap_rings: int = 1,
) -> TriMesh:
    """Sweep a planar section along a 3D path.

    Parameters
    ----------
    path : (m, 3) float
        Centre line, ``m >= 2`` points.
    section : (k, 2) float
        Cross-section in the local (normal, binormal) plane.
    scales : float or (m,) or (m, 2) float
        Per-ring scale of the section (uniform or per local axis).
    twist : float
        Total rotation of the section about the path from first to last ring (radians);
        a non-zero twist makes the part chiral.
    up : (3,) float, optional
        Direction the section's first axis starts from (projected off the tangent).
    """
    path = np.asarray(path, dtype=np.float64)
    m = len(path)
    scales = np.broadcast_to(
        np.asarray(scales, dtype=np.float64).reshape(m, -1)
        if np.ndim(scales)
        else np.full((m, 1), scales),
        (m, 2),
    )
    normals, binormals = _frames(path, up)
    angles = np.linspace(0.0, twist, m)
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    local = section[None] * scales[:, None, :]  # (m, k, 2)
    u = c * local[..., 0] - s * local[..., 1]
    v = s * local[..., 0] + c * local[..., 1]
    rings = (
        path[:, None, :] + u[..., None] * normals[:, None, :] + v[..., None] * binormals[:, None]
    )
    return tube_from_rings(rings, cap_rings=cap_rings)


def loft_y(sections: np.ndarray, heights: np.ndarray, cap_rings: int = 1, **poles) -> TriMesh:
    """Stack horizontal sections: ring ``i`` is ``sections[i]`` in the xz plane at ``heights[i]``.

    Parameters
    ----------
    sections : (m, k, 2) float
        ``(x, z)`` coordinates of each ring.
    heights : (m,) float
        Increasing y of each ring.
    """
    sections = np.asarray(sections, dtype=np.float64)
    heights = np.asarray(heights, dtype=np.float64)
    rings = np.stack(
        [sections[..., 0], np.broadcast_to(heights[:, None], sections.shape[:2]), sections[..., 1]],
        axis=-1,
    )
    return tube_from_rings(rings, cap_rings=cap_rings, **poles)


def extrude_y(section: np.ndarray, y0: float, y1: float, n_rings: int = 2, cap_rings: int = 1):
    """A vertical prism over an ``(k, 2)`` xz section from ``y0`` to ``y1``."""
    heights = np.linspace(y0, y1, max(n_rings, 2))
    return loft_y(np.broadcast_to(section, (len(heights), *section.shape)), heights, cap_rings)


def lathe(radii: npt.ArrayLike, heights: npt.ArrayLike, n: int = 16, closed_ends: bool = False):
    """A surface of revolution about the y axis.

    Parameters
    ----------
    radii, heights : (m,) float
        Profile; ``heights`` increasing.
    n : int
        Segments around the axis.
    closed_ends : bool
        Put the cap poles on the axis one ring-step beyond the ends (rounded ends, as for
        a knob or a bulb) instead of flat caps.
    """
    circle = circle_section(1.0, n)
    radii = np.asarray(radii, dtype=np.float64)
    heights = np.asarray(heights, dtype=np.float64)
    sections = circle[None] * radii[:, None, None]
    start_pole: np.ndarray | None = None
    end_pole: np.ndarray | None = None
    if closed_ends:
        start_pole = np.array([0.0, heights[0] - radii[0] * 0.5, 0.0])
        end_pole = np.array([0.0, heights[-1] + radii[-1] * 0.5, 0.0])
    return loft_y(sections, heights, start_pole=start_pole, end_pole=end_pole)


def box(size: npt.ArrayLike, center: npt.ArrayLike = (0.0, 0.0, 0.0), edge: float = 0.03):
    """An axis-aligned box, subdivided to about ``edge`` metres (at most 16 per side).

    Parameters
    ----------
    size : (3,) float
        Extents along x, y, z.
    center : (3,) float
    """
    size = np.asarray(size, dtype=np.float64)
    long_axis = int(np.argmax(size))
    others = [a for a in (0, 1, 2) if a != long_axis]
    # (others[0], others[1], long_axis) must be a right-handed frame for the section
    # to map without mirroring; the orientation is fixed by volume anyway.
    section = rectangle_section(size[others[0]], size[others[1]], edge)
    n_rings = int(np.clip(np.ceil(size[long_axis] / edge), 1, 16)) + 1
    along = np.linspace(-size[long_axis] / 2, size[long_axis] / 2, n_rings)
    rings = np.zeros((n_rings, len(section), 3))
    rings[..., others[0]] = section[None, :, 0]
    rings[..., others[1]] = section[None, :, 1]
    rings[..., long_axis] = along[:, None]
    mesh = tube_from_rings(rings)
    return TriMesh(mesh.vertices + np.asarray(center, dtype=np.float64), mesh.faces)
