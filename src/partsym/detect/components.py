"""Hypotheses from separate pieces: connected components that are copies (``component_hypotheses``).

Patches find copies by the patches they share. Two separate pieces at different
scales (a small and a large copy of one part) share none where their size ratio
falls between the patch sizes: patches hold fixed point counts, so a copy 1.6
times larger needs patches of 2.56 times the points, and the sizes go up by
factors of 2. A mesh of separate pieces (CAD assemblies, most game models) says
more directly which regions may be copies: its connected components. Components
of the cloud's neighbour graph (:class:`partsym.geometry.geodesic.GeodesicSolver`)
with at least the smallest patch size of points are compared by the hand-crafted
descriptor (:func:`partsym.geometry.descriptors.describe`, invariant to scale), each
with its :data:`PARTNERS` nearest, and those pairs by d_ICP; the groups of pairs
within ``delta_sim`` (connected through such pairs) become hypotheses, which the
verification then checks like any other.

With the mesh at hand (a :class:`~partsym.geometry.pieces.PieceSampler`, which
:func:`partsym.detect.detector.detect` builds for mesh input), a component made
of whole mesh pieces is compared by its pieces' subdivision samples instead of
its cloud points, which lets small pieces take part: any component of at least
:data:`MIN_PIECE_POINTS` points, up to :data:`MAX_PIECES` of them. Sparse random
samples of two copies of a small piece are far apart in d_ICP; their subdivision
samples are not (:mod:`partsym.geometry.pieces`).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from partsym.detect.regions import Hypothesis
from partsym.geometry.descriptors import describe
from partsym.geometry.geodesic import GeodesicSolver
from partsym.geometry.pieces import PieceSampler
from partsym.icp.align import icp_distance

#: Nearest components (by descriptor) each component is compared with by d_ICP.
PARTNERS = 2
#: At most this many components (the largest) are compared.
MAX_COMPONENTS = 64
#: With a :class:`PieceSampler`: components of whole pieces need this many cloud
#: points (a region to report), and at most this many of them are compared.
MIN_PIECE_POINTS = 16
MAX_PIECES = 128
#: Points per component for its descriptor (a seeded subsample).
DESCRIPTOR_POINTS = 512
#: Label of a component hypothesis in ``Hypothesis.clusters`` (no HDBSCAN cluster).
COMPONENT_CLUSTER = -1


def point_components(solver: GeodesicSolver) -> np.ndarray:
    """``(n,)`` int: the connected component of every cloud point (of the solver's graph)."""
    return np.asarray(solver.labels, dtype=np.int64)[solver.inverse]


def component_hypotheses(
    solver: GeodesicSolver,
    *,
    min_points: int,
    delta_sim: float,
    seed: int = 0,
    pool: ThreadPoolExecutor | None = None,
    sampler: PieceSampler | None = None,
) -> list[Hypothesis]:
    """Groups of connected components that are copies, as hypotheses (module notes).

    Parameters
    ----------
    solver : GeodesicSolver
        Built on the cloud (``solver.points``, ``(n, 3)``).
    min_points : int
        Components with fewer points are left out (the smallest patch size: a
        component that small is found by its patches whole).
    delta_sim : float
        Pairs of components with d_ICP at most this are copies.
    seed : int
        Seeds the descriptor subsamples and the ICP restarts.
    pool : ThreadPoolExecutor, optional
        Runs the ICP pairs.
    sampler : PieceSampler, optional
        The mesh's pieces: components made of whole pieces are compared by
        their subdivision samples and need only :data:`MIN_PIECE_POINTS` points.

    Returns
    -------
    list of Hypothesis
        One per group of two or more components, regions ordered by their smallest
        index, ``clusters == [COMPONENT_CLUSTER]``, no patch rows; empty for a single
        piece.
    """
    labels = point_components(solver)
    sizes = np.bincount(labels)
    points = np.asarray(solver.points, dtype=np.float64)
    clouds: dict[int, np.ndarray] = {}
    if sampler is not None:
        for c in np.flatnonzero(sizes >= MIN_PIECE_POINTS):
            found = sampler.samples(np.flatnonzero(labels == c))
            if found is not None:
                clouds[int(c)] = found
    wanted = sizes >= int(min_points)
    wanted[list(clouds)] = True  # whole pieces, however small
    eligible = np.flatnonzero(wanted)
    if len(eligible) < 2:
        return []
    # the largest, ties by component label (deterministic)
    limit = MAX_PIECES if clouds else MAX_COMPONENTS
    eligible = eligible[np.argsort(-sizes[eligible], kind="stable")][:limit]
    members = [np.flatnonzero(labels == c) for c in eligible]
    compared = [clouds.get(int(c), points[m]) for c, m in zip(eligible, members, strict=True)]
    rng = np.random.default_rng(seed)
    samples = np.stack(
        [
            cloud[rng.choice(len(cloud), DESCRIPTOR_POINTS, replace=len(cloud) < DESCRIPTOR_POINTS)]
            for cloud in compared
        ]
    )
    features = describe(samples).astype(np.float64)
    distance = 1.0 - features @ features.T
    np.fill_diagonal(distance, np.inf)
    partners = min(PARTNERS, len(members) - 1)
    nearest = np.argsort(distance, axis=1, kind="stable")[:, :partners]
    pairs = sorted(
        {(min(i, int(j)), max(i, int(j))) for i in range(len(members)) for j in nearest[i]}
    )

    def d_icp(pair: tuple[int, int]) -> float:
        i, j = pair
        return icp_distance(compared[i], compared[j], seed=seed)

    distances = list(pool.map(d_icp, pairs)) if pool is not None else [d_icp(p) for p in pairs]
    close = [pair for pair, d in zip(pairs, distances, strict=True) if d <= delta_sim]
    if not close:
        return []
    rows, cols = np.array(close).T
    graph = coo_matrix((np.ones(len(close)), (rows, cols)), shape=(len(members),) * 2)
    _, group = connected_components(graph, directed=False)
    hypotheses = []
    for g in np.unique(group):
        pieces = [members[i] for i in np.flatnonzero(group == g)]
        if len(pieces) < 2:
            continue
        pieces.sort(key=lambda region: int(region[0]))
        # no patch formed these regions: an empty row list per region, so that
        # merge_duplicates can join it with a cluster's hypothesis of the same pieces
        rows = [np.zeros(0, dtype=np.int64) for _ in pieces]
        hypotheses.append(Hypothesis(clusters=[COMPONENT_CLUSTER], regions=pieces, patch_rows=rows))
    hypotheses.sort(key=lambda h: int(h.regions[0][0]))
    return hypotheses
