"""Copies by design told from likenesses: a measured significance per symmetry.

d_ICP within δ_sim says that two regions are alike; it does not say that they
are copies. Any two stretches of a flat board, of an extruded profile, of a
cylinder or of a smooth rounded body are alike, and the detector reports them
as "symmetries" a person would not list (a table top cut into patches, a
bunny's haunch against its back). What tells them apart is that such a region is
alike not only to its copies but to itself *moved*: it slides along the surface.
A copy by design sits in a discrete place: moved, it leaves the surface, and
ICP pulls it back.

**The test** (on up to :data:`PROBED_COPIES` copies, grown where growth ran).
Each copy is moved along each of its three principal axes, both ways, by
:data:`SLIDE_SHARE` of its radius, and half-way towards its
:data:`HALFWAY_COPIES` nearest copies (copies along an extruded profile are one
slide apart: half-way, the copy is still on the surface), then refined by :data:`ICP_STEPS` rigid
point-to-point ICP iterations onto the whole cloud. It *slides* when it ends at
least half the move away from where it started, not on another copy (its
centroid farther than :data:`SAME_PLACE` of a radius from theirs), with at least
:data:`ON_SURFACE` of its points within the point tolerance of the cloud
(:mod:`partsym.detect.groups`'s: 3 spacings or 6 % of a copy's radius). ``slide`` is the largest share on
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
``drop`` (default) leaves likenesses out (counted in ``counts.likenesses``);
``last`` reports them after the symmetries, marked; ``keep`` does not test.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from partsym.detect.groups import MATCH_SPACINGS, RADIUS_SHARE
from partsym.detect.merge import SCALE_TOL

#: The move, as a share of the copy's radius (its largest distance from its centroid).
SLIDE_SHARE = 0.5
#: Share of the moved copy's points within the tolerance of the cloud for a slide:
#: a flat or extruded stretch keeps all of them (1.0); a table's box leg slid along
#: itself keeps 0.92 (its end leaves the surface), a gear's sector 0.76.
ON_SURFACE = 0.97
#: Rigid ICP iterations after the move (enough to pull a discrete copy back).
ICP_STEPS = 10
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
    """

    slide: float
    separation: float
    likeness: bool
    reason: str | None

    def record(self) -> dict:
        """JSON form (``symmetries.json``'s ``significance``)."""
        return {
            "slide": round(self.slide, 4),
            "separation": round(self.separation, 4),
            "likeness": self.likeness,
            "reason": self.reason,
        }


def _procrustes(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation and translation carrying ``source`` onto ``target`` (least squares)."""
    a, b = source.mean(axis=0), target.mean(axis=0)
    u, _, vt = np.linalg.svd((source - a).T @ (target - b))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rotation = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rotation, b - rotation @ a


def _slide(
    tree: cKDTree,
    centroids: np.ndarray,
    copy: np.ndarray,
    index: int,
    tolerance: float,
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
        moved = copy + move
        for _ in range(ICP_STEPS):
            _, nearest = tree.query(moved)
            rotation, translation = _procrustes(moved, tree.data[nearest])
            moved = moved @ rotation.T + translation
        if np.linalg.norm(moved.mean(axis=0) - centre) < 0.5 * np.linalg.norm(move):
            continue  # pulled back: a discrete place
        distance, _ = tree.query(moved, distance_upper_bound=tolerance)
        on_surface = float(np.isfinite(distance).mean())
        landed = moved.mean(axis=0)
        if len(others) and np.linalg.norm(others - landed, axis=1).min() < SAME_PLACE * radius:
            continue  # pulled onto another copy: the symmetry's own map
        best = max(best, on_surface)
    return best


def significance(
    points: np.ndarray,
    copies: Sequence[np.ndarray],
    transforms: np.ndarray,
    spacing: float,
    tree: cKDTree | None = None,
    component: np.ndarray | None = None,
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

    Returns
    -------
    Significance
    """
    points = np.asarray(points, dtype=np.float64)
    tree = cKDTree(points) if tree is None else tree
    copies = [np.asarray(c, dtype=np.int64) for c in copies]
    if len(copies) < 2 or any(len(c) < 4 for c in copies):
        return Significance(0.0, 0.0, False, None)
    samples = [points[c[:: max(1, len(c) // SAMPLE)]] for c in copies]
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
    slides = [
        _slide(tree, centroids, samples[j], j, tolerance)
        for j in range(min(PROBED_COPIES, len(copies)))
    ]
    slide = float(np.median(slides))
    if component is not None and _on_separate_pieces(copies, component):
        return Significance(slide, separation, False, None)
    if slide >= ON_SURFACE:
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
    points: np.ndarray, symmetries: list, spacing: float, point_piece: np.ndarray | None = None
) -> list:
    """Set every symmetry's ``significance`` (grown copies where growth ran).

    ``point_piece``: the mesh piece of every point
    (:attr:`partsym.geometry.pieces.PieceSampler.point_piece`); None for point input.

    Returns
    -------
    list of Symmetry
        The same objects.
    """
    tree = cKDTree(np.asarray(points, dtype=np.float64))
    for symmetry in symmetries:
        symmetry.significance = significance(
            points, symmetry.copies, symmetry.transforms, spacing, tree, point_piece
        )
    return symmetries
