"""ICP verification of symmetry hypotheses (second half of the ``verify`` stage).

A hypothesis is rejected when it has a single region, more than ``max_regions``
regions, or when the largest d_ICP between two of its regions exceeds
``delta_sim`` (paper eq. 9). The transforms reported for an accepted hypothesis
map its first region onto each other one (:func:`partsym.icp.icp_align`).

Cost: the first region is aligned onto every other one first (those alignments
are needed for the transforms anyway); the remaining pairs follow in blocks of
``2 * n_jobs`` and the check stops at the first pair above the bound, so a
false hypothesis usually costs a handful of ICP runs, not ``R (R - 1) / 2``.
Every pair ``(i, j)``, ``i < j``, aligns region ``i`` onto region ``j``, as
:func:`partsym.icp.icp_distance_matrix` does.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from partsym.errors import InputError
from partsym.icp import Alignment, icp_align, prepare

__all__ = ["REASONS", "Verification", "verify_regions"]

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
        ``R - 1`` alignments of region 0 onto regions 1..R-1 (empty unless the
        first row was computed).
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
    delta_sim: float = 0.005,
    max_regions: int = 30,
    restarts: int = 30,
    seed: int = 0,
    n_jobs: int = 2,
    pool: ThreadPoolExecutor | None = None,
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
    try:
        prepared = [prepare(points[np.asarray(region, dtype=np.int64)]) for region in regions]
    except InputError:
        # fewer than 3 distinct points or collinear: nothing to compare
        return Verification(False, "degenerate region", pairwise)
    own_pool = pool is None
    pool = pool or ThreadPoolExecutor(max_workers=max(1, n_jobs))
    workers = max(1, getattr(pool, "_max_workers", n_jobs))
    try:

        def align(pair: tuple[int, int]) -> Alignment:
            i, j = pair
            return icp_align(prepared[i], prepared[j], restarts=restarts, seed=seed)

        first = [(0, j) for j in range(1, n_regions)]
        alignments = list(pool.map(align, first))
        for (_, j), alignment in zip(first, alignments, strict=True):
            pairwise[0, j] = pairwise[j, 0] = alignment.distance
        if max(a.distance for a in alignments) > delta_sim:
            return Verification(False, "d_icp above delta_sim", pairwise, alignments)
        rest = [(i, j) for i in range(1, n_regions) for j in range(i + 1, n_regions)]
        block = 2 * workers
        for start in range(0, len(rest), block):
            pairs = rest[start : start + block]
            for (i, j), alignment in zip(pairs, pool.map(align, pairs), strict=True):
                pairwise[i, j] = pairwise[j, i] = alignment.distance
            if np.nanmax(pairwise) > delta_sim:
                return Verification(False, "d_icp above delta_sim", pairwise, alignments)
    finally:
        if own_pool:
            pool.shutdown()
    return Verification(True, "accepted", pairwise, alignments)
