"""Assembling a synthetic shape: the part tree, symmetry groups, near-misses, noise.

A category builder (``chairs.py``, ``tables.py`` ...) calls :class:`Assembly` to add
internal nodes, single parts and *groups* (copies of one template placed by given
transforms), and to declare near-misses. :meth:`Assembly.finalize` numbers the
nodes like PartNet (depth-first, root 0), names the obj files, computes the
``objs`` of internal nodes as the union of their descendants', classifies each
group's kind and checks that no two distinct templates are accidentally congruent
(which would make the constructed ground truth wrong).

Every placed part, grouped or not, receives its own independent perturbation
(:func:`perturb`), so copies are never bit-identical.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from partsym.datasets.meshes import TriMesh, concatenate
from partsym.datasets.separation import (
    ADJUST_ROUNDS,
    MIN_ROD_RATIO,
    ROD_RATIO,
    THICKEN_FACTOR,
    THIN_FACTOR,
    SeparationLimits,
    SeparationReport,
    between_distances,
    check_separation,
    cross_section_scaling,
    elongation,
    spanned_pairs,
    violations,
    within_distances,
)

__all__ = [
    "Assembly",
    "CoincidentTemplates",
    "InseparableParts",
    "NearMiss",
    "Node",
    "SymmetryGroup",
    "SyntheticPart",
    "classify_transforms",
    "nearly_congruent",
    "part_size",
    "perturb",
    "shape_descriptor",
]

# RMS shares of the perturbation: the smooth field and the independent per-vertex
# noise. 0.8**2 + 0.6**2 = 1, so the total RMS displacement is sigma * size.
_SMOOTH_SHARE, _VERTEX_SHARE = 0.8, 0.6
# Two distinct templates must differ in some descriptor component by more than this
# fraction *and* by more than NOISE_MULTIPLE perturbation sigmas (times the larger
# part size), otherwise the shape is re-drawn.
DISTINCT_FRACTION = 0.10
NOISE_MULTIPLE = 5.0


class CoincidentTemplates(RuntimeError):
    """Two parts meant to differ came out (nearly) congruent; the builder retries."""


class InseparableParts(CoincidentTemplates):
    """d_ICP would not separate the constructed groups; the builder retries."""


@dataclass(eq=False)
class Node:
    """A node of the part tree; a leaf when ``pieces`` is not ``None``.

    ``pieces`` is a leaf's placed, unperturbed geometry (one mesh per obj);
    ``perturbed`` is filled by :meth:`Assembly.finalize`.
    """

    name: str
    text: str
    children: list[Node] = field(default_factory=list)
    pieces: list[TriMesh] | None = None
    perturbed: list[TriMesh] | None = None
    id: int = -1
    objs: list[str] = field(default_factory=list)

    @property
    def is_leaf(self) -> bool:
        return self.pieces is not None


@dataclass(frozen=True)
class SyntheticPart:
    """A leaf part as written: its node id, semantic name and obj pieces.

    Attributes
    ----------
    id : int
        Node id in ``result_after_merging.json``.
    name : str
    obj_names : tuple of str
        Obj files (without extension) making up the part, one per piece.
    pieces : tuple of TriMesh
        Geometry of each obj, perturbed, in metres.
    """

    id: int
    name: str
    obj_names: tuple[str, ...]
    pieces: tuple[TriMesh, ...]

    @property
    def mesh(self) -> TriMesh:
        """All pieces as one mesh."""
        return concatenate(list(self.pieces))


@dataclass(frozen=True)
class SymmetryGroup:
    """Parts that are copies of one template.

    Attributes
    ----------
    part_ids : tuple of int
        Leaf ids, ``>= 2``.
    names : tuple of str
    kind : str
        ``"translation"``, ``"rotation"``, ``"reflection"`` or ``"mixed"`` (see
        :func:`classify_transforms`).
    transforms : (k, 4, 4) float
        ``transforms[i]`` maps the template (in its own canonical frame) onto part i
        before that part's perturbation.
    """

    part_ids: tuple[int, ...]
    names: tuple[str, ...]
    kind: str
    transforms: np.ndarray


@dataclass(frozen=True)
class NearMiss:
    """Parts that look alike but are deliberately *not* copies."""

    part_ids: tuple[int, ...]
    reason: str


def perturb(pieces: Sequence[TriMesh], sigma: float, rng: np.random.Generator) -> list[TriMesh]:
    """Displace a part's vertices by a smooth random field plus per-vertex noise.

    The displacement has RMS ``sigma * size`` over the part's vertices, where ``size``
    is :func:`part_size` (it does not change when a copy is rotated, unlike a
    bounding-box diagonal). It is the sum of a smooth field
    (six random plane waves of wavelength about the part's size, so a copy bends and
    swells slightly as two hand-modelled copies would) with RMS ``0.8 sigma size``
    and independent Gaussian noise per vertex with RMS ``0.6 sigma size``
    (``0.8**2 + 0.6**2 = 1``). The smooth field is a function of position, so the
    pieces of one part that touch bend together; only the small per-vertex term is
    independent.

    Parameters
    ----------
    pieces : sequence of TriMesh
        The part, already placed.
    sigma : float
        Relative RMS displacement.
    rng : numpy.random.Generator

    Returns
    -------
    list of TriMesh
        Same topology, displaced vertices.
    """
    vertices = np.concatenate([p.vertices for p in pieces])
    size = part_size(vertices)
    n_waves = 6
    directions = rng.normal(size=(n_waves, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    wavenumbers = 2.0 * np.pi / size * rng.uniform(0.5, 1.5, size=n_waves)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=n_waves)
    amplitudes = rng.normal(size=(n_waves, 3))

    def smooth(points: np.ndarray) -> np.ndarray:
        waves = np.sin((points @ directions.T) * wavenumbers + phases)  # (n, waves)
        return waves @ amplitudes

    field_all = smooth(vertices)
    field_rms = float(np.sqrt(np.mean(np.sum(field_all**2, axis=1))))
    smooth_scale = _SMOOTH_SHARE * sigma * size / max(field_rms, 1e-12)
    # sqrt(3): per-axis sigma so that the 3D RMS of the vertex noise is the target.
    vertex_sigma = _VERTEX_SHARE * sigma * size / np.sqrt(3.0)
    result = []
    for piece in pieces:
        noise = rng.normal(scale=vertex_sigma, size=piece.vertices.shape)
        displaced = piece.vertices + smooth_scale * smooth(piece.vertices) + noise
        result.append(TriMesh(displaced, piece.faces))
    return result


def classify_transforms(transforms: np.ndarray, atol: float = 1e-9) -> str:
    """Kind of a group from its placements, relative to the first part.

    ``"translation"`` when all linear parts agree; ``"rotation"`` when all relative
    linear parts are proper (det +1); ``"reflection"`` when every relative linear part
    other than the identity is improper (det -1); ``"mixed"`` otherwise.

    Parameters
    ----------
    transforms : (k, 4, 4) float
    """
    linear = np.asarray(transforms)[:, :3, :3]
    relative = [r @ np.linalg.inv(linear[0]) for r in linear[1:]]
    non_identity = [r for r in relative if not np.allclose(r, np.eye(3), atol=atol)]
    if not non_identity:
        return "translation"
    dets = [np.linalg.det(r) for r in non_identity]
    if all(d > 0 for d in dets):
        return "rotation"
    if all(d < 0 for d in dets):
        return "reflection"
    return "mixed"


def shape_descriptor(mesh: TriMesh) -> np.ndarray:
    """Rigid-motion and reflection invariant descriptor of a surface, in metres.

    ``[sqrt(area), s1, s2, s3]`` where ``s1 >= s2 >= s3`` are the square roots of the
    eigenvalues of the surface's area-weighted covariance, integrated exactly per
    triangle (so it does not depend on the tessellation).

    Returns
    -------
    (4,) float
    """
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = areas.sum()
    centroid = (areas[:, None] * (a + b + c) / 3.0).sum(axis=0) / total
    a, b, c = a - centroid, b - centroid, c - centroid
    s = a + b + c
    weights = areas[:, None] / 12.0
    # Exact integral of x x^T over a triangle: A/12 (s s^T + a a^T + b b^T + c c^T).
    second = sum((weights * v).T @ v for v in (s, a, b, c))
    eigenvalues = np.sort(np.clip(np.linalg.eigvalsh(second / total), 0.0, None))[::-1]
    return np.concatenate([[np.sqrt(total)], np.sqrt(eigenvalues)])


def nearly_congruent(a: TriMesh, b: TriMesh, sigma: float) -> bool:
    """Whether two meshes are too alike to be told apart reliably after perturbation.

    True when every component of :func:`shape_descriptor` agrees within
    :data:`DISTINCT_FRACTION` (relative) or within ``NOISE_MULTIPLE * sigma`` times the
    larger :func:`part_size` (absolute).

    Parameters
    ----------
    a, b : TriMesh
    sigma : float
        The relative perturbation the parts will receive.
    """
    return _nearly_congruent(
        shape_descriptor(a),
        shape_descriptor(b),
        NOISE_MULTIPLE * sigma * max(part_size(a.vertices), part_size(b.vertices)),
    )


def part_size(vertices: np.ndarray) -> float:
    """Twice the largest distance of a vertex from the vertex centroid, metres.

    The diameter of a centred bounding sphere: the length scale of the perturbation,
    invariant under rigid motions (a bounding-box diagonal is not).

    Parameters
    ----------
    vertices : (n, 3) float
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    return 2.0 * float(np.max(np.linalg.norm(vertices - vertices.mean(axis=0), axis=1)))


def _nearly_congruent(da: np.ndarray, db: np.ndarray, floor: float) -> bool:
    allowed = np.maximum(DISTINCT_FRACTION * np.maximum(da, db), floor)
    return bool(np.all(np.abs(da - db) <= allowed))


class Assembly:
    """Builds one shape's tree, its leaf geometry and its ground truth.

    Parameters
    ----------
    root_name : str
        PartNet name of the root (``"chair"``, ``"storage_furniture"`` ...).
    noise_rng : numpy.random.Generator
        Draws the per-part perturbations (separate from the parameter stream, so the
        noise never shifts the shape's parameters).
    perturbation : float
        Relative sigma of :func:`perturb`.
    separation : SeparationLimits, optional
        d_ICP limits that the perturbed parts must meet
        (:func:`partsym.datasets.separation.check_separation`); none checked when
        ``None``.
    """

    def __init__(
        self,
        root_name: str,
        noise_rng: np.random.Generator,
        perturbation: float,
        separation: SeparationLimits | None = None,
    ):
        self.root = Node(root_name, _text(root_name))
        self.separation = separation
        self.separation_report: SeparationReport | None = None
        self.noise_rng = noise_rng
        self.perturbation = perturbation
        self._groups: list[tuple[list[Node], np.ndarray, list[TriMesh]]] = []
        self._near_misses: list[tuple[list[Node], str]] = []
        self._singles: list[Node] = []
        self._leaves: list[Node] = []  # creation order, which fixes the noise stream
        self.style: dict[str, object] = {}

    # ------------------------------------------------------------------ building

    def node(self, parent: Node | None, name: str) -> Node:
        """Add an internal node under ``parent`` (the root when ``None``)."""
        child = Node(name, _text(name))
        (parent or self.root).children.append(child)
        return child

    def part(self, parent: Node | None, name: str, pieces: TriMesh | Sequence[TriMesh]) -> Node:
        """Add a single (ungrouped) leaf from world-space pieces; it gets perturbed."""
        pieces = [pieces] if isinstance(pieces, TriMesh) else list(pieces)
        leaf = self._leaf(parent, name, pieces)
        self._singles.append(leaf)
        return leaf

    def group(
        self,
        parents: Node | None | Sequence[Node | None],
        names: str | Sequence[str],
        template: TriMesh | Sequence[TriMesh],
        transforms: Sequence[np.ndarray],
    ) -> list[Node]:
        """Add copies of one template as leaves, one per transform.

        Parameters
        ----------
        parents : Node or sequence of Node
            One parent for all copies, or one per copy.
        names : str or sequence of str
        template : TriMesh or sequence of TriMesh
            The template's pieces in its canonical frame (a leaf may have several objs).
        transforms : sequence of (4, 4) float
            Placement of each copy; ``len(transforms) >= 2``.

        Returns
        -------
        list of Node
            The new leaves, in the order of ``transforms``.
        """
        transforms = [np.asarray(t, dtype=np.float64) for t in transforms]
        if len(transforms) < 2:
            raise ValueError("a symmetry group needs at least two copies")
        template = [template] if isinstance(template, TriMesh) else list(template)
        count = len(transforms)
        # Only a list or tuple means one parent per copy (as documented); anything else is
        # the one parent of all copies.
        parents = (
            list(parents)
            if isinstance(parents, list | tuple)
            else [cast("Node | None", parents)] * count
        )
        names = [names] * count if isinstance(names, str) else list(names)
        leaves = [
            self._leaf(parent, name, [piece.transformed(t) for piece in template])
            for parent, name, t in zip(parents, names, transforms, strict=True)
        ]
        self._groups.append((leaves, np.stack(transforms), template))
        return leaves

    def near_miss(self, parts: Sequence[Node], reason: str) -> None:
        """Declare leaves that resemble each other but are not copies."""
        self._near_misses.append((list(parts), reason))

    def _leaf(self, parent: Node | None, name: str, pieces: list[TriMesh]) -> Node:
        leaf = Node(name, _text(name), pieces=pieces)
        (parent or self.root).children.append(leaf)
        self._leaves.append(leaf)
        return leaf

    @property
    def n_parts(self) -> int:
        """Leaf parts added so far."""
        return len(self._leaves)

    # ------------------------------------------------------------------ finishing

    def check_distinct(self) -> None:
        """Raise :class:`CoincidentTemplates` if two distinct parts are congruent.

        Compares the templates of all groups and all single parts pairwise by
        :func:`nearly_congruent`; near-miss pairs are built to differ by >= 12 % in
        size and would not trigger it.
        """
        shapes = [concatenate(template) for _, _, template in self._groups]
        # Leaves are made by _leaf, always with pieces.
        shapes += [concatenate(cast("list[TriMesh]", leaf.pieces)) for leaf in self._singles]
        descriptors = [shape_descriptor(shape) for shape in shapes]
        sizes = [part_size(shape.vertices) for shape in shapes]
        for i in range(len(shapes)):
            for j in range(i + 1, len(shapes)):
                floor = NOISE_MULTIPLE * self.perturbation * max(sizes[i], sizes[j])
                if _nearly_congruent(descriptors[i], descriptors[j], floor):
                    raise CoincidentTemplates(f"templates {i} and {j} are nearly congruent")

    def _representatives(self) -> tuple[list[TriMesh], list[list[int]]]:
        """The first copy of every group, then every single part (unperturbed), and
        the representative indices that each near-miss spans."""
        meshes = [
            concatenate(cast("list[TriMesh]", leaves[0].pieces)) for leaves, _, _ in self._groups
        ]
        meshes += [concatenate(cast("list[TriMesh]", leaf.pieces)) for leaf in self._singles]
        return meshes, self._near_miss_spans()

    def _near_miss_spans(self) -> list[list[int]]:
        representative = {}
        for g, (leaves, _, _) in enumerate(self._groups):
            representative.update({id(leaf): g for leaf in leaves})
        for s, leaf in enumerate(self._singles):
            representative[id(leaf)] = len(self._groups) + s
        return [
            sorted({representative[id(leaf)] for leaf in leaves}) for leaves, _ in self._near_misses
        ]

    def _rescale(self, index: int, factor: float) -> None:
        """Scale representative ``index``'s cross-section (a group's template and all
        its copies, or a single part) by ``factor``; the copies stay copies."""
        if index < len(self._groups):
            leaves, transforms, template = self._groups[index]
            scaling = cross_section_scaling(concatenate(template), factor)
            template = [piece.transformed(scaling) for piece in template]
            for leaf, placement in zip(leaves, transforms, strict=True):
                leaf.pieces = [piece.transformed(placement) for piece in template]
            self._groups[index] = (leaves, transforms, template)
        else:
            leaf = self._singles[index - len(self._groups)]
            pieces = cast("list[TriMesh]", leaf.pieces)
            scaling = cross_section_scaling(concatenate(pieces), factor)
            leaf.pieces = [piece.transformed(scaling) for piece in pieces]

    def separate(self, limits: SeparationLimits) -> None:
        """Rescale rod cross-sections until no two representatives are too close.

        Thin parts of different templates (legs, rails, stretchers) look alike once
        d_ICP has normalised them; changing the slenderness of one of a close pair
        moves them apart. Only rods (:data:`~partsym.datasets.separation.ROD_RATIO`)
        are rescaled, each at most once per round; what stays too close is caught by
        :meth:`check_separation` after the perturbation.
        """
        for _ in range(ADJUST_ROUNDS):
            meshes, spans = self._representatives()
            between = between_distances(meshes)
            close = violations(between, spanned_pairs(len(meshes), spans), limits)
            if not close:
                return
            ratios = [elongation(mesh)[0] for mesh in meshes]
            changed: set[int] = set()
            for i, j in close:
                if i in changed or j in changed:
                    continue
                thinner, thicker = (i, j) if ratios[i] <= ratios[j] else (j, i)
                if ratios[thinner] >= ROD_RATIO:
                    continue  # neither is a rod: left to the re-draw
                if ratios[thinner] * THIN_FACTOR >= MIN_ROD_RATIO:
                    self._rescale(thinner, THIN_FACTOR)
                    changed.add(thinner)
                elif ratios[thicker] < ROD_RATIO:
                    self._rescale(thicker, THICKEN_FACTOR)
                    changed.add(thicker)
            if not changed:
                return

    def check_separation(self, limits: SeparationLimits) -> None:
        """Raise :class:`InseparableParts` if d_ICP cannot tell the groups apart.

        Measures the perturbed parts: two copies per group must be within
        ``limits.within``, the representatives pairwise at least ``limits.between``
        (``limits.near_miss`` for a declared near-miss); the report is kept in
        :attr:`separation_report`.
        """
        copies = [
            (
                concatenate(cast("list[TriMesh]", leaves[0].perturbed)),
                concatenate(cast("list[TriMesh]", leaves[1].perturbed)),
            )
            for leaves, _, _ in self._groups
        ]
        meshes = [first for first, _ in copies]
        meshes += [concatenate(cast("list[TriMesh]", leaf.perturbed)) for leaf in self._singles]
        self.separation_report = SeparationReport(
            within_distances(copies),
            between_distances(meshes),
            spanned_pairs(len(meshes), self._near_miss_spans()),
        )
        names = [leaves[0].name for leaves, _, _ in self._groups]
        names += [leaf.name for leaf in self._singles]
        reason = check_separation(self.separation_report, limits, names)
        if reason is not None:
            raise InseparableParts(reason)

    def finalize(
        self, name_rng: np.random.Generator
    ) -> tuple[dict, dict[int, SyntheticPart], list[SymmetryGroup], list[TriMesh], list[NearMiss]]:
        """Number nodes, name objs and collect the ground truth.

        Parameters
        ----------
        name_rng : numpy.random.Generator
            Chooses each obj's ``original-``/``new-`` prefix (PartNet mixes both).

        Returns
        -------
        hierarchy : dict
            The root node as written to ``result_after_merging.json``.
        parts : dict of int to SyntheticPart
        groups : list of SymmetryGroup
        templates : list of TriMesh
            One per group, the group's template (its pieces concatenated).
        near_misses : list of NearMiss
        """
        self.check_distinct()
        if self.separation is not None:
            self.separate(self.separation)
        # Perturb only once the draw is accepted (it is the costly step), in creation
        # order so the noise of a part does not depend on the tree's layout.
        for leaf in self._leaves:
            assert leaf.pieces is not None  # made by _leaf, always with pieces
            leaf.perturbed = perturb(leaf.pieces, self.perturbation, self.noise_rng)
        if self.separation is not None:
            self.check_separation(self.separation)
        counters = {"original": 0, "new": 0}
        parts: dict[int, SyntheticPart] = {}
        next_id = 0

        def visit(node: Node) -> dict:
            nonlocal next_id
            node.id = next_id
            next_id += 1
            record: dict = {"id": node.id, "name": node.name, "text": node.text}
            if node.pieces is not None:  # node.is_leaf, spelt so that it narrows
                names = []
                for _ in node.pieces:
                    prefix = "original" if name_rng.random() < 0.7 else "new"
                    names.append(f"{prefix}-{counters[prefix]}")
                    # PartNet's numbering has gaps (merged or deleted pieces).
                    counters[prefix] += 1 + int(name_rng.random() < 0.2)
                node.objs = names
                record["objs"] = list(names)
                assert node.perturbed is not None  # every leaf was perturbed above
                parts[node.id] = SyntheticPart(
                    node.id, node.name, tuple(names), tuple(node.perturbed)
                )
                return record
            if not node.children:
                raise ValueError(f"internal node {node.name!r} has no parts")
            children = [visit(child) for child in node.children]
            node.objs = [obj for child in node.children for obj in child.objs]
            record["objs"] = list(node.objs)
            record["children"] = children
            return record

        hierarchy = visit(self.root)
        groups = [
            SymmetryGroup(
                tuple(leaf.id for leaf in leaves),
                tuple(leaf.name for leaf in leaves),
                classify_transforms(transforms),
                transforms,
            )
            for leaves, transforms, _ in self._groups
        ]
        templates = [concatenate(template) for _, _, template in self._groups]
        near_misses = [
            NearMiss(tuple(leaf.id for leaf in leaves), reason)
            for leaves, reason in self._near_misses
        ]
        return hierarchy, parts, groups, templates, near_misses


def _text(name: str) -> str:
    """PartNet's human-readable label: ``"chair_back"`` -> ``"Chair Back"``."""
    return " ".join(word.capitalize() for word in name.split("_"))
