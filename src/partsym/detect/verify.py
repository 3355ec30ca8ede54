"""ICP verification of symmetry hypotheses (second half of the ``verify`` stage).

A hypothesis is rejected when it has a single region, more than ``max_regions``
regions, or when the largest d_ICP between two of its regions exceeds
``delta_sim`` (paper eq. 9). The transforms reported for an accepted hypothesis
map its first region onto each other one (:func:`partsym.icp.icp_align`).

Cost: the first region is aligned onto every other one first (those alignments
are needed for the transforms anyway), ``n_jobs`` pairs at a time, then the
remaining pairs in blocks of ``2 * n_jobs``; the check stops after the block
holding the first pair above the bound, so a false hypothesis usually costs a
handful of ICP runs, not ``R (R - 1) / 2``.
Every pair ``(i, j)``, ``i < j``, aligns region ``i`` onto region ``j``, as
:func:`partsym.icp.icp_distance_matrix` does.

A hypothesis rejected for its distances often mixes true copies with near
copies (an HDBSCAN cluster of similar-looking patches). :func:`split_regions`
(``detect.split_rejected``, an extension of the paper's rule) recovers the
groups inside it whose pairs are *all* within ``delta_sim``, so every group it
returns passes eq. 9 on its own.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from partsym.constants import DELTA_SIM, ICP_RESTARTS
from partsym.detect.merge import composed_alignment, region_transforms
from partsym.errors import InputError
from partsym.icp.align import Alignment, PreparedCloud, icp_align, prepare, validate_cloud

#: Outcomes of :func:`verify_regions`.
REASONS = (
    "accepted",
    "single region",
    "too many regions",
    "degenerate region",
    "d_icp above delta_sim",
)


@dataclass
class Verification:
    """Outcome of checking one hypothesis.

    Attributes
    ----------
    accepted : bool
    reason : str
        One of :data:`REASONS`.
    pairwise : (R, R) float64
        d_ICP between regions (symmetric, zero diagonal); NaN where not computed
        (a rejected hypothesis stops early).
    alignments : list of Alignment
        Region 0 onto regions ``1, 2, ...``: all ``R - 1`` for an accepted
        hypothesis; as far as computed for a rejected one.
    """

    accepted: bool
    reason: str
    pairwise: np.ndarray
    alignments: list[Alignment] = field(default_factory=list)

    @property
    def max_distance(self) -> float:
        """Largest computed pairwise d_ICP (NaN when none was computed)."""
        finite = self.pairwise[np.isfinite(self.pairwise)]
        return float(finite.max()) if len(finite) else float("nan")


def verify_regions(
    points: np.ndarray,
    regions: list[np.ndarray],
    *,
    delta_sim: float = DELTA_SIM,
    max_regions: int = 30,
    restarts: int = ICP_RESTARTS,
    seed: int = 0,
    n_jobs: int = 2,
    pool: ThreadPoolExecutor | None = None,
    compose_pairs: bool = False,
    clouds: list[np.ndarray | None] | None = None,
) -> Verification:
    """Accept or reject one hypothesis by the d_ICP between its regions.

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    regions : list of (m_i,) int
        Cloud indices of each region.
    delta_sim : float
        Largest allowed pairwise d_ICP.
    max_regions : int
        More regions than this reject the hypothesis without any ICP.
    restarts, seed
        d_ICP's restarts and seed (:func:`partsym.icp.icp_align`).
    n_jobs : int
        Threads for the ICP runs (when no ``pool`` is given).
    pool : ThreadPoolExecutor, optional
        Reuse one pool across many hypotheses.
    compose_pairs : bool
        Check a pair ``(i, j)``, ``0 < i < j``, first under the map the first
        row implies, ``T_j T_i^-1``; where its Chamfer distance is within
        ``delta_sim`` the pair passes with that value, an upper bound of its
        d_ICP, and costs no ICP (:func:`_composed_pairs`). False: every pair by
        ICP, the paper's rule.
    clouds : list of (k_i, 3) float or None, optional
        Per region, points that stand for it in d_ICP in place of its cloud
        points (the subdivision samples of a region of whole mesh pieces,
        :meth:`partsym.geometry.pieces.PieceSampler.clouds`); None entries, or
        no list, use the cloud points.

    Returns
    -------
    Verification
    """
    n_regions = len(regions)
    pairwise = np.full((n_regions, n_regions), np.nan)
    np.fill_diagonal(pairwise, 0.0)
    if n_regions < 2:
        return Verification(False, "single region", pairwise)
    if n_regions > max_regions:
        return Verification(False, "too many regions", pairwise)
    points = np.asarray(points, dtype=np.float64)
    compared = region_clouds(points, regions, clouds)
    try:
        for cloud in compared:
            validate_cloud(cloud)
    except InputError:
        # fewer than 3 distinct points or collinear: nothing to compare
        return Verification(False, "degenerate region", pairwise)
    prepared = _Prepared(compared)
    own_pool = pool is None and n_jobs > 1
    runner: ThreadPoolExecutor | _Inline
    if pool is not None:
        runner = pool
    else:
        runner = ThreadPoolExecutor(max_workers=n_jobs) if own_pool else _INLINE
    workers = max(1, getattr(runner, "_max_workers", n_jobs))
    try:

        def align(pair: tuple[int, int]) -> Alignment:
            i, j = pair
            return icp_align(prepared[i], prepared[j], restarts=restarts, seed=seed)

        first = [(0, j) for j in range(1, n_regions)]
        alignments: list[Alignment] = []
        # one pair per worker at a time: a false hypothesis usually fails its first pairs
        for start in range(0, len(first), workers):
            pairs = first[start : start + workers]
            for (_, j), alignment in zip(pairs, runner.map(align, pairs), strict=True):
                pairwise[0, j] = pairwise[j, 0] = alignment.distance
                alignments.append(alignment)
            if np.nanmax(pairwise) > delta_sim:
                return Verification(False, "d_icp above delta_sim", pairwise, alignments)
        block = 2 * workers
        rest = [(i, j) for i in range(1, n_regions) for j in range(i + 1, n_regions)]
        if compose_pairs:
            rest = _composed_pairs(points, regions, prepared, alignments, rest, pairwise, delta_sim)
        for start in range(0, len(rest), block):
            pairs = rest[start : start + block]
            for (i, j), alignment in zip(pairs, runner.map(align, pairs), strict=True):
                pairwise[i, j] = pairwise[j, i] = alignment.distance
            if np.nanmax(pairwise) > delta_sim:
                return Verification(False, "d_icp above delta_sim", pairwise, alignments)
    finally:
        if own_pool:
            runner.shutdown()
    return Verification(True, "accepted", pairwise, alignments)


def region_clouds(
    points: np.ndarray, regions: list[np.ndarray], clouds: list[np.ndarray | None] | None = None
) -> list[np.ndarray]:
    """The points d_ICP compares for each region: ``clouds[i]`` where given, else
    the region's cloud points."""
    given = clouds if clouds is not None else [None] * len(regions)
    if len(given) != len(regions):
        raise ValueError(f"{len(given)} clouds for {len(regions)} regions")
    return [
        points[np.asarray(region, dtype=np.int64)] if cloud is None else np.asarray(cloud)
        for region, cloud in zip(regions, given, strict=True)
    ]


class _Prepared:
    """``prepare(clouds[i])`` on first use: a false hypothesis usually fails its
    first pair, and sampling every region up front cost it most of its time."""

    def __init__(self, clouds: list[np.ndarray]) -> None:
        self.clouds = clouds
        self.done: dict[int, PreparedCloud] = {}

    def __getitem__(self, index: int) -> PreparedCloud:
        found = self.done.get(index)
        if found is None:
            # two threads may prepare one region at once: the same result, kept once
            found = self.done.setdefault(index, prepare(self.clouds[index]))
        return found

    def __len__(self) -> int:
        return len(self.clouds)


class _Inline:
    """An executor that runs ``map`` in the calling thread (``n_jobs=1``, no pool):
    one pair at a time, so a false hypothesis stops at its first failing pair."""

    _max_workers = 1

    @staticmethod
    def map(function, items):
        return map(function, items)

    def shutdown(self) -> None:
        pass


_INLINE = _Inline()


def _composed_pairs(
    points: np.ndarray,
    regions: list[np.ndarray],
    prepared: _Prepared,
    alignments: list[Alignment],
    pairs: list[tuple[int, int]],
    pairwise: np.ndarray,
    delta_sim: float,
) -> list[tuple[int, int]]:
    """Fill ``pairwise`` for the pairs the first row's maps already prove; return the others.

    Region ``i`` maps onto region ``j`` by ``T_j T_i^-1``, with ``T_k`` region 0
    onto ``k``. d_ICP is a minimum over maps, so the Chamfer distance of the
    normalised samples under that one map bounds it from above, and a bound
    within ``delta_sim`` settles the pair as eq. 9 asks: two ICP-verified
    copies of region 0 are copies of each other. Pairs whose bound is larger
    (the composed map is off, or the copies are not alike) are left to ICP.
    """
    transforms = region_transforms(alignments)
    inverses = np.linalg.inv(transforms)
    left = []
    for i, j in pairs:
        bound = composed_alignment(
            points, regions[i], regions[j], transforms[j] @ inverses[i],
            prepared=(prepared[i], prepared[j]),
        ).distance  # fmt: skip
        if bound <= delta_sim:
            pairwise[i, j] = pairwise[j, i] = bound
        else:
            left.append((i, j))
    return left


def split_regions(
    points: np.ndarray,
    regions: list[np.ndarray],
    *,
    delta_sim: float = DELTA_SIM,
    restarts: int = ICP_RESTARTS,
    seed: int = 0,
    n_jobs: int = 2,
    pool: ThreadPoolExecutor | None = None,
    known: Verification | None = None,
    clouds: list[np.ndarray | None] | None = None,
) -> list[tuple[list[int], Verification]]:
    """Groups of regions within ``delta_sim`` of each other, from a rejected hypothesis.

    Greedy, anchor by anchor: the lowest-numbered region left is the anchor; the
    regions within ``delta_sim`` of it join its group nearest first, each only if
    it is within ``delta_sim`` of every member already in (so the group's max
    pairwise d_ICP obeys the bound); the regions left over form the next round.
    Degenerate regions are left out. Each pair is aligned once, ``i`` onto ``j``
    for ``i < j``, as in :func:`verify_regions`, whose computed entries
    (``known``) are reused.

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    regions : list of (m_i,) int
        Cloud indices of each region of the hypothesis.
    delta_sim, restarts, seed, n_jobs, pool
        As for :func:`verify_regions`.
    known : Verification, optional
        The rejected verification of the same regions.
    clouds : list of (k_i, 3) float or None, optional
        As for :func:`verify_regions`.

    Returns
    -------
    list of (members, Verification)
        ``members``: indices into ``regions``, anchor first, then ascending; the
        accepted Verification of those regions (pairwise matrix complete,
        alignments of the anchor onto each other member). Groups of one are
        dropped.
    """
    points = np.asarray(points, dtype=np.float64)
    prepared: list[PreparedCloud | None] = []
    for cloud in region_clouds(points, regions, clouds):
        try:
            prepared.append(prepare(cloud))
        except InputError:
            prepared.append(None)
    # Only the regions that prepared (not None) are ever paired below.
    ready = cast("list[PreparedCloud]", prepared)
    distance: dict[tuple[int, int], float] = {}
    alignment: dict[tuple[int, int], Alignment] = {}
    if known is not None:
        n = len(regions)
        for i in range(n):
            for j in range(i + 1, n):
                if np.isfinite(known.pairwise[i, j]):
                    distance[i, j] = float(known.pairwise[i, j])
        for j, found in enumerate(known.alignments, start=1):
            alignment[0, j] = found
    own_pool = pool is None
    pool = pool or ThreadPoolExecutor(max_workers=max(1, n_jobs))

    def compute(pairs: list[tuple[int, int]], *, need_alignment: bool = False) -> None:
        todo = [p for p in pairs if p not in (alignment if need_alignment else distance)]
        runs = pool.map(lambda p: icp_align(ready[p[0]], ready[p[1]],
                                            restarts=restarts, seed=seed), todo)  # fmt: skip
        for pair, result in zip(todo, runs, strict=True):
            distance[pair], alignment[pair] = result.distance, result

    def d(i: int, j: int) -> float:
        return distance[min(i, j), max(i, j)]

    groups = []
    try:
        remaining = [i for i, p in enumerate(prepared) if p is not None]
        while len(remaining) >= 2:
            anchor, others = remaining[0], remaining[1:]
            compute([(anchor, j) for j in others], need_alignment=True)
            candidates = sorted((j for j in others if d(anchor, j) <= delta_sim),
                                key=lambda j: (d(anchor, j), j))  # fmt: skip
            members = [anchor]
            for candidate in candidates:
                compute([(min(k, candidate), max(k, candidate)) for k in members[1:]])
                if all(d(k, candidate) <= delta_sim for k in members[1:]):
                    members.append(candidate)
            if len(members) >= 2:
                members = [anchor] + sorted(members[1:])
                pairwise = np.array([[0.0 if a == b else d(a, b) for b in members] for a in members])
                groups.append((members, Verification(
                    True, "accepted", pairwise, [alignment[anchor, j] for j in members[1:]])))  # fmt: skip
            remaining = [j for j in others if j not in members]
    finally:
        if own_pool:
            pool.shutdown()
    return groups
