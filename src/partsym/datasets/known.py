"""Known answers: meshes whose partial symmetries are exact by construction.

Eight builders, each returning a :class:`KnownCase` -- a cleaned
:class:`~partsym.io.mesh.Shape`, the symmetries a perfect detector should report
(:class:`ExpectedSymmetry`: a per-face piece label and the transform of piece 0
onto every piece) and the :class:`Criterion` a detection must meet
(:mod:`partsym.bench.known` scores a detection against it;
``benchmarks/bench_detect.py --known`` runs them all):

============  ==========================================  ==========================
case          expected symmetry                           pass when (best symmetry)
============  ==========================================  ==========================
cube          6 faces (the rotations of a cube)           6 regions, each >= 90 % of its face
table         4 legs (the top meets each differently)     4 regions, mean IoU >= 0.5
gear          n sectors: tooth + 1/n of the body (C_n)    n regions, mean IoU >= 0.5
bracket       2 mirror halves of a U bracket              2 regions, mean IoU >= 0.5
scaled_pair   a turned leg and a copy 1.6 times larger    2 regions, mean IoU >= 0.5
fence         k bays: a picket and its stretch of rail    k regions, mean IoU >= 0.5
row           k angle brackets 0.5 apart (translations)   k regions, mean IoU >= 0.5
scene018      4 x 4 objects: 4 symmetries of 4 copies     each 4 regions, mean IoU >= 0.5
============  ==========================================  ==========================

and :func:`blob`, a lumpy shape without symmetry (passes when nothing is detected).

**Pieces are maximal copies**, what region growing should reach, not only the
salient part. Where the whole shape is symmetric, growing from the copies keeps
them copies until they meet, at the bisector between neighbours (each point goes
to the nearest region), so the pieces are those cells: the cube's faces, the
gear's sectors cut half-way between teeth, the fence's bays cut half-way between
pickets and the bracket's halves cut at its mirror plane. Scoring the gear's
teeth alone would fail a detector that grows correctly. Where something breaks
the symmetry -- the table top overhangs the legs by different amounts on each
side, the scaled pair, the row's brackets and scene018's objects are separate
components -- the pieces are the parts.

**Construction**: every case builds piece 0 once and places the other pieces by
the transforms it records, so the pieces are congruent to rounding; faces are
grid-subdivided to about ``cell`` (in the mesh's units; every shape is about 2
across) so that a piece is many triangles and sampling covers it evenly. All
builders are deterministic. Faces never straddle two pieces, and cleaning
(:func:`~partsym.io.mesh.shape_from_arrays`) must keep every face in order, or the
labels would no longer index the shape's faces: a builder raises if it does not.
``face_part`` holds the semantic part of every face (``part_names``), so
``cloud.part`` is meaningful too.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh

from partsym.datasets.meshes import compose, reflection, rotation, translation
from partsym.io.mesh import Shape, shape_from_arrays

__all__ = [
    "CASES",
    "Criterion",
    "ExpectedSymmetry",
    "KnownCase",
    "blob",
    "bracket",
    "cube",
    "fence",
    "gear",
    "known_case",
    "known_cases",
    "row",
    "scaled_pair",
    "scene018",
    "table",
]

#: A piece must be covered this much (cube: "each covering >= 90 % of its face").
CUBE_COVERAGE = 0.9
#: Mean IoU of the matched pieces for the other cases. 0.5 is the usual matching bar
#: (PASCAL VOC; ``split_cover_iou`` and the recall's purity here): above it a region
#: overlaps one piece more than everything else together, so the one-to-one matching
#: is unambiguous, while a region may still run a little past its piece (a table leg
#: that grows onto the underside of the top, a coarse growing step).
MEAN_IOU = 0.5


# --------------------------------------------------------------------- the records
@dataclass(frozen=True)
class Criterion:
    """When the best-matching detected symmetry counts as finding an expected one.

    Attributes
    ----------
    exact_count : bool
        The symmetry must have exactly as many regions as there are pieces.
    min_coverage : float
        Every piece's coverage (fraction of it inside its matched region) at least this.
    min_mean_iou : float
        The mean over pieces of the matched IoU (0 for an unmatched piece) at least this.
    name_group : bool
        The matched symmetry's group must be named as the expected one's ``kind``
        (:func:`partsym.detect.groups.identify_group`).
    ranked_first : bool
        The expected symmetries must be matched by the first-ranked ones (with
        ``E`` expected, each by one of the first ``E`` reported).
    at_most : int or None
        At most this many symmetries may be reported, likenesses ranked last not
        counted (a cube: one).
    """

    exact_count: bool = True
    min_coverage: float = 0.0
    min_mean_iou: float = 0.0
    name_group: bool = True
    ranked_first: bool = True
    at_most: int | None = None

    def check(self, n_regions: int, iou: np.ndarray, coverage: np.ndarray) -> bool:
        """Whether a match passes.

        Parameters
        ----------
        n_regions : int
            Regions of the detected symmetry.
        iou, coverage : (P,) float
            Per piece, 0 where no region was matched to it.
        """
        iou = np.asarray(iou, dtype=np.float64)
        coverage = np.asarray(coverage, dtype=np.float64)
        if iou.shape != coverage.shape or iou.ndim != 1 or not len(iou):
            raise ValueError(
                f"iou and coverage must be (P,) with P > 0, got {iou.shape}, {coverage.shape}"
            )
        if self.exact_count and n_regions != len(iou):
            return False
        return bool(coverage.min() >= self.min_coverage and iou.mean() >= self.min_mean_iou)

    def describe(self, n_pieces: int) -> str:
        """One line, e.g. ``6 regions, each coverage >= 0.90``."""
        words = [
            f"{n_pieces} regions"
            if self.exact_count
            else f"any number of regions for {n_pieces} pieces"
        ]
        if self.min_coverage > 0:
            words.append(f"each coverage >= {self.min_coverage:.2f}")
        if self.min_mean_iou > 0:
            words.append(f"mean IoU >= {self.min_mean_iou:.2f}")
        return ", ".join(words)


@dataclass(frozen=True)
class ExpectedSymmetry:
    """One symmetry a perfect detection reports, as pieces of the shape's faces.

    Attributes
    ----------
    name : str
        What the pieces are ("faces", "legs", ...).
    kind : str
        The group's name as :func:`partsym.detect.groups.identify_group` gives it
        ("dihedral D8", "translation", ...): scored where the criterion's
        ``name_group`` is set.
    labels : (f,) int64
        Piece of every face of the case's shape, ``-1`` for faces in no piece.
    transforms : (P, 4, 4) float64
        Piece 0 onto piece ``j`` in mesh coordinates (``x_j = T_j @ [x_0, 1]``);
        ``transforms[0]`` is the identity.
    """

    name: str
    kind: str
    labels: np.ndarray
    transforms: np.ndarray

    def __post_init__(self) -> None:
        labels = np.asarray(self.labels, dtype=np.int64)
        transforms = np.asarray(self.transforms, dtype=np.float64)
        if labels.ndim != 1 or labels.min() < -1:
            raise ValueError("labels must be (f,) integers >= -1")
        n = int(labels.max()) + 1
        if n < 2 or set(np.unique(labels[labels >= 0])) != set(range(n)):
            raise ValueError(
                f"pieces must be numbered 0 .. P-1 with P >= 2, got {np.unique(labels)}"
            )
        if transforms.shape != (n, 4, 4):
            raise ValueError(f"transforms must be ({n}, 4, 4), got {transforms.shape}")
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "transforms", transforms)

    @property
    def n_pieces(self) -> int:
        return int(self.labels.max()) + 1

    @property
    def pieces(self) -> list[np.ndarray]:
        """Sorted face indices of each piece."""
        return [np.flatnonzero(self.labels == j) for j in range(self.n_pieces)]


@dataclass
class KnownCase:
    """A mesh with exact symmetries, what a detection should find, and when it passes.

    Attributes
    ----------
    name : str
    description : str
        One line.
    shape : Shape
        Cleaned; ``face_part`` holds the semantic part per face.
    symmetries : list of ExpectedSymmetry
        Each with labels over ``shape.faces``; empty for a shape without
        symmetry, which passes when nothing is detected.
    criterion : Criterion
        Applied to every expected symmetry.
    """

    name: str
    description: str
    shape: Shape
    symmetries: list[ExpectedSymmetry]
    criterion: Criterion = field(default_factory=Criterion)

    @property
    def mesh(self) -> trimesh.Trimesh:
        """The shape as a trimesh (not processed: faces keep their order)."""
        return trimesh.Trimesh(self.shape.vertices, self.faces, process=False)

    @property
    def faces(self) -> np.ndarray:
        """``(f, 3)`` the shape's triangles (a known case is always a mesh)."""
        if self.shape.faces is None:
            raise ValueError(f"known case {self.name} has no faces")
        return self.shape.faces

    @property
    def face_areas(self) -> np.ndarray:
        """``(f,)`` area of every face."""
        tri = self.shape.vertices[self.faces]
        return 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)


# ------------------------------------------------------------------ mesh helpers
def _cells(length: float, cell: float) -> int:
    return max(1, int(np.ceil(length / cell - 1e-9)))


def _grid(origin, u, v, nu: int, nv: int) -> trimesh.Trimesh:
    """A parallelogram ``origin + a u + b v`` (a, b in [0, 1]) as ``nu x nv`` cells, normal ``u x v``."""
    origin, u, v = (np.asarray(x, dtype=np.float64) for x in (origin, u, v))
    a, b = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
    vertices = origin + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    index = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
    p, q = index[:-1, :-1].ravel(), index[1:, :-1].ravel()
    r, s = index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([p, q, r], 1), np.stack([p, r, s], 1)])
    return trimesh.Trimesh(vertices, faces, process=False)


def _rectangle(axis: int, value: float, outward: int, lo, hi, cell: float) -> trimesh.Trimesh:
    """An axis-aligned rectangle in the plane ``x[axis] = value``, normal ``outward * e_axis``.

    ``lo``, ``hi``: its ranges on the two other axes, in cyclic order (``axis + 1``,
    ``axis + 2``), so that ``e_{axis+1} x e_{axis+2} = e_axis``.
    """
    b, c = (axis + 1) % 3, (axis + 2) % 3
    origin = np.zeros(3)
    origin[axis], origin[b], origin[c] = value, lo[0], lo[1]
    u, v = np.zeros(3), np.zeros(3)
    u[b], v[c] = hi[0] - lo[0], hi[1] - lo[1]
    nu, nv = _cells(hi[0] - lo[0], cell), _cells(hi[1] - lo[1], cell)
    return _grid(origin, u, v, nu, nv) if outward > 0 else _grid(origin, v, u, nv, nu)


def _box(lo, hi, cell: float, *, open_sides: Sequence[str] = ()) -> trimesh.Trimesh:
    """An axis-aligned box, outward, with the sides named in ``open_sides`` ("+z", ...) left out."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    sides = []
    for axis in range(3):
        b, c = (axis + 1) % 3, (axis + 2) % 3
        span = ((lo[b], lo[c]), (hi[b], hi[c]))
        for sign, value in ((-1, lo[axis]), (1, hi[axis])):
            if f"{'-+'[sign > 0]}{'xyz'[axis]}" not in open_sides:
                sides.append(_rectangle(axis, value, sign, *span, cell))
    return _join(sides)


def _join(meshes: Sequence[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Concatenate, keeping every face in order (no merging: that is the Shape's cleaning)."""
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    vertices = np.concatenate([m.vertices for m in meshes])
    faces = np.concatenate([m.faces + o for m, o in zip(meshes, offsets, strict=True)])
    return trimesh.Trimesh(vertices, faces, process=False)


def _moved(mesh: trimesh.Trimesh, matrix: np.ndarray) -> trimesh.Trimesh:
    """A copy moved by a 4 x 4 transform; a reflection flips the winding, keeping normals outward."""
    moved = trimesh.Trimesh(mesh.vertices.copy(), mesh.faces.copy(), process=False)
    moved.apply_transform(matrix)
    return moved


def _blocks(breaks: Sequence[Sequence[float]], filled: np.ndarray, cell: float) -> trimesh.Trimesh:
    """The union of the cells ``filled[i, j, k]`` of a rectilinear grid, outward.

    ``breaks``: the grid's planes on x, y and z (increasing); cell ``(i, j, k)`` is
    the box between consecutive ones. Only the sides between a filled cell and an
    empty one (or the outside) are kept, each subdivided per interval of the
    breaks, so neighbouring sides share their edges' vertices and the solid is
    closed. Two cells that meet along an edge only would make it non-manifold: the
    caller avoids them.
    """
    planes = [np.asarray(b, dtype=np.float64) for b in breaks]
    filled = np.asarray(filled, dtype=bool)
    if filled.shape != tuple(len(b) - 1 for b in planes):
        raise ValueError(f"filled {filled.shape} does not match the breaks")
    padded = np.pad(filled, 1)
    sides = []
    for index in np.argwhere(filled):
        for axis in range(3):
            b, c = (axis + 1) % 3, (axis + 2) % 3
            lo = (planes[b][index[b]], planes[c][index[c]])
            hi = (planes[b][index[b] + 1], planes[c][index[c] + 1])
            for sign in (-1, 1):
                neighbour = index + 1  # in the padded grid
                neighbour[axis] += sign
                if not padded[tuple(neighbour)]:
                    value = planes[axis][index[axis] + (sign > 0)]
                    sides.append(_rectangle(axis, value, sign, lo, hi, cell))
    return _join(sides)


def _cylinder(radius: float, height: float, cell: float) -> trimesh.Trimesh:
    """A closed cylinder about z, centred on the origin, its caps and wall in rings of about ``cell``."""
    caps = np.linspace(0.0, radius, _cells(radius, cell) + 1)
    wall = np.linspace(-height / 2, height / 2, _cells(height, cell) + 1)
    profile = np.concatenate(
        [
            np.column_stack([caps, np.full(len(caps), -height / 2)]),
            np.column_stack([np.full(len(wall) - 2, radius), wall[1:-1]]),
            np.column_stack([caps[::-1], np.full(len(caps), height / 2)]),
        ]
    )
    solid = trimesh.creation.revolve(profile, sections=max(8, _cells(2 * np.pi * radius, cell)))
    if solid.volume < 0:  # revolve's winding follows the profile's direction
        solid.invert()
    return trimesh.Trimesh(solid.vertices, solid.faces, process=False)


def _scaling(factor: float) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] *= factor
    return matrix


class _Assembly:
    """Faces of a case as they are added: the mesh, a semantic part and a piece per face."""

    def __init__(self) -> None:
        self.meshes: list[trimesh.Trimesh] = []
        self.part: list[np.ndarray] = []
        self.piece: list[np.ndarray] = []
        self.symmetry: list[np.ndarray] = []
        self.part_names: list[str] = []

    def add(self, mesh: trimesh.Trimesh, part: str, piece: int = -1, symmetry: int = 0) -> None:
        """Append ``mesh``'s faces as ``piece`` of expected symmetry ``symmetry`` (-1: in none)."""
        if part not in self.part_names:
            self.part_names.append(part)
        self.meshes.append(mesh)
        self.part.append(np.full(len(mesh.faces), self.part_names.index(part), dtype=np.int32))
        self.piece.append(np.full(len(mesh.faces), piece, dtype=np.int64))
        self.symmetry.append(np.full(len(mesh.faces), symmetry, dtype=np.int64))

    def case(self, name: str, description: str, symmetry: str, kind: str,
             transforms: Sequence[np.ndarray], criterion: Criterion) -> KnownCase:  # fmt: skip
        """A case of one expected symmetry (the pieces added as symmetry 0)."""
        return self.multi_case(name, description, [(symmetry, kind, transforms)], criterion)

    def multi_case(self, name: str, description: str,
                   symmetries: Sequence[tuple[str, str, Sequence[np.ndarray]]],
                   criterion: Criterion) -> KnownCase:  # fmt: skip
        """A case of several expected symmetries: ``(name, kind, transforms)`` of each,
        in the order of the ``symmetry`` indices given to :meth:`add`."""
        mesh = _join(self.meshes)
        faces = np.asarray(mesh.faces)
        shape = shape_from_arrays(
            mesh.vertices,
            faces,
            face_part=np.concatenate(self.part),
            part_names=list(self.part_names),
            part_ids=list(range(len(self.part_names))),
            source=f"known:{name}",
        )
        # Cleaning merges vertices (which joins the pieces' seams) and drops degenerate
        # faces; the labels index faces, so every face must survive, in order.
        kept = 0 if shape.faces is None else len(shape.faces)
        if kept != len(faces):
            raise RuntimeError(f"known case {name}: cleaning dropped {len(faces) - kept} faces")
        piece, of = np.concatenate(self.piece), np.concatenate(self.symmetry)
        expected = [
            ExpectedSymmetry(symmetry, kind, np.where(of == k, piece, -1), np.stack(transforms))
            for k, (symmetry, kind, transforms) in enumerate(symmetries)
        ]
        return KnownCase(name, description, shape, expected, criterion)


# ------------------------------------------------------------------------ the cases
def cube(size: float = 2.0, cells: int = 16) -> KnownCase:
    """A cube; its six faces are one symmetry of 6 copies (the cube's rotations).

    Parameters
    ----------
    size : float
        Edge length.
    cells : int
        Grid cells along a face's edge: a face is ``2 * cells**2`` triangles.
    """
    if cells < 1 or not size > 0:
        raise ValueError("cube needs size > 0 and cells >= 1")
    h = size / 2
    top = _grid((-h, -h, h), (size, 0, 0), (0, size, 0), cells, cells)  # +z, outward
    # The rotations carrying the top face onto +x, -x, +y, -y and -z.
    transforms = [
        np.eye(4),
        rotation("y", np.pi / 2),
        rotation("y", -np.pi / 2),
        rotation("x", -np.pi / 2),
        rotation("x", np.pi / 2),
        rotation("x", np.pi),
    ]
    asm = _Assembly()
    for j, matrix in enumerate(transforms):
        asm.add(_moved(top, matrix), f"face_{j}", j)
    return asm.case("cube", f"a cube of edge {size:g}, {2 * cells**2} triangles per face",
                    "faces", "octahedral", transforms,
                    Criterion(min_coverage=CUBE_COVERAGE, at_most=1))  # fmt: skip


def table(cell: float = 0.05) -> KnownCase:
    """A table: a top and four legs; the legs are one symmetry of 4 copies.

    The legs (0.1 square, 0.9 tall) stand at the corners of a 1.2 x 0.7 rectangle.
    The top (1.65 x 1.0, 0.08 thick) overhangs them by 0.35 on +x and 0.2 on +y
    and is flush with their outer faces on -x and -y, so the table as a whole has
    no symmetry and no two legs meet the top alike. What stays symmetric is the
    underside above the legs' rectangle (the reflections between legs map it onto
    itself), so a leg grown as far as the symmetry holds takes its quarter of it:
    0.25 of area next to the leg's 0.37. The pieces are the legs; with these
    proportions a leg grown to that quarter still has IoU 0.6 with its leg, so a
    detection that stops at the leg and one that grows to the exact copy both
    meet the criterion, and one that grows over the top does not. Legs are open at
    the top: they stand against the underside.

    Parameters
    ----------
    cell : float
        Target triangle edge.
    """
    leg_height, leg_width, top_thickness = 0.9, 0.1, 0.08
    corners = [(-0.6, -0.35), (0.6, -0.35), (-0.6, 0.35), (0.6, 0.35)]
    w = leg_width / 2
    leg = _box((-w, -w, 0.0), (w, w, leg_height), cell, open_sides=("+z",))
    asm = _Assembly()
    asm.add(_box((-0.65, -0.4, leg_height), (1.0, 0.6, leg_height + top_thickness), cell), "top")
    transforms = [translation(x - corners[0][0], y - corners[0][1], 0.0) for x, y in corners]
    for j, matrix in enumerate(transforms):
        asm.add(_moved(leg, compose(matrix, translation(*corners[0], 0.0))), f"leg_{j}", j)
    return asm.case("table", "a top on four legs, flush on two sides", "legs", "dihedral D2",
                    transforms, Criterion(min_mean_iou=MEAN_IOU))  # fmt: skip


def _gear_outline(teeth: int, r_root: float, r_tip: float, cell: float) -> np.ndarray:
    """``(m, 2)`` outline of one sector, counter-clockwise from angle ``-pi/n`` to ``pi/n``.

    Root arc, straight flank up to the tip, tip arc, flank down, root arc: the
    tooth's base spans 55 % of the sector's angle, its tip 30 %; symmetric about
    angle 0, so the gear is dihedral (D_n).
    """
    half = np.pi / teeth
    base, tip = 0.55 * half, 0.30 * half

    def arc(radius: float, a0: float, a1: float) -> np.ndarray:
        angles = np.linspace(a0, a1, _cells(radius * (a1 - a0), cell) + 1)
        return radius * np.stack([np.cos(angles), np.sin(angles)], 1)

    def line(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        t = np.linspace(0, 1, _cells(float(np.linalg.norm(q - p)), cell) + 1)[:, None]
        return p + t * (q - p)

    root = arc(r_root, -half, -base)
    tip_arc = arc(r_tip, -tip, 0.0)
    first = np.concatenate([root, line(root[-1], tip_arc[0])[1:-1], tip_arc])
    # The half above angle 0 is the one below, mirrored in the x axis and reversed,
    # so the outline is exactly symmetric.
    second = (first[::-1] * np.array([1.0, -1.0]))[1:]
    return np.concatenate([first, second])


def _sector_prism(
    outline: np.ndarray, r_bore: float, height: float, cell: float
) -> trimesh.Trimesh:
    """The solid between a bore circle and ``outline``, ``0 <= z <= height``, without radial sides.

    Each cap is a strip of quads between the spokes from the bore to every outline
    point (outline angles increase, so spokes never cross); the outer and bore
    walls are extruded along z. The two radial cut faces are left out: the next
    sectors close them.
    """
    angles = np.arctan2(outline[:, 1], outline[:, 0])
    if np.any(np.diff(angles) <= 0):
        raise ValueError("outline angles must increase")
    bore = r_bore * np.stack([np.cos(angles), np.sin(angles)], 1)
    n_radial = _cells(float(np.linalg.norm(outline - bore, axis=1).max()), cell)
    n_height = _cells(height, cell)
    t = np.linspace(0, 1, n_radial + 1)
    flat = bore[:, None] + t[None, :, None] * (outline - bore)[:, None]  # (m, n_radial + 1, 2)
    m = len(outline)
    index = np.arange(m * (n_radial + 1)).reshape(m, n_radial + 1)
    p, q = index[:-1, :-1].ravel(), index[1:, :-1].ravel()
    r, s = index[1:, 1:].ravel(), index[:-1, 1:].ravel()
    # (p, q, r): counter-clockwise then outward, a normal along -z: the bottom cap.
    bottom = np.concatenate([np.stack([p, q, r], 1), np.stack([p, r, s], 1)])
    parts = []
    for z, faces in ((0.0, bottom), (height, bottom[:, ::-1])):
        vertices = np.column_stack([flat.reshape(-1, 2), np.full(flat.shape[0] * flat.shape[1], z)])
        parts.append(trimesh.Trimesh(vertices, faces, process=False))
    up = (0.0, 0.0, height)
    for a, b in zip(outline[:-1], outline[1:], strict=True):
        # Tangent (counter-clockwise) x up points away from the axis: outward.
        parts.append(_grid((*a, 0.0), (*(b - a), 0.0), up, 1, n_height))
    for a, b in zip(bore[:-1], bore[1:], strict=True):
        # Up x tangent points to the axis: out of the solid, into the bore.
        parts.append(_grid((*a, 0.0), up, (*(b - a), 0.0), n_height, 1))
    return _join(parts)


def gear(teeth: int = 8, cell: float = 0.05) -> KnownCase:
    """A spur gear with ``teeth`` teeth; its ``teeth`` sectors are one rotation symmetry.

    Bore radius 0.25, root 0.8, tip 1.0, thickness 0.3, about the z axis. The
    whole gear is symmetric, so growing a tooth keeps it a copy until it meets
    its neighbours' half-way between teeth: a piece is a tooth with its 1/n of
    the body (the sector of angles within ``pi/n`` of the tooth's centre line).

    Parameters
    ----------
    teeth : int
        At least 3.
    cell : float
        Target triangle edge.
    """
    if teeth < 3:
        raise ValueError(f"a gear needs at least 3 teeth, got {teeth}")
    sector = _sector_prism(_gear_outline(teeth, 0.8, 1.0, cell), 0.25, 0.3, cell)
    transforms = [rotation("z", 2 * np.pi * j / teeth) for j in range(teeth)]
    asm = _Assembly()
    for j, matrix in enumerate(transforms):
        asm.add(_moved(sector, matrix), f"sector_{j}", j)
    return asm.case("gear", f"a spur gear with {teeth} teeth", "sectors", f"dihedral D{teeth}",
                    transforms, Criterion(min_mean_iou=MEAN_IOU))  # fmt: skip


def bracket(cell: float = 0.05) -> KnownCase:
    """A U bracket with sloped arms; its two mirror halves (x < 0, x > 0) are one symmetry.

    The base is 1.2 wide (x), 1.0 long (y) and 0.1 thick; the arms, 0.1 thick, rise
    to 0.7 at ``y = 0`` and 1.0 at ``y = 1``. A straight channel would also be
    mirror-symmetric in ``y`` (four quarters); the slope leaves the plane ``x = 0``
    as its only symmetry. Each half is an arm and half of the base.

    Parameters
    ----------
    cell : float
        Target triangle edge.
    """
    w, t, length, h0, h1 = 0.6, 0.1, 1.0, 0.7, 1.0
    # The half x >= 0 as axis-aligned rectangles (heights at y = 0), outward, without
    # the face on the mirror plane; the outer wall is split at z = t so no triangle
    # straddles the kink of the slope map below.
    faces = [
        _rectangle(2, 0.0, -1, (0, 0), (w, length), cell),  # bottom
        _rectangle(2, t, 1, (0, 0), (w - t, length), cell),  # base top
        _rectangle(0, w, 1, (0, 0), (length, t), cell),  # outer wall, base
        _rectangle(0, w, 1, (0, t), (length, h0), cell),  # outer wall, arm
        _rectangle(0, w - t, -1, (0, t), (length, h0), cell),  # inner wall
        _rectangle(2, h0, 1, (w - t, 0), (w, length), cell),  # arm top
    ]
    for y, sign in ((0.0, -1), (length, 1)):  # end caps: the base's and the arm's profile
        faces.append(_rectangle(1, y, sign, (0, 0), (t, w), cell))
        faces.append(_rectangle(1, y, sign, (t, w - t), (h0, w), cell))
    half = _join(faces)
    vertices = half.vertices.copy()
    above = vertices[:, 2] > t
    # Arms rise linearly along y: z -> t + (z - t) * (1 + k y / length), above the
    # base only. Faces stay flat: the walls lie in planes x = const, which the map
    # keeps, and on the tops (z const) and the caps (y const) it is affine.
    k = (h1 - t) / (h0 - t) - 1.0
    vertices[above, 2] = t + (vertices[above, 2] - t) * (1 + k * vertices[above, 1] / length)
    half = trimesh.Trimesh(vertices, half.faces, process=False)
    transforms = [np.eye(4), reflection("x")]
    asm = _Assembly()
    for j, matrix in enumerate(transforms):
        asm.add(_moved(half, matrix), f"half_{j}", j)
    return asm.case("bracket", "a U bracket with sloped arms, one mirror plane", "halves",
                    "reflection", transforms, Criterion(min_mean_iou=MEAN_IOU, at_most=1))  # fmt: skip


def _turned_leg(sections: int, rings: int) -> trimesh.Trimesh:
    """A lathe-turned leg about z, 1 long: a foot, a bead, a shaft widening to a collar."""
    z = np.linspace(0.0, 1.0, rings)
    radius = (
        0.045
        + 0.02 * z
        + 0.018 * np.exp(-(((z - 0.22) / 0.04) ** 2))
        + 0.03 * np.exp(-(((z - 0.85) / 0.07) ** 2))
    )
    profile = np.concatenate([[[0.0, 0.0]], np.column_stack([radius, z]), [[0.0, 1.0]]])
    leg = trimesh.creation.revolve(profile, sections=sections)
    if leg.volume < 0:  # revolve's winding follows the profile's direction
        leg.invert()
    return trimesh.Trimesh(leg.vertices, leg.faces, process=False)


def scaled_pair(scale: float = 1.6, sections: int = 48, rings: int = 64) -> KnownCase:
    """Two turned legs, one ``scale`` times the other, 0.6 apart; one symmetry of 2 copies.

    The legs are separate components, so growing cannot leave them: the pieces are
    the two legs whole.

    Parameters
    ----------
    scale : float
        Size of the second copy; at least 1.1, so it is a different scale.
    sections, rings : int
        Segments around and along a leg.
    """
    if not scale >= 1.1:
        raise ValueError(f"scale must be at least 1.1, got {scale}")
    small = _turned_leg(sections, rings)
    transforms = [np.eye(4), compose(translation(0.6, 0.0, 0.0), _scaling(scale))]
    asm = _Assembly()
    for j, matrix in enumerate(transforms):
        asm.add(_moved(small, matrix), f"leg_{j}", j)
    return asm.case("scaled_pair", f"two turned legs, one {scale:g} times larger", "legs",
                    f"scale {scale:g}", transforms, Criterion(min_mean_iou=MEAN_IOU))  # fmt: skip


def fence(pickets: int = 6, cell: float = 0.04) -> KnownCase:
    """A fence: ``pickets`` pickets on a rail; its bays are one translational symmetry.

    Pickets 0.12 wide, 0.03 thick and 1.2 tall stand 0.3 apart in front of a rail
    (0.05 deep, 0.12 tall, at height 0.3 -- off the pickets' middle). A bay is a
    picket and the stretch of rail within half a spacing of it; the rail runs 0.05
    past the outer bays (in no piece), so every bay is an exact translated copy.

    Parameters
    ----------
    pickets : int
        At least 2.
    cell : float
        Target triangle edge.
    """
    if pickets < 2:
        raise ValueError(f"a fence needs at least 2 pickets, got {pickets}")
    spacing, width, thickness, height = 0.3, 0.12, 0.03, 1.2
    rail_y, rail_z = (thickness, thickness + 0.05), (0.3, 0.42)
    x0 = -spacing * (pickets - 1) / 2
    w, s = width / 2, spacing / 2
    bay = _join(
        [
            _box((x0 - w, 0.0, 0.0), (x0 + w, thickness, height), cell),
            _box(
                (x0 - s, rail_y[0], rail_z[0]),
                (x0 + s, rail_y[1], rail_z[1]),
                cell,
                open_sides=("-x", "+x"),
            ),
        ]
    )
    transforms = [translation(spacing * j, 0.0, 0.0) for j in range(pickets)]
    asm = _Assembly()
    for j, matrix in enumerate(transforms):
        asm.add(_moved(bay, matrix), f"bay_{j}", j)
    end = 0.05
    for lo, hi, open_side in ((x0 - s - end, x0 - s, "+x"), (-x0 + s, -x0 + s + end, "-x")):
        asm.add(_box((lo, rail_y[0], rail_z[0]), (hi, rail_y[1], rail_z[1]), cell,
                     open_sides=(open_side,)), "rail_end")  # fmt: skip
    return asm.case("fence", f"{pickets} pickets on a rail", "bays", "translation",
                    transforms, Criterion(min_mean_iou=MEAN_IOU))  # fmt: skip


def row(copies: int = 5, cell: float = 0.04) -> KnownCase:
    """A row of ``copies`` angle brackets 0.5 apart along x; one translational symmetry.

    A bracket is an L profile (a back plate 0.06 thick and 0.3 tall, a foot 0.3
    long and 0.06 thick) extruded 0.24 along y, with a rib (0.1 x 0.06 x 0.1) in
    the corner at one end: the L leaves no mirror plane ``x = const`` or
    ``z = const``, the rib none ``y = const``, so a bracket has no symmetry of its
    own and the translations by multiples of the step, 0.5, are the only maps
    between copies (a row of mirror-symmetric copies would also be carried onto
    itself by reflections). The copies stand apart (gaps of 0.2), separate
    components, so the pieces are the brackets whole.

    Parameters
    ----------
    copies : int
        At least 2.
    cell : float
        Target triangle edge.
    """
    if copies < 2:
        raise ValueError(f"a row needs at least 2 copies, got {copies}")
    step = 0.5
    breaks = ((0.0, 0.06, 0.16, 0.3), (0.0, 0.06, 0.24), (0.0, 0.06, 0.16, 0.3))
    filled = np.zeros((3, 2, 3), dtype=bool)
    filled[0] = True  # the back plate
    filled[:, :, 0] = True  # the foot
    filled[1, 0, 1] = True  # the rib, at y < 0.06
    x0 = -step * (copies - 1) / 2
    bracket = _moved(_blocks(breaks, filled, cell), translation(x0 - 0.15, -0.12, 0.0))
    transforms = [translation(step * j, 0.0, 0.0) for j in range(copies)]
    asm = _Assembly()
    for j, matrix in enumerate(transforms):
        asm.add(_moved(bracket, matrix), f"bracket_{j}", j)
    return asm.case("row", f"a row of {copies} angle brackets, {step:g} apart", "brackets",
                    "translation", transforms, Criterion(min_mean_iou=MEAN_IOU))  # fmt: skip


#: The objects of :func:`scene018`, in the order of their symmetries.
SCENE018_OBJECTS = ("sphere", "cube", "cylinder", "star")
#: Each object's group, from where its copies stand (row i, column (k - i) % 4): the
#: stars on the anti-diagonal are a row; the cubes, symmetric boxes at (0, 1),
#: (1, 0), (2, 3), (3, 2), are swapped by the half-turn and the diagonal mirrors
#: (D2); spheres and cylinders stand in no row, grid or symmetric figure.
SCENE018_GROUPS = {"sphere": "translations", "cube": "dihedral D2",
                   "cylinder": "translations", "star": "translation"}  # fmt: skip


def _scene018_object(kind: str, size: float, cell: float) -> trimesh.Trimesh:
    """One object of :func:`scene018`, about ``size`` across, centred on the origin."""
    h = size / 2
    if kind == "sphere":
        # the icosahedron's edge is 1.05 times its radius; subdivided to about cell
        level = max(1, int(np.ceil(np.log2(1.0515 * h / cell))))
        sphere = trimesh.creation.icosphere(subdivisions=level, radius=h)
        return trimesh.Trimesh(sphere.vertices, sphere.faces, process=False)
    if kind == "cube":
        return _box((-h, -h, -h), (h, h, h), cell)
    if kind == "cylinder":
        return _cylinder(h, 5 / 6 * size, cell)
    if kind == "star":
        core, arm = 0.75 * h, 5 / 6 * h
        turned = _box((-arm, -arm, -arm), (arm, arm, arm), cell)
        return _join(
            [_box((-core, -core, -core), (core, core, core), cell)]
            + [_moved(turned, rotation(axis, np.pi / 4)) for axis in "xyz"]
        )
    raise ValueError(f"unknown scene018 object {kind!r}")


def scene018(size: float = 0.25, cell: float = 0.08) -> KnownCase:
    """OpenSCAD's example018, four copies each of four objects; four symmetries of 4 copies.

    A 4 x 4 grid in the plane z = 0, ``2.5 * size`` apart on x and y: a sphere, a
    cube, a cylinder and a cube star (:data:`SCENE018_OBJECTS`), each about
    ``size`` across and centred on its grid point; row ``i`` holds object
    ``(j + i) % 4`` in column ``j``, so every row holds all four, cyclically
    shifted. As in example018 the sphere's diameter and the cube's edge are
    ``size``, the cylinder is ``5/6 size`` tall; the star is a cube of edge
    ``0.75 size`` and three of ``5/6 size`` turned 45 degrees about x, y and z,
    overlapping boxes rather than their union (one piece of four closed boxes;
    of unequal edges so that no two boxes have a face in the same plane). Every
    object is a separate component, small next to the scene (a sixteenth of it);
    the pieces of a kind's symmetry are its four copies whole, numbered by row,
    and the transforms translations (row 0's copy onto row ``i``'s).

    Parameters
    ----------
    size : float
        Of an object.
    cell : float
        Target triangle edge (the sphere: an icosphere subdivided to an edge of at
        most ``cell``; 80 triangles by default).
    """
    step = 2.5 * size
    n = len(SCENE018_OBJECTS)
    objects = [_scene018_object(kind, size, cell) for kind in SCENE018_OBJECTS]
    origin = -step * (n - 1) / 2

    def place(i: int, j: int) -> np.ndarray:
        return translation(origin + step * j, origin + step * i, 0.0)

    asm = _Assembly()
    for i in range(n):
        for j in range(n):
            k = (j + i) % n
            asm.add(_moved(objects[k], place(i, j)), f"{SCENE018_OBJECTS[k]}_{i}", i, symmetry=k)
    # object k lies in column (k - i) % n of row i; piece i is the copy of row i
    symmetries = [
        (f"{kind}s", SCENE018_GROUPS[kind],
         [translation(step * ((k - i) % n - k), step * i, 0.0) for i in range(n)])
        for k, kind in enumerate(SCENE018_OBJECTS)
    ]  # fmt: skip
    return asm.multi_case("scene018", "four copies each of four objects in a 4 x 4 grid",
                          symmetries, Criterion(min_mean_iou=MEAN_IOU))  # fmt: skip


def blob(
    bumps: int = 300,
    subdivisions: int = 5,
    seed: int = 7,
    heights: tuple[float, float] = (0.05, 0.15),
    widths: tuple[float, float] = (0.06, 0.2),
) -> KnownCase:
    """A lumpy blob with no symmetry: a detection should report none.

    A stretched icosphere (axes 1, 0.8, 1.3) whose radius carries ``bumps``
    Gaussian bumps and dents at random directions, covering the whole surface:
    where a smooth stretch of the bare ellipsoid is left, its local mirror and
    point symmetries are real partial symmetries. (The earlier default, 60 bumps
    of heights 0.1-0.3 and widths 0.1-0.35, left the ellipsoid's caps bare: 128
    patches of it held pairs within ``delta_sim``;
    ``benchmarks/blob_reference.py`` prints both.) The pass criterion is no
    symmetry at all (:attr:`KnownCase.symmetries` is empty).

    Parameters
    ----------
    bumps : int
    subdivisions : int
        Of the icosphere (5: 20480 triangles).
    seed : int
        Places the bumps.
    heights, widths : (2,) float
        Ranges of the bumps' heights (each a bump or a dent) and widths, on the
        unit sphere.
    """
    rng = np.random.default_rng(seed)
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    vertices = np.asarray(sphere.vertices, dtype=np.float64)
    directions = rng.normal(size=(bumps, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    height = rng.uniform(*heights, bumps) * rng.choice([-1.0, 1.0], bumps)
    width = rng.uniform(*widths, bumps)
    radius = 1.0 + np.sum(
        height * np.exp(-((vertices[:, None, :] - directions) ** 2).sum(axis=2) / (2 * width**2)),
        axis=1,
    )
    vertices = vertices * radius[:, None] * np.array([1.0, 0.8, 1.3])
    faces = np.asarray(sphere.faces)
    shape = shape_from_arrays(
        vertices, faces, face_part=np.zeros(len(faces), dtype=np.int32),
        part_names=["blob"], part_ids=[0], source="known:blob",
    )  # fmt: skip
    return KnownCase("blob", f"a lumpy blob ({bumps} bumps), no symmetry", shape, [])


#: Every case by name, built with its defaults by :func:`known_case`.
CASES: dict[str, Callable[[], KnownCase]] = {
    "cube": cube,
    "table": table,
    "gear": gear,
    "bracket": bracket,
    "scaled_pair": scaled_pair,
    "fence": fence,
    "row": row,
    "scene018": scene018,
    "blob": blob,
}


def known_case(name: str) -> KnownCase:
    """Build one case with its defaults.

    Raises
    ------
    KeyError
        An unknown name (the message lists the known ones).
    """
    if name not in CASES:
        raise KeyError(f"unknown known case {name!r}; known: {', '.join(CASES)}")
    return CASES[name]()


def known_cases(names: Sequence[str] | None = None) -> list[KnownCase]:
    """Build the named cases (all of :data:`CASES` by default), in that order."""
    return [known_case(name) for name in (names or list(CASES))]
