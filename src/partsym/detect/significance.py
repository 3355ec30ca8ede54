"""Copies by design told from likenesses: a measured significance per symmetry.

d_ICP within δ_sim says that two regions are alike; it does not say that they
are copies. Any two stretches of a flat board, of an extruded profile, of a
cylinder or of a smooth rounded body are alike, and the detector reports them
as "symmetries" a person would not list (a table top cut into patches, a
bunny's haunch against its back). What tells them apart is that such a region is
alike not only to its copies but to itself *moved*: it slides along the surface.
A copy by design sits in a discrete place: moved, it leaves the surface, and
ICP pulls it back.

**Continuous symmetries.** A spring's turns and a surface of revolution's
sectors slide too: their symmetry is continuous, a screw or a turn, and a person
lists it. They are told from a board or an extruded profile by turning copy 0
about the symmetry's axis (its group's turn or screw axis, or a row's step
through copy 0) by :data:`TURN_DEG` one way or the other: a helix turned is the helix moved
along itself, a straight profile turned leaves the surface. Such copies are not a
likeness (``continuous``).

**The test** (on up to :data:`PROBED_COPIES` copies, grown where growth ran).
Each copy is moved along each of its three principal axes, both ways, by
:data:`SLIDE_SHARE` of its radius, and half-way towards its
:data:`HALFWAY_COPIES` nearest copies (copies along an extruded profile are one
slide apart: half-way, the copy is still on the surface), then refined by :data:`ICP_STEPS` rigid
point-to-point ICP iterations onto the whole cloud. It *slides* when it ends at
least half the move away from where it started, not on another copy (its
centroid farther than :data:`SAME_PLACE` of a radius from theirs), with at least
:data:`ON_SURFACE` of its points on the surface: within the point tolerance of
the cloud (:mod:`partsym.detect.groups`'s: 3 spacings or 6 % of a copy's radius)
and, where the cloud has normals, with a normal within :data:`NORMAL_DEG` of one
of its :data:`NORMAL_NEIGHBOURS` nearest points' (a thin leg slid into itself
lies within the tolerance of its own walls, but across them). ``slide`` is the largest share on
the surface over the slides found (0 where none); a symmetry whose copies slide
(the median over the probed copies) is a **likeness**.

Copies each (at least :data:`ONE_PIECE` of it) on a mesh piece of its own
(connected through shared edges: :func:`partsym.geometry.pieces.piece_labels`)
are copies by design whatever their slide: a modeller made them apart (three
equal boxes whose detected regions are stretches of the boxes, which slide
along them). Point input has no pieces.

A second, simpler case: copies whose centroids lie within :data:`SAME_PLACE` of
their radius of each other (the median over pairs) are not copies side by side
but one part's own symmetry split into interleaved regions (a table top's upper
and lower halves, related by a half-turn of the board). Copies at other scales
are exempt: concentric copies of different sizes are a scale symmetry.

``detect.likenesses`` (``partsym detect --likenesses``) decides what is reported:
``last`` (default) reports likenesses after the symmetries, marked; ``drop``
leaves them out (counted in ``counts.likenesses``); ``keep`` does not test.
Ranked last rather than left out by default: the test is a heuristic, and a
likeness ranked last and marked costs a user less than a symmetry left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from partsym.detect.groups import MATCH_SPACINGS, RADIUS_SHARE, rotation_matrix
from partsym.detect.merge import SCALE_TOL

#: The move, as a share of the copy's radius (its largest distance from its centroid).
SLIDE_SHARE = 0.5
#: Share of the moved copy's points on the surface (within the tolerance, normals
#: agreeing) for a slide: a flat or extruded stretch keeps nearly all (0.99-1.0), the
#: front half of a channel, its end cap included, 0.92; a table's box leg slid along
#: itself 0.85, a thin round leg 0.87, a gear's sector 0.64.
ON_SURFACE = 0.9
#: Rigid ICP iterations after the move (enough to pull a discrete copy back).
ICP_STEPS = 10
#: A moved point is on the surface when its normal is within this of the nearest
#: point's (degrees; normals' signs are not used).
NORMAL_DEG = 30.0
#: Nearest cloud points whose normals a moved point is compared with.
NORMAL_NEIGHBOURS = 4
#: The turn about the symmetry's axis that tells a continuous symmetry (degrees).
TURN_DEG = 30.0
#: Nearest other copies towards which a copy is also moved, half-way.
HALFWAY_COPIES = 2
#: Copies probed (the first ones).
PROBED_COPIES = 3
#: Points of a copy used (an even stride).
SAMPLE = 384
#: Centroid distance, as a share of the copies' radius, below which copies share a place.
SAME_PLACE = 0.25

#: Share of a copy on one piece for it to count as on that piece.
ONE_PIECE = 0.9

LIKENESS_MODES = ("drop", "last", "keep")


@dataclass(frozen=True)
class Significance:
    """Whether a symmetry's copies are copies by design (module notes).

    Attributes
    ----------
    slide : float
        The largest share of a copy's points left on the surface by a move that
        ICP does not undo (the median over the probed copies); 0 where every move
        is pulled back or lands on another copy.
    separation : float
        Median distance between copy centroids over the copies' median radius.
    likeness : bool
        The copies slide along the surface (``slide >= ON_SURFACE``), or share a place.
    reason : str or None
        ``"copies slide along the surface"``, ``"copies share one place"`` or None.
    continuous : bool
        The copies slide, and turn about the symmetry's axis onto the surface as
        well: a continuous turn or screw (a spring, a surface of revolution), which
        a person lists; not a likeness.
    """

    slide: float
    separation: float
    likeness: bool
    reason: str | None
    continuous: bool = False

    def record(self) -> dict:
        """JSON form (``symmetries.json``'s ``significance``)."""
        return {
            "slide": round(self.slide, 4),
            "separation": round(self.separation, 4),
            "likeness": self.likeness,
            "reason": self.reason,
            "continuous": self.continuous,
        }


def _procrustes(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation and translation carrying ``source`` onto ``target`` (least squares)."""
    a, b = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - a).T @ (target - b))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rotation, b - rotation @ a


class _Surface:
    """The cloud a moved copy is checked against: where its points and normals land."""

    def __init__(self, tree: cKDTree, normals: np.ndarray | None, tolerance: float):
        self.tree, self.normals, self.tolerance = tree, normals, tolerance

    def settle(self, moved: np.ndarray, normals: np.ndarray | None):
        """:data:`ICP_STEPS` rigid ICP steps onto the cloud; the normals turn along."""
        for _ in range(ICP_STEPS):
            _, nearest = self.tree.query(moved)
            rotation, translation = _procrustes(moved, self.tree.data[nearest])
            moved = moved @ rotation.T + translation
            normals = None if normals is None else normals @ rotation.T
        return moved, normals

    def share_on(self, moved: np.ndarray, normals: np.ndarray | None) -> float:
        """Share of the points within the tolerance of the cloud with a normal within
        :data:`NORMAL_DEG` of one of their :data:`NORMAL_NEIGHBOURS` nearest points'
        there (a thin leg slid into itself lies within the tolerance of its walls,
        but across them; near a crease either face's normal will do)."""
        if normals is None or self.normals is None:
            distance, _ = self.tree.query(moved, distance_upper_bound=self.tolerance)
            return float(np.isfinite(distance).mean())
        distance, nearest = self.tree.query(
            moved, k=NORMAL_NEIGHBOURS, distance_upper_bound=self.tolerance
        )
        near = np.isfinite(distance)
        index = np.where(near, nearest, 0)
        cosine = np.abs(np.einsum("nkd,nd->nk", self.normals[index], normals))
        agree = near & (cosine >= np.cos(np.deg2rad(NORMAL_DEG)))
        return float(agree.any(axis=1).mean())


def _slide(
    surface: _Surface,
    centroids: np.ndarray,
    copy: np.ndarray,
    normals: np.ndarray | None,
    index: int,
) -> float:
    """The largest on-surface share of a slide of one copy (0 where it does not slide)."""
    centre = copy.mean(axis=0)
    radius = float(np.linalg.norm(copy - centre, axis=1).max())
    axes = np.linalg.eigh(np.cov((copy - centre).T))[1].T
    moves = [sign * SLIDE_SHARE * radius * axis for axis in axes for sign in (1.0, -1.0)]
    # half-way to the nearest copies: an extruded profile's copies are one slide apart
    others = np.delete(centroids, index, axis=0)
    for j in np.argsort(np.linalg.norm(others - centre, axis=1))[:HALFWAY_COPIES]:
        moves.append(0.5 * (others[j] - centre))
    best = 0.0
    for move in moves:
        moved, turned = surface.settle(copy + move, normals)
        if np.linalg.norm(moved.mean(axis=0) - centre) < 0.5 * np.linalg.norm(move):
            continue  # pulled back: a discrete place
        landed = moved.mean(axis=0)
        if len(others) and np.linalg.norm(others - landed, axis=1).min() < SAME_PLACE * radius:
            continue  # pulled onto another copy: the symmetry's own map
        best = max(best, surface.share_on(moved, turned))
    return best


def _turns_on_surface(
    surface: _Surface,
    centroids: np.ndarray,
    copy: np.ndarray,
    normals: np.ndarray | None,
    index: int,
    axis: tuple[np.ndarray, np.ndarray],
) -> bool:
    """Whether a copy turned about the axis, one way or the other, stays on the surface
    away from where it was (module notes: a helix's turn turned is the helix moved
    along it; the other way it runs off the helix's end)."""
    direction = np.asarray(axis[0], dtype=np.float64)
    direction = direction / np.linalg.norm(direction)
    point = np.asarray(axis[1], dtype=np.float64)
    centre = copy.mean(axis=0)
    radius = float(np.linalg.norm(copy - centre, axis=1).max())
    others = np.delete(centroids, index, axis=0)
    for angle in (np.deg2rad(TURN_DEG), -np.deg2rad(TURN_DEG)):
        turn = rotation_matrix(direction, angle)
        moved, turned = surface.settle(
            (copy - point) @ turn.T + point, None if normals is None else normals @ turn.T
        )
        if np.mean(np.linalg.norm(moved - copy, axis=1)) < 0.25 * radius:
            continue  # pulled back
        landed = moved.mean(axis=0)
        if len(others) and np.linalg.norm(others - landed, axis=1).min() < SAME_PLACE * radius:
            continue  # onto another copy
        if surface.share_on(moved, turned) >= ON_SURFACE:
            return True
    return False


def significance(
    points: np.ndarray,
    copies: Sequence[np.ndarray],
    transforms: np.ndarray,
    spacing: float,
    tree: cKDTree | None = None,
    component: np.ndarray | None = None,
    axis: tuple[np.ndarray, np.ndarray] | None = None,
    normals: np.ndarray | None = None,
) -> Significance:
    """Measure whether a symmetry's copies are copies by design (module notes).

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    copies : sequence of (m_i,) int
        The copies as cloud indices (grown where growth ran).
    transforms : (R, 4, 4) float
        Copy 0 onto each copy.
    spacing : float
        The cloud's median point spacing.
    tree : cKDTree, optional
        Of ``points`` (built here when not given).
    component : (n,) int, optional
        The mesh piece of every point (connected through shared edges); copies
        each on a piece of its own are copies by design whatever their slide.
    axis : (direction, point), optional
        The symmetry's axis (of its group: a turn's, a screw's, or a row's step
        through copy 0): copies that slide and also turn about it onto the surface
        have a continuous symmetry (a spring's turns), not a likeness.
    normals : (n, 3) float, optional
        The cloud's unit normals: a moved point is on the surface only where its
        normal agrees with the nearest point's.

    Returns
    -------
    Significance
    """
    points = np.asarray(points, dtype=np.float64)
    tree = cKDTree(points) if tree is None else tree
    copies = [np.asarray(c, dtype=np.int64) for c in copies]
    if len(copies) < 2 or any(len(c) < 4 for c in copies):
        return Significance(0.0, 0.0, False, None)
    strided = [c[:: max(1, len(c) // SAMPLE)] for c in copies]
    samples = [points[c] for c in strided]
    sample_normals = [None if normals is None else np.asarray(normals)[c] for c in strided]
    centroids = np.array([s.mean(axis=0) for s in samples])
    radii = [
        float(np.linalg.norm(s - c, axis=1).max()) for s, c in zip(samples, centroids, strict=True)
    ]
    radius = float(np.median(radii))
    tolerance = max(MATCH_SPACINGS * spacing, RADIUS_SHARE * radius)
    gaps = [
        float(np.linalg.norm(centroids[i] - centroids[j]))
        for i in range(len(copies))
        for j in range(i + 1, len(copies))
    ]
    separation = float(np.median(gaps)) / max(radius, 1e-12)
    scales = np.cbrt(np.abs(np.linalg.det(np.asarray(transforms)[:, :3, :3])))
    isometric = bool(np.all(np.abs(scales / scales[0] - 1.0) <= SCALE_TOL))
    surface = _Surface(tree, None if normals is None else np.asarray(normals), tolerance)
    slides = [
        _slide(surface, centroids, samples[j], sample_normals[j], j)
        for j in range(min(PROBED_COPIES, len(copies)))
    ]
    slide = float(np.median(slides))
    if component is not None and _on_separate_pieces(copies, component):
        return Significance(slide, separation, False, None)
    if slide >= ON_SURFACE:
        if axis is not None and _turns_on_surface(
            surface, centroids, samples[0], sample_normals[0], 0, axis
        ):
            return Significance(slide, separation, False, None, continuous=True)
        return Significance(slide, separation, True, "copies slide along the surface")
    if isometric and separation < SAME_PLACE:
        return Significance(slide, separation, True, "copies share one place")
    return Significance(slide, separation, False, None)


def _on_separate_pieces(copies: Sequence[np.ndarray], component: np.ndarray) -> bool:
    """Whether every copy lies (at least :data:`ONE_PIECE` of it) on a piece no other copy is on."""
    owners = []
    for copy in copies:
        counts = np.bincount(component[copy])
        best = int(np.argmax(counts))
        if counts[best] < ONE_PIECE * len(copy):
            return False
        owners.append(best)
    return len(set(owners)) == len(owners)


def mark_likenesses(
    points: np.ndarray,
    symmetries: list,
    spacing: float,
    point_piece: np.ndarray | None = None,
    normals: np.ndarray | None = None,
) -> list:
    """Set every symmetry's ``significance`` (grown copies where growth ran).

    ``point_piece``: the mesh piece of every point
    (:attr:`partsym.geometry.pieces.PieceSampler.point_piece`); None for point input.
    ``normals``: the cloud's ``(n, 3)`` unit normals.

    Returns
    -------
    list of Symmetry
        The same objects.
    """
    tree = cKDTree(np.asarray(points, dtype=np.float64))
    for symmetry in symmetries:
        symmetry.significance = significance(
            points, symmetry.copies, symmetry.transforms, spacing, tree, point_piece,
            _axis(points, symmetry), normals,
        )  # fmt: skip
    return symmetries


def _axis(points: np.ndarray, symmetry) -> tuple[np.ndarray, np.ndarray] | None:
    """The symmetry's axis from its group (named first): a turn's or screw's axis line,
    or a row's step through copy 0's centroid; None otherwise."""
    group = symmetry.group
    if group is None:
        return None
    if group.axis is not None and group.point is not None:
        return np.asarray(group.axis), np.asarray(group.point)
    if group.kind == "translation" and len(group.steps) == 1:
        centre = np.asarray(points)[np.asarray(symmetry.copies[0])].mean(axis=0)
        return np.asarray(group.steps[0]), centre
    return None
