"""The group of one symmetry, named from the arrangement of its copies.

A detected symmetry is a set of copies (regions of the cloud) and one map from
copy 0 onto each other copy. Those maps alone do not name the group: where a copy
is itself symmetric, ICP may pick any of several equally good maps (a table's
box legs are related by translations, half-turns and reflections alike), so the
same four legs read as "mixed". :func:`identify_group` names the group from what
the copies *are*: the isometries that carry the union of the copies onto itself,
permuting them.

**Rule.** The copies' point sets are tested against candidate maps; a map holds
when at least :data:`INSIDE` of each copy's points land within the tolerance of
the union, each copy mostly on one copy, and the copies are permuted.

1. Copies of different sizes (a map's scale beyond ``SCALE_TOL`` of 1): **scale**,
   with the factors.
2. Copies in a row, each carried onto the next by one translation: **translation**
   (step, count); on a lattice of two such steps: **translation** (two steps, the
   grid's counts); copies each moved from copy 0 without turning, in no row or
   grid: **translation** named ``translations`` (each offset). A screw motion doing the same (a spring's coils, a spiral
   stair): **helical** (axis, angle, slide per copy).
3. Otherwise the point group of the arrangement: isometries fixing the centre of
   the copies (candidate axes: principal axes, directions to the copies and to
   pairs and triples of them, the maps' own axes; rotations by ``360/n`` where
   ``n`` divides the number of copies off the axis; reflections in planes through
   the centre; the inversion). If it carries copy 0 onto every copy:

   * two or more axes of order >= 3: **tetrahedral**, **octahedral** or
     **icosahedral** (the highest order 3, 4, 5; a cube's six faces are octahedral);
   * a principal axis of order n >= 2 with a mirror plane through it or a half-turn
     axis across it: **dihedral D_n** (a gear of n teeth; four legs at the corners
     of a rectangle are D2); without: **cyclic C_n**;
   * one mirror plane and nothing else: **reflection**; the inversion alone:
     **inversion**.
4. None of these: **mixed**.

The tolerances are ``partsym.detect.merge``'s (:data:`~partsym.detect.merge.ANGLE_TOL`
for axes, :data:`~partsym.detect.merge.SCALE_TOL`) and, for points, the larger of
:data:`MATCH_SPACINGS` cloud spacings and :data:`RADIUS_SHARE` of a copy's radius
(approximate copies within δ_sim differ by a few per cent of their size).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from partsym.detect.merge import ANGLE_TOL, SCALE_TOL

#: Share of each copy's points that a map must carry onto the copies.
INSIDE = 0.8
#: ... of which at least this share onto one copy, its image (grown copies overlap
#: where they meet, and their boundaries are not exact).
ONE_COPY = 0.5
#: Point tolerance in median cloud spacings (as region growing's matches).
MATCH_SPACINGS = 3.0
#: ... or this share of the copies' median radius, whichever is larger.
RADIUS_SHARE = 0.06
#: Centroids of mapped copies may sit this share of a copy's radius off (the
#: cheap test before the points are compared).
CENTROID_SHARE = 0.25
#: Points per copy used in the tests (an even stride through the copy).
SAMPLE = 256
#: Copies above which triples of copies no longer propose axes (their count grows
#: as the cube of the copies; a polyhedral arrangement has few copies).
TRIPLES_UP_TO = 12

KINDS = (
    "reflection",
    "cyclic",
    "dihedral",
    "tetrahedral",
    "octahedral",
    "icosahedral",
    "inversion",
    "translation",
    "helical",
    "scale",
    "mixed",
)


@dataclass(frozen=True)
class Plane:
    """The plane ``normal . x = offset`` (cloud coordinates, unit normal)."""

    normal: tuple[float, float, float]
    offset: float


@dataclass(frozen=True)
class SymmetryGroup:
    """The named group of one symmetry's copies (module notes).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    name : str
        What a person reads: ``"dihedral D10"``, ``"cyclic C4"``, ``"reflection"``,
        ``"translation"``, ``"translation grid 2x3"``, ``"translations"``, ``"octahedral"``,
        ``"scale 1.6"``, ``"mixed"``.
    copies : int
        Number of copies.
    order : int or None
        n of C_n / D_n; the highest rotation order of a polyhedral group.
    axis, point : tuple of 3 floats or None
        The principal (or screw) axis: unit direction and a point on it.
    planes : tuple of Plane
        Mirror planes of the point group.
    rotations : tuple of (axis, order)
        Every rotation axis found with its order (through ``point``).
    steps : tuple of 3-float tuples
        The translation (one: a row; two: a grid) or the screw's slide vector.
    counts : tuple of int
        Copies along each step.
    angle_deg : float or None
        The screw's turn per copy.
    scales : tuple of float
        Scale of each copy against copy 0 (``kind == "scale"``).
    elements : int
        Distinct permutations of the copies that the maps found generate (the
        identity included): 2n for the D_n of n teeth, 24 for a cube's faces.
    tolerance : float
        The point tolerance used (cloud units).
    """

    kind: str
    name: str
    copies: int
    order: int | None = None
    axis: tuple[float, float, float] | None = None
    point: tuple[float, float, float] | None = None
    planes: tuple[Plane, ...] = ()
    rotations: tuple[tuple[tuple[float, float, float], int], ...] = ()
    steps: tuple[tuple[float, float, float], ...] = ()
    counts: tuple[int, ...] = ()
    angle_deg: float | None = None
    scales: tuple[float, ...] = ()
    elements: int = 1
    tolerance: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        """JSON form (``symmetries.json``'s ``group``; docs/detect.md)."""
        out: dict[str, Any] = {"kind": self.kind, "name": self.name, "copies": self.copies,
                               "elements": self.elements}  # fmt: skip
        if self.order is not None:
            out["order"] = self.order
        if self.axis is not None:
            out["axis"] = list(self.axis)
            out["point"] = list(self.point) if self.point is not None else None
        if self.planes:
            out["planes"] = [{"normal": list(p.normal), "offset": p.offset} for p in self.planes]
        if self.rotations:
            out["rotations"] = [{"axis": list(a), "order": n} for a, n in self.rotations]
        if self.steps:
            out["steps"] = [list(s) for s in self.steps]
            out["counts"] = list(self.counts)
        if self.angle_deg is not None:
            out["angle_deg"] = self.angle_deg
        if self.scales:
            out["scales"] = list(self.scales)
        out["tolerance"] = self.tolerance
        return out


def _vec(v: np.ndarray) -> tuple[float, float, float]:
    return (round(float(v[0]), 6), round(float(v[1]), 6), round(float(v[2]), 6))


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if n < 1e-9 else v / n


def _canonical(axis: np.ndarray) -> np.ndarray:
    """The direction with its largest component positive (a line has two)."""
    return axis if axis[np.argmax(np.abs(axis))] > 0 else -axis


def rotation_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about a unit axis."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _affine(linear: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """4 x 4 map ``x -> linear (x - centre) + centre``."""
    m = np.eye(4)
    m[:3, :3] = linear
    m[:3, 3] = centre - linear @ centre
    return m


def _shift(vector: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = vector
    return m


class _Copies:
    """The copies' point samples, their union's tree and the map tests."""

    def __init__(self, points: np.ndarray, regions: Sequence[np.ndarray], spacing: float):
        self.samples = [points[np.asarray(r)[:: max(1, len(r) // SAMPLE)]] for r in regions]
        self.centroids = np.array([s.mean(axis=0) for s in self.samples])
        radii = [float(np.linalg.norm(s - c, axis=1).max()) for s, c in
                 zip(self.samples, self.centroids, strict=True)]  # fmt: skip
        self.radius = float(np.median(radii))
        self.tolerance = max(MATCH_SPACINGS * spacing, RADIUS_SHARE * self.radius)
        self.centroid_tolerance = self.tolerance + CENTROID_SHARE * self.radius
        union = [points[np.asarray(r)] for r in regions]
        self.owner = np.concatenate([np.full(len(u), i) for i, u in enumerate(union)])
        self.tree = cKDTree(np.concatenate(union))
        self.trees = [cKDTree(u) for u in union]
        self.n = len(regions)

    def refined_shift(self, a: int, b: int, iterations: int = 8) -> np.ndarray:
        """The translation carrying copy ``a`` onto copy ``b``: centroid difference, then
        translation-only ICP (grown copies' centroids are a few per cent off)."""
        step = self.centroids[b] - self.centroids[a]
        for _ in range(iterations):
            moved = self.samples[a] + step
            distance, index = self.trees[b].query(moved)
            near = distance <= np.quantile(distance, INSIDE)
            nearest = self.trees[b].data[index[near]]
            update = np.mean(nearest - moved[near], axis=0)
            step = step + update
            if np.linalg.norm(update) < 1e-3 * self.radius:
                break
        return step

    def centroid_image(self, m: np.ndarray) -> np.ndarray:
        """Per copy the copy whose centroid its moved centroid meets, or -1."""
        moved = self.centroids @ m[:3, :3].T + m[:3, 3]
        gap = np.linalg.norm(moved[:, None] - self.centroids[None], axis=2)
        image = np.argmin(gap, axis=1)
        image[gap[np.arange(self.n), image] > self.centroid_tolerance] = -1
        return image

    def image(self, m: np.ndarray, copy: int) -> int:
        """The copy that ``m`` carries copy ``copy`` onto, or -1 (module notes)."""
        moved = self.samples[copy] @ m[:3, :3].T + m[:3, 3]
        distance, index = self.tree.query(moved, distance_upper_bound=self.tolerance)
        hit = np.isfinite(distance)
        if hit.mean() < INSIDE:
            return -1
        owners = np.bincount(self.owner[index[hit]], minlength=self.n)
        best = int(np.argmax(owners))
        return best if owners[best] >= ONE_COPY * len(moved) else -1

    def permutation(self, m: np.ndarray) -> np.ndarray | None:
        """The permutation ``m`` makes of the copies, or None where it is none."""
        guess = self.centroid_image(m)
        if (guess < 0).any() or len(set(guess.tolist())) < self.n:
            return None
        images = np.array([self.image(m, i) for i in range(self.n)])
        if (images < 0).any() or len(set(images.tolist())) < self.n:
            return None
        return images

    def chain(self, m: np.ndarray) -> list[int] | None:
        """Copies in the order ``m`` carries each onto the next, if it strings all of them."""
        guess = self.centroid_image(m)
        successor = np.full(self.n, -1)
        for i in range(self.n):
            if guess[i] >= 0 and guess[i] != i:
                successor[i] = self.image(m, i)
        targets = successor[successor >= 0]
        if len(targets) != self.n - 1 or len(set(targets.tolist())) != self.n - 1:
            return None
        first = [i for i in range(self.n) if i not in set(targets.tolist())]
        if len(first) != 1:
            return None
        order = [first[0]]
        while successor[order[-1]] >= 0 and len(order) <= self.n:
            order.append(int(successor[order[-1]]))
        return order if len(order) == self.n else None


def _scales(transforms: np.ndarray) -> np.ndarray:
    return np.cbrt(np.abs(np.linalg.det(transforms[:, :3, :3])))


def identify_group(
    points: np.ndarray,
    regions: Sequence[np.ndarray],
    transforms: np.ndarray,
    spacing: float,
) -> SymmetryGroup:
    """Name the group of one symmetry's copies (module notes).

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    regions : sequence of (m_i,) int
        The copies as cloud indices (the grown regions where there are some).
    transforms : (R, 4, 4) float
        Copy 0 onto each copy (the first the identity).
    spacing : float
        The cloud's median point spacing.

    Returns
    -------
    SymmetryGroup
    """
    points = np.asarray(points, dtype=np.float64)
    transforms = np.asarray(transforms, dtype=np.float64)
    n_copies = len(regions)
    if n_copies != len(transforms):
        raise ValueError(f"{n_copies} regions but {len(transforms)} transforms")
    scales = _scales(transforms)
    if np.any(np.abs(scales / scales[0] - 1.0) > SCALE_TOL):
        # factors against the smallest copy, so that they read as enlargements
        relative = scales / scales.min()
        shown = sorted({round(float(s), 2) for s in relative if s > 1 + SCALE_TOL})
        return SymmetryGroup(
            "scale", "scale " + ", ".join(f"{s:g}" for s in shown), n_copies,
            scales=tuple(round(float(s), 6) for s in scales / scales[0]),
        )  # fmt: skip
    nonempty = [np.asarray(r) for r in regions]
    if n_copies < 2 or any(len(r) == 0 for r in nonempty):
        return SymmetryGroup("mixed", "mixed", n_copies)
    copies = _Copies(points, nonempty, spacing)
    tol = round(copies.tolerance, 6)
    chained = _chains(copies, transforms)
    if chained is not None:
        return _with_tolerance(chained, tol)
    group = _point_group(copies, transforms)
    if group is not None:
        return _with_tolerance(group, tol)
    grid = _grid(copies)
    if grid is not None:
        return _with_tolerance(grid, tol)
    scattered = _translated(copies)
    if scattered is not None:
        return _with_tolerance(scattered, tol)
    return SymmetryGroup("mixed", "mixed", n_copies, tolerance=tol)


def _translated(copies: _Copies) -> SymmetryGroup | None:
    """Copies that are copy 0 moved without turning, in no row or grid: ``translations``."""
    offsets = []
    for j in range(1, copies.n):
        step = copies.refined_shift(0, j)
        if copies.image(_shift(step), 0) != j:
            return None
        offsets.append(_vec(step))
    return SymmetryGroup("translation", "translations", copies.n, steps=tuple(offsets),
                         elements=copies.n)  # fmt: skip


def _with_tolerance(group: SymmetryGroup, tolerance: float) -> SymmetryGroup:
    return SymmetryGroup(**{**group.__dict__, "tolerance": tolerance})


# ------------------------------------------------------------ rows and screws
def _chains(copies: _Copies, transforms: np.ndarray) -> SymmetryGroup | None:
    """A translation or screw carrying each copy onto the next, stringing all of them."""
    c = copies.centroids
    n = copies.n
    # the row's step: the shortest centroid differences, refined, both ways round
    pairs = sorted(itertools.permutations(range(n), 2),
                   key=lambda p: float(np.linalg.norm(c[p[1]] - c[p[0]])))  # fmt: skip
    tried: list[np.ndarray] = []
    for a, b in pairs:
        if np.linalg.norm(c[b] - c[a]) <= copies.centroid_tolerance:
            continue  # overlapping copies are no row
        if any(np.linalg.norm(c[b] - c[a] - t) < copies.centroid_tolerance for t in tried):
            continue
        tried.append(c[b] - c[a])
        step = copies.refined_shift(a, b)
        order = copies.chain(_shift(step))
        if order is not None:
            return SymmetryGroup(
                "translation", "translation", n, steps=(_vec(step),), counts=(n,),
                elements=n,
            )  # fmt: skip
        if len(tried) >= 2 * n:
            break
    # screws: the maps between copies that turn and slide along their axis
    for a, b in itertools.permutations(range(n), 2):
        m = transforms[b] @ np.linalg.inv(transforms[a])
        linear = m[:3, :3] / np.cbrt(np.linalg.det(m[:3, :3]))
        if np.linalg.det(linear) < 0:
            continue
        angle = float(np.arccos(np.clip((np.trace(linear) - 1) / 2, -1, 1)))
        if angle < ANGLE_TOL:
            continue
        values, vectors = np.linalg.eig(linear)
        axis = _unit(np.real(vectors[:, np.argmin(np.abs(values - 1))]))
        if axis is None:
            continue
        slide = float(axis @ m[:3, 3])
        if abs(slide) < copies.tolerance:
            continue  # a turn: the point group's
        order = copies.chain(m)
        if order is not None:
            point = np.linalg.lstsq(linear - np.eye(3), -(m[:3, 3] - slide * axis), rcond=None)[0]
            return SymmetryGroup(
                "helical", "helical", n, axis=_vec(axis), point=_vec(point - (point @ axis) * axis),
                steps=(_vec(slide * axis),), counts=(n,), angle_deg=round(np.rad2deg(angle), 4),
                elements=n,
            )  # fmt: skip
    return None


def _grid(copies: _Copies) -> SymmetryGroup | None:
    """Two translations that carry copies onto copies and span all of them from one."""
    c = copies.centroids
    n = copies.n
    differences = sorted(
        {(j, i) for i in range(n) for j in range(n) if i != j},
        key=lambda p: float(np.linalg.norm(c[p[0]] - c[p[1]])),
    )
    valid: list[np.ndarray] = []
    for j, i in differences:
        step = c[j] - c[i]
        if any(np.linalg.norm(step - v) < copies.centroid_tolerance for v in valid):
            continue
        m = _shift(step)
        image = copies.centroid_image(m)
        moved = [k for k in range(n) if image[k] >= 0]
        if moved and all(copies.image(m, k) == image[k] for k in moved):
            valid.append(step)
        if len(valid) >= 6:
            break
    for u, v in itertools.combinations(valid, 2):
        if np.linalg.norm(np.cross(u, v)) < np.sin(ANGLE_TOL) * np.linalg.norm(u) * np.linalg.norm(
            v
        ):
            continue
        basis = np.column_stack([u, v])
        coefficients = np.linalg.lstsq(basis, (c - c[0]).T, rcond=None)[0].T
        residual = np.linalg.norm(coefficients @ basis.T - (c - c[0]), axis=1)
        rounded = np.round(coefficients)
        if residual.max() > copies.centroid_tolerance or np.abs(coefficients - rounded).max() > 0.2:
            continue
        lattice = {tuple(r) for r in rounded.astype(int).tolist()}
        a = sorted({r[0] for r in lattice})
        b = sorted({r[1] for r in lattice})
        if len(lattice) == n and len(a) * len(b) == n:
            # the longer side first
            (count_u, step_u), (count_v, step_v) = sorted(
                [(len(a), _vec(u)), (len(b), _vec(v))], key=lambda x: -x[0]
            )
            return SymmetryGroup(
                "translation", f"translation grid {count_u}x{count_v}", n,
                steps=(step_u, step_v), counts=(count_u, count_v), elements=n,
            )  # fmt: skip
    return None


# ---------------------------------------------------------------- point group
def _candidate_axes(copies: _Copies, transforms: np.ndarray) -> list[np.ndarray]:
    c = copies.centroids
    centre = c.mean(axis=0)
    arms = c - centre
    union = np.concatenate(copies.samples) - centre
    proposals: list[np.ndarray] = list(np.linalg.eigh(union.T @ union)[1].T)
    proposals += list(arms)
    proposals += [arms[i] + arms[j] for i, j in itertools.combinations(range(copies.n), 2)]
    proposals += [arms[i] - arms[j] for i, j in itertools.combinations(range(copies.n), 2)]
    proposals += [np.cross(arms[i], arms[j]) for i, j in itertools.combinations(range(copies.n), 2)]
    if copies.n <= TRIPLES_UP_TO:
        proposals += [arms[i] + arms[j] + arms[k]
                      for i, j, k in itertools.combinations(range(copies.n), 3)]  # fmt: skip
    principal = proposals[:3]
    proposals += [np.cross(p, a) for p in principal for a in arms]
    for m in transforms[1:]:
        linear = m[:3, :3] / np.cbrt(abs(np.linalg.det(m[:3, :3])))
        proper = linear if np.linalg.det(linear) > 0 else -linear
        values, vectors = np.linalg.eig(proper)
        proposals.append(np.real(vectors[:, np.argmin(np.abs(values - 1))]))
        values, vectors = np.linalg.eig(linear)
        proposals.append(np.real(vectors[:, np.argmin(np.abs(values + 1))]))
    stacked = np.array([np.asarray(p, dtype=np.float64) for p in proposals])
    norms = np.linalg.norm(stacked, axis=1)
    stacked = stacked[norms > 1e-9] / norms[norms > 1e-9, None]
    axes: list[np.ndarray] = []
    kept = np.zeros((0, 3))
    for unit in stacked:
        if not len(kept) or np.abs(kept @ unit).max() < np.cos(ANGLE_TOL):
            axes.append(_canonical(unit))
            kept = np.vstack([kept, unit])
    return axes


def _off_axis(arms: np.ndarray, axis: np.ndarray, tolerance: float) -> int:
    """Copies whose centroid is off the line through the centre along ``axis``."""
    across = arms - np.outer(arms @ axis, axis)
    return int(np.count_nonzero(np.linalg.norm(across, axis=1) > tolerance))


def _point_group(copies: _Copies, transforms: np.ndarray) -> SymmetryGroup | None:
    """The isometries about the copies' centre that permute them, named, if transitive."""
    n = copies.n
    centre = copies.centroids.mean(axis=0)
    arms = copies.centroids - centre
    axes = _candidate_axes(copies, transforms)
    permutations: list[np.ndarray] = []
    rotations: list[tuple[np.ndarray, int]] = []
    planes: list[np.ndarray] = []
    identity = np.arange(n)
    normal = _plane_normal(arms, copies.centroid_tolerance)
    for axis in axes:
        off = _off_axis(arms, axis, copies.centroid_tolerance)
        # copies in one plane turn as a plane figure does: about its normal, or by a
        # half-turn about an axis in it (a loose tolerance may pass other turns)
        planar_turn = normal is None or abs(axis @ normal) > np.cos(ANGLE_TOL)
        in_plane = normal is not None and abs(axis @ normal) < np.sin(ANGLE_TOL)
        for order in range(max(off, 2), 1, -1):
            if not planar_turn and not (in_plane and order == 2):
                continue
            if off and off % order:
                continue
            perm = copies.permutation(_affine(rotation_matrix(axis, 2 * np.pi / order), centre))
            if perm is not None:
                # a turn that keeps every copy in place says nothing of the copies
                if not np.array_equal(perm, identity):
                    rotations.append((axis, _permutation_order(perm)))
                    permutations.append(perm)
                break
        reflection = np.eye(3) - 2 * np.outer(axis, axis)
        perm = copies.permutation(_affine(reflection, centre))
        if perm is not None and not np.array_equal(perm, identity):
            planes.append(axis)
            permutations.append(perm)
    inversion = copies.permutation(_affine(-np.eye(3), centre))
    if inversion is not None and np.array_equal(inversion, identity):
        inversion = None
    if inversion is not None:
        permutations.append(inversion)
    if not permutations or not _transitive(permutations, n):
        return None
    planes_out = tuple(Plane(_vec(p), round(float(p @ centre), 6)) for p in planes)
    rotations_out = tuple((_vec(a), k) for a, k in rotations)
    elements = _closure_size(permutations, n)
    if elements == 2:
        # two copies (or pairs) swapped: name the simplest map that swaps them
        if planes:
            return SymmetryGroup("reflection", "reflection", n, planes=planes_out[:1],
                                 elements=2)  # fmt: skip
        if rotations:
            axis = rotations[0][0]
            return SymmetryGroup("cyclic", "cyclic C2", n, order=2, axis=_vec(axis),
                                 point=_vec(centre), rotations=rotations_out[:1],
                                 elements=2)  # fmt: skip
        return SymmetryGroup("inversion", "inversion", n, point=_vec(centre), elements=2)
    high = [k for _, k in rotations if k >= 3]
    if len(high) >= 2:
        top = max(high)
        kind = {5: "icosahedral", 4: "octahedral"}.get(top, "tetrahedral")
        return SymmetryGroup(kind, kind, n, order=top, point=_vec(centre), planes=planes_out,
                             rotations=rotations_out, elements=elements)  # fmt: skip
    if rotations:
        axis, order = _principal(rotations, arms, copies.centroid_tolerance)
        flips = [p for p in planes if abs(p @ axis) < np.sin(ANGLE_TOL)] + [
            a for a, k in rotations if k == 2 and abs(a @ axis) < np.sin(ANGLE_TOL)
        ]
        kind = "dihedral" if flips else "cyclic"
        letter = "D" if flips else "C"
        return SymmetryGroup(
            kind, f"{kind} {letter}{order}", n, order=order, axis=_vec(axis), point=_vec(centre),
            planes=planes_out, rotations=rotations_out, elements=elements,
        )  # fmt: skip
    if planes:
        return SymmetryGroup("reflection", "reflection", n, planes=planes_out, elements=elements)
    return SymmetryGroup("inversion", "inversion", n, point=_vec(centre), elements=elements)


def _plane_normal(arms: np.ndarray, tolerance: float) -> np.ndarray | None:
    """The normal of the plane the copies' centroids lie in (within ``tolerance``), if
    they do and span it (None for copies in space, or on a line)."""
    if len(arms) < 3:
        return None
    _, singular, vt = np.linalg.svd(arms, full_matrices=False)
    spread = np.abs(arms @ vt[2]).max()
    if spread > tolerance or singular[1] < 1e-9:
        return None
    return vt[2]


def _permutation_order(perm: np.ndarray) -> int:
    """The order of a permutation (the lcm of its cycle lengths)."""
    seen = np.zeros(len(perm), dtype=bool)
    order = 1
    for start in range(len(perm)):
        length, i = 0, start
        while not seen[i]:
            seen[i] = True
            i = int(perm[i])
            length += 1
        if length:
            order = int(np.lcm(order, length))
    return order


def _principal(
    rotations: list[tuple[np.ndarray, int]], arms: np.ndarray, tolerance: float
) -> tuple[np.ndarray, int]:
    """The axis of highest order; among half-turns, the one across the copies' plane."""
    top = max(k for _, k in rotations)
    best = [a for a, k in rotations if k == top]
    if len(best) > 1:
        # the copies' spread along each axis: legs on a rectangle lie across the vertical
        best.sort(key=lambda a: float(np.ptp(arms @ a)))
    return best[0], top


def _transitive(permutations: list[np.ndarray], n: int) -> bool:
    """Whether the group the permutations generate carries copy 0 onto every copy."""
    reached = {0}
    frontier = [0]
    while frontier:
        i = frontier.pop()
        for perm in permutations:
            j = int(perm[i])
            if j not in reached:
                reached.add(j)
                frontier.append(j)
    return len(reached) == n


def _closure_size(permutations: list[np.ndarray], n: int, limit: int = 240) -> int:
    """Order of the permutation group generated (at most ``limit``, the icosahedral's 120 x 2)."""
    identity = tuple(range(n))
    seen = {identity}
    frontier = [identity]
    generators = [tuple(int(x) for x in p) for p in permutations]
    while frontier and len(seen) < limit:
        current = frontier.pop()
        for g in generators:
            composed = tuple(g[current[i]] for i in range(n))
            if composed not in seen:
                seen.add(composed)
                frontier.append(composed)
    return len(seen)
