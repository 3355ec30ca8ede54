"""From clusters of patches to regions of points (first half of the ``verify`` stage).

Inside one HDBSCAN cluster, patches whose centres lie close together on the
surface describe one region; the cluster's separate groups of centres are the
regions that the hypothesis claims to be copies of each other (paper §3.4).

* **Neighbourhood of centres.** Two centres are neighbours when their geodesic
  distance is at most ``neighbourhood`` times the median geodesic distance from
  a centre to its nearest other centre. Geodesic distance here is the shortest
  path along the solver's k-nearest-neighbour graph (:mod:`partsym.geometry.geodesic`),
  which never crosses between connected components and is a few per cent longer
  than the heat-method distance, uniformly, so the *relative* threshold is
  unaffected.
* **Regions** are the connected components of the cluster's centres under that
  relation; a region's points are the union of its patches' stored indices.
* **Refinement** adds every point within ``refine_epsilon`` FPS spacings of a
  region's points, in the same connected component. The stored indices are a
  512-point farthest point sample of each patch, whose spacing is about
  ``h * sqrt(s / 512)`` for the cloud's median point spacing ``h``; one such
  spacing fills the sample back in to (nearly) the whole patch and widens it by
  at most that much, which is the paper's ε-neighbourhood with ε ≪ δ_d.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from partsym.constants import PATCH_POINTS
from partsym.detect.embedding import patch_rows
from partsym.geometry.geodesic import GeodesicSolver
from partsym.geometry.patches import PatchSet


@dataclass(frozen=True)
class CentreNeighbourhood:
    """Which patch centres are neighbours on the surface.

    Attributes
    ----------
    adjacency : (C, C) scipy.sparse.csr_matrix of bool
        Symmetric; ``True`` where two centre positions are within ``threshold``.
    spacing : float
        Median geodesic distance from a centre to its nearest other centre.
    threshold : float
        ``neighbourhood * spacing``.
    """

    adjacency: sp.csr_matrix
    spacing: float
    threshold: float


@dataclass
class Hypothesis:
    """One candidate symmetry: regions of the cloud claimed to be copies.

    Attributes
    ----------
    clusters : list of int
        HDBSCAN labels that produced these exact regions (several after merging
        duplicates).
    regions : list of (m_i,) int64
        Sorted cloud indices of each region, regions ordered by their smallest index.
    patch_rows : list of (p_i,) int64
        Rows of the patch table (size-major, see :func:`partsym.embedding.patch_rows`)
        that formed each region.
    """

    clusters: list[int]
    regions: list[np.ndarray]
    patch_rows: list[np.ndarray] = field(default_factory=list)

    def fingerprint(self) -> str:
        """A digest of the regions' point sets (equal regions, equal digest)."""
        digest = hashlib.sha256()
        for region in self.regions:
            digest.update(np.ascontiguousarray(region, dtype=np.int64).tobytes())
            digest.update(b"|")
        return digest.hexdigest()


def point_spacing(points: np.ndarray) -> float:
    """Median distance from a point to its nearest other point (duplicates ignored)."""
    points = np.asarray(points, dtype=np.float64)
    distinct = np.unique(points, axis=0)
    if len(distinct) < 2:
        return 0.0
    distance, _ = cKDTree(distinct).query(distinct, 2)
    return float(np.median(distance[:, 1]))


def centre_neighbourhood(
    solver: GeodesicSolver, centres: np.ndarray, neighbourhood: float, *, chunk: int = 128
) -> CentreNeighbourhood:
    """Neighbour relation between patch centres (see the module notes).

    Parameters
    ----------
    solver : GeodesicSolver
        Built on the cloud the centres index.
    centres : (C,) int
        Cloud indices.
    neighbourhood : float
        Threshold in units of the median nearest-centre spacing.
    chunk : int
        Sources per Dijkstra call (bounds memory to ``chunk * n`` floats).
    """
    centres = np.asarray(centres, dtype=np.int64)
    n_centres = len(centres)
    if n_centres < 2:
        return CentreNeighbourhood(sp.csr_matrix((n_centres, n_centres), dtype=bool), 0.0, 0.0)
    distinct = solver.inverse[centres]
    euclidean, _ = cKDTree(solver.points[centres]).query(solver.points[centres], 2)
    # geodesic >= Euclidean, and about equal for nearest neighbours: a start
    limit = max(2.0 * neighbourhood, 3.0) * max(float(np.median(euclidean[:, 1])), solver.reach)
    while True:
        row_parts: list[np.ndarray] = []
        col_parts: list[np.ndarray] = []
        value_parts: list[np.ndarray] = []
        for start in range(0, n_centres, chunk):
            block = dijkstra(
                solver.graph, directed=True, indices=distinct[start : start + chunk], limit=limit
            )[:, distinct]
            r, c = np.nonzero(np.isfinite(block))
            row_parts.append(r + start)
            col_parts.append(c)
            value_parts.append(block[r, c])
        rows, cols, values = map(np.concatenate, (row_parts, col_parts, value_parts))
        off = rows != cols
        nearest = np.full(n_centres, np.inf)
        np.minimum.at(nearest, rows[off], values[off])
        finite = nearest[np.isfinite(nearest)]
        spacing = float(np.median(finite)) if len(finite) else 0.0
        threshold = neighbourhood * spacing
        if threshold <= limit or not len(finite):
            break
        limit = 2.0 * threshold
    keep = values <= threshold
    adjacency = sp.csr_matrix(
        (np.ones(int(keep.sum()), dtype=bool), (rows[keep], cols[keep])),
        shape=(n_centres, n_centres),
    )
    return CentreNeighbourhood(adjacency.maximum(adjacency.T).tocsr(), spacing, threshold)


class Refiner:
    """Fills a region's FPS samples back in: its points' ε-neighbourhood (module notes).

    Parameters
    ----------
    solver : GeodesicSolver
        For the connected components (refinement never crosses between them).
    refine_epsilon : float
        Radius in FPS spacings of the patch size (0: no refinement).
    n_fps : int
        Points stored per patch.
    """

    def __init__(self, solver: GeodesicSolver, refine_epsilon: float, n_fps: int = PATCH_POINTS):
        self.points = solver.points
        self.component = solver.component_of(np.arange(len(solver.points)))
        self.refine_epsilon = float(refine_epsilon)
        self.n_fps = int(n_fps)
        self.spacing = point_spacing(self.points)
        self._tree = cKDTree(self.points)
        self._adjacency: dict[float, sp.csr_matrix] = {}

    def radius(self, size: int) -> float:
        """ε for patches of ``size`` points, in cloud units."""
        return (
            self.refine_epsilon * self.spacing * float(np.sqrt(max(size, self.n_fps) / self.n_fps))
        )

    def _neighbours(self, radius: float) -> sp.csr_matrix:
        if radius not in self._adjacency:
            pairs = self._tree.query_pairs(radius, output_type="ndarray")
            pairs = pairs[self.component[pairs[:, 0]] == self.component[pairs[:, 1]]]
            n = len(self.points)
            graph = sp.csr_matrix(
                (np.ones(len(pairs), dtype=bool), (pairs[:, 0], pairs[:, 1])), shape=(n, n)
            )
            self._adjacency[radius] = graph.maximum(graph.T).tocsr()
        return self._adjacency[radius]

    def refine(self, members: dict[int, np.ndarray]) -> np.ndarray:
        """Refined region from its stored patch indices, per patch size.

        Parameters
        ----------
        members : dict size -> (m,) int
            Cloud indices the region's patches of each size hold.

        Returns
        -------
        (k,) int64
            Sorted, unique cloud indices.
        """
        parts = [np.unique(np.asarray(index, dtype=np.int64)) for index in members.values()]
        if self.refine_epsilon > 0:
            for size, index in members.items():
                index = np.unique(np.asarray(index, dtype=np.int64))
                graph = self._neighbours(self.radius(size))
                parts.append(graph[index].indices.astype(np.int64))
        if not parts:
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate(parts))


def hypotheses_from_labels(
    labels: np.ndarray,
    patches: PatchSet,
    neighbourhood: CentreNeighbourhood,
    refiner: Refiner,
) -> list[Hypothesis]:
    """One hypothesis per cluster: its regions, refined.

    Parameters
    ----------
    labels : (C * S,) int
        Cluster of each patch row (size-major), ``-1`` for noise.
    patches : PatchSet
    neighbourhood : CentreNeighbourhood
    refiner : Refiner

    Returns
    -------
    list of Hypothesis
        In cluster order; a hypothesis may have a single region (verification
        rejects it).
    """
    labels = np.asarray(labels, dtype=np.int64)
    sizes, positions = patch_rows(patches)
    if len(labels) != len(sizes):
        raise ValueError(f"{len(labels)} labels for {len(sizes)} patches")
    stacked = np.concatenate([patches.index[s] for s in patches.sizes])
    out = []
    for cluster in np.unique(labels[labels >= 0]):
        rows = np.flatnonzero(labels == cluster)
        centre_positions = np.unique(positions[rows])
        sub = neighbourhood.adjacency[centre_positions][:, centre_positions]
        _, component = connected_components(sub, directed=False)
        component_of_position = dict(
            zip(centre_positions.tolist(), component.tolist(), strict=True)
        )
        row_component = np.array([component_of_position[p] for p in positions[rows].tolist()])
        regions, region_rows = [], []
        for k in range(int(component.max()) + 1):
            chosen = rows[row_component == k]
            members = {}
            for size in np.unique(sizes[chosen]).tolist():
                members[size] = stacked[chosen[sizes[chosen] == size]].ravel()
            regions.append(refiner.refine(members))
            region_rows.append(chosen)
        order = _region_order(regions)
        out.append(
            Hypothesis(
                clusters=[int(cluster)],
                regions=[regions[i] for i in order],
                patch_rows=[region_rows[i] for i in order],
            )
        )
    return out


def _common(a: np.ndarray, b: np.ndarray) -> int:
    """Size of the intersection of two sorted unique index arrays.

    Binary search of the smaller in the larger: merging hypotheses compares
    thousands of region pairs, and ``np.intersect1d`` sorts their concatenation
    each time.
    """
    small, large = (a, b) if a.size <= b.size else (b, a)
    if not small.size or not large.size:
        return 0
    position = np.minimum(np.searchsorted(large, small), large.size - 1)
    return int(np.count_nonzero(large[position] == small))


def region_overlap(a: np.ndarray, b: np.ndarray) -> float:
    """The fraction of the smaller region (sorted unique indices) that lies in the larger."""
    return _common(a, b) / max(1, min(a.size, b.size))


def region_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Point-set IoU of two regions (sorted unique indices)."""
    common = _common(a, b)
    return common / max(1, a.size + b.size - common)


def copies_match(big: list[np.ndarray], small: list[np.ndarray], min_iou: float) -> bool:
    """Whether each region of ``small`` matches its own region of ``big`` at IoU >= ``min_iou``
    (greedily, in ``small``'s order): the same copies found twice."""
    if len(small) > len(big):
        return False
    free = list(range(len(big)))
    for region in small:
        best = max(free, key=lambda k: region_iou(region, big[k]))
        if region_iou(region, big[best]) < min_iou:
            return False
        free.remove(best)
    return True


def join_overlapping_regions(hypothesis: Hypothesis, min_overlap: float) -> Hypothesis:
    """Join the regions of a hypothesis that share ``min_overlap`` of the smaller.

    Two separate groups of centres can still give overlapping point sets once
    their patches are unioned and refined: on a cube, the discs of one face and a
    ring of patches just inside it. They are one region, not two copies (a copy
    that overlaps another would let growing and verification count the same
    surface twice), so they are joined (transitively) and reordered by smallest
    index.

    Parameters
    ----------
    hypothesis : Hypothesis
    min_overlap : float
        Fraction of the smaller region's points in the larger, in ``(0, 1]``.

    Returns
    -------
    Hypothesis
        The same object when nothing overlaps.
    """
    regions = hypothesis.regions
    n = len(regions)
    overlapping = np.zeros((n, n), dtype=bool)
    for i in range(n):
        for j in range(i + 1, n):
            overlapping[i, j] = region_overlap(regions[i], regions[j]) >= min_overlap
    if not overlapping.any():
        return hypothesis
    n_groups, group = connected_components(sp.csr_matrix(overlapping), directed=False)
    members = [np.flatnonzero(group == g) for g in range(n_groups)]
    new_regions = [np.unique(np.concatenate([regions[i] for i in m])) for m in members]
    new_rows = [
        np.unique(np.concatenate([hypothesis.patch_rows[i] for i in m]))
        for m in members
        if hypothesis.patch_rows
    ]
    order = _region_order(new_regions)
    return Hypothesis(
        clusters=list(hypothesis.clusters),
        regions=[new_regions[i] for i in order],
        patch_rows=[new_rows[i] for i in order] if new_rows else [],
    )


def _region_order(regions: list[np.ndarray]) -> list[int]:
    """Regions by smallest index (then size): region 0, the transforms' reference, is well defined."""
    return sorted(range(len(regions)), key=lambda i: (int(regions[i][0]), len(regions[i])))


def merge_duplicates(hypotheses: list[Hypothesis]) -> list[Hypothesis]:
    """Merge hypotheses with exactly the same regions (first occurrence kept).

    Two clusters (e.g. of two patch sizes) can give the same point sets after
    refinement; they are one symmetry. The merged hypothesis lists every cluster
    and the patch rows of all of them.
    """
    kept: dict[str, Hypothesis] = {}
    for hypothesis in hypotheses:
        key = hypothesis.fingerprint()
        if key not in kept:
            kept[key] = Hypothesis(
                list(hypothesis.clusters),
                list(hypothesis.regions),
                list(hypothesis.patch_rows),
            )
            continue
        first = kept[key]
        first.clusters.extend(hypothesis.clusters)
        first.patch_rows = [
            np.union1d(a, b) for a, b in zip(first.patch_rows, hypothesis.patch_rows, strict=True)
        ]
    return list(kept.values())
