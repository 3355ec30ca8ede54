"""Symmetry-aware region growing (the ``grow`` stage, paper §3.5).

For one accepted hypothesis with regions ``r_1 .. r_R``: every point of the cloud
gets its geodesic distance ``d_geo`` to the nearest region and is assigned to that
region (points of a region are at 0 and stay in it). For thresholds ``δ_k``,
``k = 0 .. steps-1`` spaced evenly in ``[0, d_geo_max]``, region ``i`` grows to
``r_i ∪ {p : owner(p) = i, d_geo(p) <= δ_k}``; the result is the largest step
whose maximal pairwise d_ICP is at most ``grow_delta`` (the paper's "largest
symmetric regions"). Not the first step above the bound: d_ICP of small regions
is dominated by sampling noise (a few hundred points), so the curve often starts
near the bound, *falls* as the regions grow into the shared shape, and rises once
the symmetry breaks (see ``tests/detect/test_grow.py``); stopping at the first
excursion would keep the seed regions.

Geodesic distance is the multi-source shortest path along the solver's
k-nearest-neighbour graph (one Dijkstra run per hypothesis; it never crosses
between connected components, where points stay unassigned). It is a few per
cent longer than the heat-method distance, uniformly, and the steps are relative
to its own maximum, so the schedule is the same.

**Avoiding 100 ICP matrices.** ``search="coarse"`` (default) evaluates every
``stride``-th step (0, 10, 20, ..., and the last), takes the largest good one,
and bisects between it and the next coarse step for the last good step before
the bound is crossed. Within a step, pairs are evaluated first-region-first in
blocks and abandoned at the first pair above the bound (that step's curve value
is then a lower bound, ``complete = False``); steps whose regions did not change
reuse the previous value. That is about 11 + 4 evaluations instead of 100, and
fewer pairs in each bad one. What it changes: a good stretch of the curve
narrower than ``stride`` steps beyond the largest good coarse step is not seen,
and where the curve crosses the bound several times between two coarse steps
bisection finds one crossing, not necessarily the last. ``search="full"``
evaluates all steps completely (the curve of paper Fig. 6) and takes the
largest good step.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import dijkstra

from partsym.constants import GROW_DELTA, GROW_STEPS, ICP_RESTARTS
from partsym.errors import InputError
from partsym.geometry.geodesic import GeodesicSolver
from partsym.icp.align import icp_distance, prepare


@dataclass(frozen=True)
class GrowthField:
    """Distance to, and owner among, a hypothesis's regions for every cloud point.

    Attributes
    ----------
    distance : (n,) float64
        Geodesic (graph) distance to the nearest region; 0 on region points,
        ``inf`` on components no region touches.
    owner : (n,) int64
        Index of the nearest region, ``-1`` where unreachable.
    d_geo_max : float
        Largest finite distance.
    """

    distance: np.ndarray
    owner: np.ndarray
    d_geo_max: float


@dataclass
class Growth:
    """Grown regions of one hypothesis and the d_ICP curve that chose them.

    Attributes
    ----------
    regions : list of (m_i,) int64
        Sorted cloud indices of each grown region (at ``step``).
    step : int
        Chosen step in ``0 .. steps-1``.
    delta_d : float
        Its distance threshold ``step / (steps - 1) * d_geo_max``.
    d_geo_max : float
    steps : int
        Number of steps of the schedule.
    evaluated : (K,) int64
        Steps whose d_ICP was evaluated, ascending.
    curve : (K,) float64
        Largest pairwise d_ICP at each evaluated step.
    complete : (K,) bool
        False where the evaluation stopped at the first pair above the bound
        (``curve`` is then a lower bound).
    pairwise : (R, R) float64
        d_ICP between the grown regions at ``step``.
    """

    regions: list[np.ndarray]
    step: int
    delta_d: float
    d_geo_max: float
    steps: int
    evaluated: np.ndarray
    curve: np.ndarray
    complete: np.ndarray
    pairwise: np.ndarray


def growth_field(solver: GeodesicSolver, regions: list[np.ndarray]) -> GrowthField:
    """Nearest region and distance to it for every cloud point (one Dijkstra run).

    Parameters
    ----------
    solver : GeodesicSolver
        Built on the cloud.
    regions : list of (m_i,) int
        Cloud indices; a point in several regions belongs to the first.
    """
    owner_of_node = np.full(solver.n_distinct, -1, dtype=np.int64)
    for index in range(len(regions) - 1, -1, -1):  # reversed: the first region wins
        owner_of_node[solver.inverse[np.asarray(regions[index], dtype=np.int64)]] = index
    sources = np.flatnonzero(owner_of_node >= 0)
    if not len(sources):
        raise InputError(None, "cannot grow regions without points")
    distance, _, nearest_source = dijkstra(
        solver.graph, directed=True, indices=sources, min_only=True, return_predecessors=True
    )
    owner = np.where(nearest_source >= 0, owner_of_node[np.maximum(nearest_source, 0)], -1)
    owner[sources] = owner_of_node[sources]
    distance, owner = distance[solver.inverse], owner[solver.inverse]
    finite = distance[np.isfinite(distance)]
    return GrowthField(distance, owner, float(finite.max()) if len(finite) else 0.0)


def _regions_at(
    field: GrowthField, regions: list[np.ndarray], threshold: float
) -> list[np.ndarray]:
    reached = field.distance <= threshold
    return [
        np.union1d(np.asarray(region, dtype=np.int64), np.flatnonzero(reached & (field.owner == i)))
        for i, region in enumerate(regions)
    ]


def _max_pairwise(points, regions, bound, pool, workers, restarts, seed, abandon):
    """(pairwise, complete): d_ICP matrix of the regions, optionally stopping above ``bound``."""
    n = len(regions)
    pairwise = np.full((n, n), np.nan)
    np.fill_diagonal(pairwise, 0.0)
    prepared = [prepare(points[region]) for region in regions]

    def one(pair):
        i, j = pair
        return icp_distance(prepared[i], prepared[j], restarts=restarts, seed=seed)

    pairs = [(0, j) for j in range(1, n)] + [(i, j) for i in range(1, n) for j in range(i + 1, n)]
    block = 2 * workers
    for start in range(0, len(pairs), block):
        chunk = pairs[start : start + block]
        for (i, j), value in zip(chunk, pool.map(one, chunk), strict=True):
            pairwise[i, j] = pairwise[j, i] = value
        if abandon and np.nanmax(pairwise) > bound:
            return pairwise, start + block >= len(pairs)
    return pairwise, True


def grow_regions(
    solver: GeodesicSolver,
    regions: list[np.ndarray],
    *,
    steps: int = GROW_STEPS,
    grow_delta: float = GROW_DELTA,
    search: str = "coarse",
    stride: int = 10,
    initial_pairwise: np.ndarray | None = None,
    restarts: int = ICP_RESTARTS,
    seed: int = 0,
    n_jobs: int = 2,
    pool: ThreadPoolExecutor | None = None,
) -> Growth:
    """Grow a hypothesis's regions as far as their d_ICP stays within ``grow_delta``.

    Parameters
    ----------
    solver : GeodesicSolver
        Built on the cloud.
    regions : list of (m_i,) int
        The verified regions (at least two).
    steps : int
        Thresholds in ``[0, d_geo_max]`` (paper: :data:`~partsym.constants.GROW_STEPS`).
    grow_delta : float
        Bound on the largest pairwise d_ICP (paper: :data:`~partsym.constants.GROW_DELTA`).
    search : {"coarse", "full"}
        See the module notes.
    stride : int
        Coarse step spacing.
    initial_pairwise : (R, R) float, optional
        The regions' d_ICP matrix from verification (step 0 is then free).
    restarts, seed
        d_ICP parameters.
    n_jobs : int
        ICP threads when no ``pool`` is given.
    pool : ThreadPoolExecutor, optional

    Returns
    -------
    Growth
    """
    if search not in ("coarse", "full"):
        raise ValueError(f"search must be 'coarse' or 'full', got {search!r}")
    if len(regions) < 2:
        raise ValueError("growing needs at least two regions")
    if steps < 1 or stride < 1:
        raise ValueError("steps and stride must be positive")
    points = np.asarray(solver.points, dtype=np.float64)
    field = growth_field(solver, regions)
    thresholds = field.d_geo_max * (np.arange(steps) / max(steps - 1, 1))
    own_pool = pool is None
    pool = pool or ThreadPoolExecutor(max_workers=max(1, n_jobs))
    workers = max(1, getattr(pool, "_max_workers", n_jobs))
    results: dict[int, tuple[float, bool, np.ndarray, list[np.ndarray]]] = {}
    by_content: dict[tuple, tuple[float, bool, np.ndarray]] = {}
    abandon = search == "coarse"

    def evaluate(step: int) -> bool:
        if step not in results:
            grown = _regions_at(field, regions, thresholds[step])
            key = tuple(len(r) for r in grown)
            if step == 0 and initial_pairwise is not None:
                pairwise = np.asarray(initial_pairwise, dtype=np.float64)
                value = (float(np.nanmax(pairwise)), bool(np.isfinite(pairwise).all()), pairwise)
            elif key in by_content:
                # a region only ever gains points, so equal sizes mean equal regions
                value = by_content[key]
            else:
                pairwise, complete = _max_pairwise(
                    points, grown, grow_delta, pool, workers, restarts, seed, abandon
                )
                value = (float(np.nanmax(pairwise)), complete, pairwise)
            by_content[key] = value
            results[step] = (*value, grown)
        return results[step][0] <= grow_delta

    try:
        if search == "full":
            good = [evaluate(step) for step in range(steps)]
            chosen = max(step for step in range(steps) if good[step] or step == 0)
        else:
            coarse = list(range(0, steps, stride))
            if coarse[-1] != steps - 1:
                coarse.append(steps - 1)
            good = [evaluate(step) for step in coarse]
            position = max(i for i, ok in enumerate(good) if ok or i == 0)
            last_good = coarse[position]
            if position + 1 < len(coarse):
                first_bad = coarse[position + 1]
                while first_bad - last_good > 1:
                    middle = (last_good + first_bad) // 2
                    if evaluate(middle):
                        last_good = middle
                    else:
                        first_bad = middle
            chosen = last_good
    finally:
        if own_pool:
            pool.shutdown()
    evaluated = np.array(sorted(results), dtype=np.int64)
    value, _, pairwise, grown = results[chosen]
    return Growth(
        regions=grown,
        step=int(chosen),
        delta_d=float(thresholds[chosen]),
        d_geo_max=field.d_geo_max,
        steps=int(steps),
        evaluated=evaluated,
        curve=np.array([results[int(s)][0] for s in evaluated]),
        complete=np.array([results[int(s)][1] for s in evaluated], dtype=bool),
        pairwise=pairwise,
    )
