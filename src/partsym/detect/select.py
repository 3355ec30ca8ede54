"""Which grown symmetries to report (``detect.select``, after growing).

A highly symmetric shape gives many accepted symmetries that are one symmetry
seen from different seeds: on a cube, the discs at the face centres, the discs
across the edges and those at the corners are each a verified hypothesis, and
each grows to a partition of the cube (six faces, twelve edge cells, eight
corner cells) under the same rotations. A user asks for one answer there, and
for both where two symmetries are different (a chair's four legs under
translations and its two mirror halves).

**Rule.** Symmetries whose copies are pieces of one part (they touch, and claim
less than :data:`WHOLE` of the shape: a table top's halves; :func:`part_halves`)
rank after the others; within each set, symmetries are ranked by the share of
the shape their grown regions cover, times ``1 +`` the share of the boundaries between their regions that lie on creases
(normals turning by more than :data:`CREASE_ANGLE` across the boundary; parts
are delimited by creases, so on the cube the faces rank above the edge cells).
In that order a symmetry is left out when a kept one *explains* it: at least
:data:`INSIDE` of its grown points lie in the kept symmetry's grown points, and
either its grown copies match the kept ones one to one (IoU ≥
:data:`SAME_COPIES_IOU`: the same copies found again), or its detected copies cut across the kept grown copies (on average less
than :data:`PURE` of a region inside one kept region: another tiling of the same
surface, such as the cube's edge cells across its faces, or the similar pieces
of different sizes that a scale-invariant d_ICP also accepts there), or its isometries (transforms
between its copies of equal size, scale within ``SCALE_TOL`` of 1) each map at
least :data:`INSIDE` of the kept grown points onto themselves, within
:data:`MATCH_SPACINGS` spacings (its copies are moved by the kept symmetry's own
group). A chair's legs are not 80 % inside its mirror halves once grown, and
their translations do not map the chair onto itself, so the legs stay next to
the halves; copies at different scales only are kept unless they cut across.
An explained symmetry takes the kept one's place where it describes the same
surface in the copies a person names (:func:`_prefer_candidate`): fewer, larger
copies when each is a union of the kept copies that a symmetry of its own swaps
(a gear's eight teeth rather than the sixteen half-teeth that its mirror planes
also make copies); more, smaller copies when its maps include the kept ones and
its copies are not such halves (the teeth rather than four quarters of the gear,
related by turns by a tooth that move a quarter off itself), provided those
smaller copies are all of one size and, where they cut across the kept copies,
their boundaries do not follow the creases far less (:data:`CREASE_GAP`; a
cube's twelve edge cells, each half of two faces, do not take the faces' place; a
gear's teeth do take the place of quarters cut through teeth).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from partsym.detect.grow import CREASE_ANGLE, MATCH_SPACINGS
from partsym.detect.merge import SCALE_TOL, region_transforms
from partsym.detect.regions import copies_match

#: Share of a symmetry's grown points inside another's, and of those mapped onto
#: themselves by each of its transforms, above which the other explains it.
INSIDE = 0.8
#: Mean share of a candidate's region in one region of the kept symmetry below
#: which its copies cut across the kept copies.
PURE = 0.9
#: Grown copies matching the kept ones one to one at this IoU are the same copies.
SAME_COPIES_IOU = 0.5
#: A finer symmetry whose copies cut across the kept ones does not take their place
#: when the share of crease edges on the kept boundaries exceeds its own by more than
#: this: a cube's faces (0.63) against its edge cells (0.04); on a gear every
#: description's boundaries lie on creases alike (0.04-0.09), which decides nothing.
CREASE_GAP = 0.25
#: Neighbours per point for region boundaries.
BOUNDARY_NEIGHBOURS = 8
#: Copies claiming at least this share of the shape describe the whole of it.
WHOLE = 0.9
#: k-NN pairs closer than this many spacings join two copies that touch.
TOUCH_SPACINGS = 2.5
#: Touching copies: pairs across copies at least this share of the claimed points
#: (a table top's two halves: ~0.03; a table's four legs: 0).
TOUCHING = 0.005

Symmetry = Any


def _labels(n: int, symmetry: Symmetry, *, grown: bool = True) -> np.ndarray:
    use_growth = grown and symmetry.growth is not None
    regions = symmetry.growth.regions if use_growth else symmetry.regions
    label = np.full(n, -1, dtype=np.int64)
    for index in range(len(regions) - 1, -1, -1):
        label[regions[index]] = index
    return label


def _transforms(symmetry: Symmetry) -> np.ndarray:
    growth = symmetry.growth
    if growth is not None and growth.transforms is not None:
        return growth.transforms
    return region_transforms(symmetry.alignments)


def crease_share(label: np.ndarray, normals: np.ndarray, neighbours: np.ndarray) -> float:
    """Share of the boundary edges between two regions (k-NN pairs across two labels,
    neither ``-1``) that are creases.

    Edges to unclaimed points do not count: a symmetry that leaves whole faces out
    would otherwise be rewarded for the creases around the gaps it leaves.

    Parameters
    ----------
    label : (n,) int
        Region per point, ``-1`` outside.
    normals : (n, 3) float
        Unit normals (their sign is not used).
    neighbours : (n, k) int
        k nearest neighbours of each point (the first column the point itself).
    """
    u = np.repeat(np.arange(len(label)), neighbours.shape[1] - 1)
    v = neighbours[:, 1:].ravel()
    boundary = (label[u] != label[v]) & (label[u] >= 0) & (label[v] >= 0)
    if not boundary.any():
        return 0.0
    cosine = np.abs(np.sum(normals[u[boundary]] * normals[v[boundary]], axis=1))
    return float(np.mean(cosine < np.cos(CREASE_ANGLE)))


def part_halves(
    label: np.ndarray, neighbours: np.ndarray, points: np.ndarray, spacing: float
) -> bool:
    """Whether a symmetry's copies are pieces of one part: touching, and short of the shape.

    Copies that meet along a cut (k-NN pairs within :data:`TOUCH_SPACINGS` spacings
    joining two copies, at least :data:`TOUCHING` of the claimed points) and
    together claim less than :data:`WHOLE` of the shape split one part along a
    symmetry of its own (a table top's two halves), not copies side by side.

    Parameters
    ----------
    label : (n,) int
        Copy per point, ``-1`` outside.
    neighbours : (n, k) int
        k nearest neighbours of each point (the first column the point itself).
    points : (n, 3) float
    spacing : float
        Median point spacing.
    """
    claimed = label >= 0
    if claimed.mean() >= WHOLE:
        return False
    u = np.repeat(np.arange(len(label)), neighbours.shape[1] - 1)
    v = neighbours[:, 1:].ravel()
    near = np.linalg.norm(points[u] - points[v], axis=1) < TOUCH_SPACINGS * spacing
    across = near & (label[u] >= 0) & (label[v] >= 0) & (label[u] != label[v])
    return bool(np.count_nonzero(across) >= TOUCHING * np.count_nonzero(claimed))


def select_symmetries(
    points: np.ndarray, normals: np.ndarray, symmetries: list[Symmetry]
) -> tuple[list[Symmetry], int]:
    """Leave out the symmetries that a higher-ranked one explains (module notes).

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    normals : (n, 3) float
    symmetries : list of Symmetry
        Grown (the detected regions stand in where ``growth`` is None).

    Returns
    -------
    kept : list of Symmetry
        In rank order.
    explained : int
        How many were left out.
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if len(symmetries) < 2:
        return list(symmetries), 0
    tree = cKDTree(points)
    _, neighbours = tree.query(points, BOUNDARY_NEIGHBOURS + 1)
    spacing = float(np.median(np.linalg.norm(points[neighbours[:, 1]] - points, axis=1)))
    tolerance = MATCH_SPACINGS * spacing
    labels = [_labels(len(points), s) for s in symmetries]
    seeds = [_labels(len(points), s, grown=False) for s in symmetries]
    grown = [label >= 0 for label in labels]
    creases = [crease_share(label, normals, neighbours) for label in labels]
    score = [
        float(mask.mean()) * (1.0 + crease) for mask, crease in zip(grown, creases, strict=True)
    ]
    halves = [part_halves(label, neighbours, points, spacing) for label in labels]
    order = sorted(range(len(symmetries)), key=lambda i: (halves[i], -score[i], i))
    kept: list[int] = []
    for i in order:
        transforms = _transforms(symmetries[i])
        by = [
            k
            for k in kept
            if _explains(points, labels[k], labels[i], seeds[i], transforms, tolerance)
        ]
        if not by:
            kept.append(i)
            continue
        # the same surface in copies that are unions of the other's: keep the copies
        # a person names (module notes; _split_by_own_symmetry)
        k = by[0]
        if _prefer_candidate(
            points, labels[i], labels[k], symmetries[i], symmetries[k], tolerance,
            creases[k] - creases[i] > CREASE_GAP,
        ):  # fmt: skip
            kept[kept.index(k)] = i
    return [symmetries[i] for i in kept], len(symmetries) - len(kept)


def _prefer_candidate(
    points, candidate, kept, candidate_symmetry, kept_symmetry, tolerance, fewer_creases
) -> bool:
    """Whether an explained candidate should take the kept symmetry's place.

    Between two descriptions of one surface, the copies a person names: the
    coarser one when its copies are unions of the finer ones (share
    :data:`PURE`) that split each of them along its own symmetry (teeth over
    half-teeth); the finer one when its maps include the coarser one's (a
    subgroup: a gear's turns by a quarter among its turns by a tooth) and its
    copies do not split the coarser ones so (teeth over quarters, however the
    quarters are cut), its maps are isometries (copies at other scales say less
    than the coarser exact copies), and, where its copies cut across the coarser
    ones (they do not lie each within one, share :data:`PURE`), its region
    boundaries do not lie on creases far less often (``fewer_creases``: by more
    than :data:`CREASE_GAP`).
    """
    if candidate.max() == kept.max():
        return False
    if candidate.max() < kept.max():  # the candidate is coarser
        return _purity(candidate, kept) >= PURE and _split_by_own_symmetry(
            points, candidate, kept, _transforms(kept_symmetry), tolerance
        )
    # finer copies at other scales (a bracket's arms and half-bases, alike once scaled)
    # are a looser statement than the kept isometries, never the copies to report;
    # and finer copies that cut across the kept ones must not follow the shape's
    # creases far less (a cube's twelve edge cells, each half of two faces, are another
    # tiling of it; a gear's teeth cut across quarters that cut through teeth)
    finer = _transforms(candidate_symmetry)
    if fewer_creases and _purity(kept, candidate) < PURE:
        return False
    return (
        _isometric(finer)
        and _maps_include(points, finer, _transforms(kept_symmetry), tolerance)
        and not _split_by_own_symmetry(
            points, kept, candidate, _transforms(candidate_symmetry), tolerance
        )
    )


def _isometric(transforms: np.ndarray) -> bool:
    """Whether every map (``(R, 4, 4)``) keeps sizes, within ``SCALE_TOL``."""
    scale = np.cbrt(np.abs(np.linalg.det(transforms[:, :3, :3])))
    return bool(np.all(np.abs(scale - 1.0) < SCALE_TOL))


def _maps_include(points, larger, smaller, tolerance) -> bool:
    """Whether every map of ``smaller`` (region 0 onto each copy) is one between copies of ``larger``.

    Maps are compared by how they move 64 points spread over the shape (within
    ``tolerance``): ``T_j`` of ``smaller`` must match some ``T_b T_a^-1`` of ``larger``.
    """
    probe = points[:: max(1, len(points) // 64)]
    inverses = np.linalg.inv(larger)
    between = [larger[b] @ inverses[a] for a in range(len(larger)) for b in range(len(larger))]
    moved = np.stack([probe @ m[:3, :3].T + m[:3, 3] for m in between])  # (M, p, 3)
    for m in smaller[1:]:
        target = probe @ m[:3, :3].T + m[:3, 3]
        if np.linalg.norm(moved - target, axis=2).max(axis=1).min() > tolerance:
            return False
    return True


def _split_by_own_symmetry(
    points: np.ndarray,
    coarse: np.ndarray,
    fine: np.ndarray,
    fine_transforms: np.ndarray,
    tolerance: float,
) -> bool:
    """Whether the fine copies inside coarse copy 0 are its halves under its own symmetry.

    A gear's tooth is the union of two half-teeth that its mirror plane swaps, and
    that mirror carries the tooth onto itself: the half-teeth split a copy along a
    symmetry of the copy, and the tooth is the piece to report. A quarter of the
    gear is the union of two teeth too, but the turn by one tooth that carries one
    onto the other moves the quarter half off itself: the teeth are the copies,
    the quarters only groups of them. Checked on coarse copy 0 and the two fine
    copies with most points in it: the map between those (``T_b T_a^-1``) must
    carry :data:`INSIDE` of the coarse copy's points onto it, within ``tolerance``.
    """
    copy = coarse == 0
    owners = fine[copy]
    counts = np.bincount(owners[owners >= 0], minlength=int(fine.max()) + 1)
    if np.count_nonzero(counts) < 2:
        return False
    a, b = np.argsort(-counts, kind="stable")[:2]
    m = fine_transforms[b] @ np.linalg.inv(fine_transforms[a])
    area = points[copy]
    distance, _ = cKDTree(area).query(area @ m[:3, :3].T + m[:3, 3], distance_upper_bound=tolerance)
    return bool(np.mean(np.isfinite(distance)) >= INSIDE)


def _regions(label: np.ndarray) -> list[np.ndarray]:
    return [np.flatnonzero(label == index) for index in range(int(label.max()) + 1)]


def _purity(kept: np.ndarray, candidate: np.ndarray) -> float:
    """Mean share of a candidate region's points in its main region of the kept symmetry."""
    shares = []
    for index in range(int(candidate.max()) + 1):
        owners = kept[candidate == index]
        inside = owners[owners >= 0]
        shares.append(np.bincount(inside).max() / len(owners) if len(inside) else 0.0)
    return float(np.mean(shares))


def _explains(
    points: np.ndarray,
    kept: np.ndarray,
    candidate: np.ndarray,
    candidate_seeds: np.ndarray,
    transforms: np.ndarray,
    tolerance: float,
) -> bool:
    """Whether the kept symmetry (labels ``kept``) explains the candidate's (module notes)."""
    inside_kept = kept >= 0
    mine = candidate >= 0
    if np.count_nonzero(inside_kept & mine) < INSIDE * np.count_nonzero(mine):
        return False
    if copies_match(_regions(kept), _regions(candidate), SAME_COPIES_IOU):
        return True  # the same copies, found again from other clusters
    # detected (not grown) regions: growing spreads a leg into the seat it meets
    if _purity(kept, candidate_seeds) < PURE:
        return True  # copies that cut across the kept copies: another tiling of them
    # region r onto region j is T_j T_r^-1; take as reference the region with the
    # most copies at its own scale (region 0 may be the one small copy)
    scale = np.cbrt(np.abs(np.linalg.det(transforms[:, :3, :3])))
    same = np.abs(scale[None, :] / scale[:, None] - 1.0) < SCALE_TOL
    np.fill_diagonal(same, False)
    reference = int(np.argmax(same.sum(axis=1)))
    inverse = np.linalg.inv(transforms[reference])
    isometries = [transforms[j] @ inverse for j in np.flatnonzero(same[reference])]
    if not isometries:
        return False  # copies at different scales: nothing of the kept area maps onto itself
    area = points[inside_kept]
    tree = cKDTree(area)
    for m in isometries:
        rigid = m[:3, :3] / np.cbrt(abs(np.linalg.det(m[:3, :3])))
        distance, _ = tree.query(area @ rigid.T + m[:3, 3], distance_upper_bound=tolerance)
        if np.mean(np.isfinite(distance)) < INSIDE:
            return False
    return True
