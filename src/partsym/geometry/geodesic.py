"""Heat-method geodesic distances on sampled point clouds, with explicit components.

Two ways to ask for geodesic distances from source points of a cloud:

* :meth:`GeodesicSolver.distances` -- the straightforward method: one heat-method
  solve (Crane et al.) per source on the whole connected component of the source,
  the component's solver built once and reused. ``backend="pointcloud"`` is
  potpourri3d's ``PointCloudHeatSolver`` itself; the default ``"mesh"`` runs the
  same construction on partsym's filtered triangulation (below).
* :meth:`GeodesicSolver.nearest` -- the ``k`` geodesically nearest points of each
  source, which is all a patch needs. Nearby sources are grouped (:meth:`plan`);
  each group gets a local sub-cloud (a graph ball around it, a margin beyond the
  patch radius) on which one heat solver is built and shared by the group
  (:meth:`solve`). A result is accepted only if the region's cut lies farther, in
  heat distance, than the ``k``-th nearest point by a safety factor; otherwise the
  source is retried with a larger region, up to its whole component.

Triangulation: potpourri3d's local Delaunay triangulation of every point's
neighbourhood (what ``PointCloudHeatSolver`` builds), each triangle kept once, and
none joining two components or longer than the neighbour graph's cutoff; the heat
method then runs on its intrinsic tufted cover (``MeshHeatMethodDistanceSolver``
with ``use_robust=True``), as ``PointCloudHeatSolver`` does with every copy of
every triangle. ``docs/patches.md`` has the measurements behind these choices.

Components come from a k-nearest-neighbour graph whose edges are cut at a multiple
of the typical neighbour distance. The heat method returns a finite constant on
points it cannot reach, so partsym never lets it see two components at once:
every solver is built on one component (or a region inside one), and points of
other components are at distance ``inf``.

Degenerate input: exact duplicate points are solved once and share their
distance; a cloud whose points are all collinear, or with fewer than four distinct
points, is refused (:class:`~partsym.errors.InputError`); a component too small or
too thin to triangulate (fewer than ``min_heat_points`` points, or no triangle
left) falls back to Euclidean distance inside the component, which is exact on a
straight segment and a close approximation on a speck.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import potpourri3d as pp3d
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, dijkstra
from scipy.spatial import cKDTree

from partsym.errors import InputError

#: Cost of building a local heat solver (triangulation, two factorisations) in units
#: of one distance solve on the same points; measured ~20 with potpourri3d 1.4.
BUILD_COST = 20


@dataclass(frozen=True)
class Nearest:
    """The ``k`` nearest points of each of ``m`` sources, nearest first.

    Attributes
    ----------
    index : (m, k) int64
        Indices into the cloud; row ``i`` starts with source ``i`` itself. Entries
        past ``count[i]`` are ``-1`` (the source's component has fewer than ``k``
        points).
    distance : (m, k) float64
        Distances matching ``index``, non-decreasing along a row; ``inf`` past
        ``count[i]``.
    count : (m,) int64
        Number of valid entries per row (``k`` unless the component is smaller).
    """

    index: np.ndarray
    distance: np.ndarray
    count: np.ndarray


def smallest_k(values: np.ndarray, k: int) -> np.ndarray:
    """Indices of the ``k`` smallest finite values, ordered by (value, index).

    Ties are broken by the smaller index, so the result is a well-defined function
    of ``values`` (``np.argpartition`` alone picks arbitrarily among ties).

    Parameters
    ----------
    values : (n,) float
    k : int
        At most the number of finite values is returned.

    Returns
    -------
    indices : (min(k, n_finite),) int64
    """
    values = np.asarray(values)
    finite = np.isfinite(values)
    n_finite = int(finite.sum())
    k = min(k, n_finite)
    if k <= 0:
        return np.zeros(0, dtype=np.int64)
    if k < n_finite:
        candidate = np.argpartition(np.where(finite, values, np.inf), k - 1)[:k]
        kth = values[candidate].max()
        # every value tied with the k-th competes; the lowest indices win
        pool = np.flatnonzero(values <= kth)
    else:
        pool = np.flatnonzero(finite)
    order = np.argsort(values[pool], kind="stable")
    return pool[order[:k]].astype(np.int64)


def _cover(points: np.ndarray, radius: float, at_least: int) -> np.ndarray:
    """Farthest point sample (from index 0) covering ``points`` within ``radius``.

    Returns at least ``at_least`` indices (fewer only if there are fewer points).
    """
    n = len(points)
    chosen = [0]
    nearest = np.linalg.norm(points - points[0], axis=1)
    while len(chosen) < n:
        farthest = int(np.argmax(nearest))
        if nearest[farthest] <= radius and len(chosen) >= at_least:
            break
        chosen.append(farthest)
        np.minimum(nearest, np.linalg.norm(points - points[farthest], axis=1), out=nearest)
    return np.sort(np.asarray(chosen, dtype=np.int64))


def knn_graph(points: np.ndarray, k: int = 10, cutoff: float = 2.0) -> tuple[sp.csr_matrix, float]:
    """Symmetric k-nearest-neighbour graph with a spacing-relative edge cutoff.

    Parameters
    ----------
    points : (n, 3) float
        Distinct points.
    k : int
        Neighbours per point.
    cutoff : float
        Edges longer than ``cutoff`` times the median distance to the k-th
        neighbour are dropped, so two parts further apart than about that count
        as separate components even though each point has k neighbours somewhere.

    Returns
    -------
    graph : (n, n) scipy.sparse.csr_matrix of float64
        Edge weights are Euclidean lengths.
    reach : float
        The median k-th neighbour distance (the graph's length scale).
    """
    n = len(points)
    k = max(1, min(k, n - 1))
    distance, neighbour = cKDTree(points).query(points, k + 1)
    distance, neighbour = distance[:, 1:], neighbour[:, 1:]
    reach = float(np.median(distance[:, -1]))
    keep = distance <= cutoff * reach
    rows = np.repeat(np.arange(n), k)[keep.ravel()]
    graph = sp.csr_matrix((distance[keep], (rows, neighbour[keep])), shape=(n, n))
    return graph.maximum(graph.T).tocsr(), reach


@dataclass(frozen=True)
class NearestTask:
    """A batch of nearby sources solved together (see :meth:`GeodesicSolver.plan`).

    Attributes
    ----------
    component : int
        The component holding every source.
    sources : (r,) int64
        Cloud indices.
    positions : (r,) int64
        Where the rows go in the caller's ``sources``.
    seed : int or None
        Distinct-point id the region is centred on; None: the whole component.
    """

    component: int
    sources: np.ndarray
    positions: np.ndarray
    seed: int | None


class _Region:
    """A heat solver on a sub-cloud of one component (a sub-mesh of the local triangles).

    ``vertices`` are distinct-point ids in ascending order. The heat solver works on
    those that an in-region triangle references; the few others (at the region's
    cut, or points no local triangle uses) take the smallest neighbour distance plus
    the edge length.
    """

    def __init__(self, solver: GeodesicSolver, members: np.ndarray, t_coef: float):
        self.vertices = members
        n = len(members)
        local = np.full(solver.n_distinct, -1, dtype=np.int64)
        local[members] = np.arange(n)
        faces = local[solver.faces_starting_at(members)]
        faces = faces[(faces >= 0).all(axis=1)]
        referenced = np.zeros(n, dtype=bool)
        referenced[faces.ravel()] = True
        self.referenced = np.flatnonzero(referenced)
        self.heat = None
        self.piece = np.zeros(0, dtype=np.int64)
        if len(faces):
            heat_local = np.full(n, -1, dtype=np.int64)
            heat_local[self.referenced] = np.arange(len(self.referenced))
            heat_faces = heat_local[faces]
            self.heat = pp3d.MeshHeatMethodDistanceSolver(
                solver.distinct[members[self.referenced]], heat_faces, t_coef, True
            )
            # pieces of the sub-mesh that the region's cut separated: the heat method
            # gives them a finite constant, they must read as unreachable
            n_ref = len(self.referenced)
            edges = np.concatenate([heat_faces[:, [0, 1]], heat_faces[:, [1, 2]]])
            adjacency = sp.coo_matrix(
                (np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n_ref, n_ref)
            )
            _, self.piece = connected_components(adjacency, directed=False)
        sub = solver.graph[members]
        rows = np.repeat(np.arange(n), np.diff(sub.indptr))
        cols = local[sub.indices]
        # the cut: region points with a graph neighbour outside the region
        self.boundary = np.unique(rows[cols < 0])
        # edges from unreferenced points to referenced ones, grouped by row
        fill = (cols >= 0) & ~referenced[rows] & referenced[np.maximum(cols, 0)]
        self.fill_rows, self.fill_cols = rows[fill], cols[fill]
        self.fill_weights = sub.data[fill]
        self.fill_targets, self.fill_starts = np.unique(self.fill_rows, return_index=True)
        # a source no triangle references is solved from its nearest referenced neighbour
        self.proxy = np.full(n, -1, dtype=np.int64)
        self.proxy_offset = np.zeros(n)
        if len(self.fill_rows):
            order = np.lexsort((self.fill_weights, self.fill_rows))
            first = order[np.unique(self.fill_rows[order], return_index=True)[1]]
            self.proxy[self.fill_rows[first]] = self.fill_cols[first]
            self.proxy_offset[self.fill_rows[first]] = self.fill_weights[first]

    def distance_from(self, source: int) -> np.ndarray:
        """(len(vertices),) distances from distinct id ``source`` (inf: unreachable)."""
        n = len(self.vertices)
        out = np.full(n, np.inf)
        source_local = int(np.searchsorted(self.vertices, source))
        heat_source, offset = source_local, 0.0
        position: np.integer | int = np.searchsorted(self.referenced, heat_source)
        if position >= len(self.referenced) or self.referenced[position] != heat_source:
            heat_source, offset = (
                int(self.proxy[source_local]),
                float(self.proxy_offset[source_local]),
            )
            position = np.searchsorted(self.referenced, heat_source) if heat_source >= 0 else -1
        if self.heat is not None and position >= 0:
            heat = np.asarray(self.heat.compute_distance(int(position)), dtype=np.float64)
            heat[self.piece != self.piece[position]] = np.inf
            # a single source sits at exactly 0; the clip guards against -1e-16 round-off
            out[self.referenced] = np.maximum(heat, 0.0) + offset
        if len(self.fill_rows):
            candidate = out[self.fill_cols] + self.fill_weights
            out[self.fill_targets] = np.minimum.reduceat(candidate, self.fill_starts)
        out[source_local] = 0.0
        return out


class GeodesicSolver:
    """Geodesic distances on one point cloud; reusable across many sources.

    Parameters
    ----------
    points : (n, 3) float
        The cloud (area-uniform samples of a surface; normalised or not).
    graph_neighbours : int
        k of the neighbour graph used for components and region selection.
    cutoff : float
        Edge cutoff of that graph, in units of the median k-th neighbour distance
        (:func:`knn_graph`).
    t_coef : float
        Heat-method time step as a multiple of the squared mean edge length
        (potpourri3d's ``t_coef``; 1 is Crane et al.'s recommendation).
    min_heat_points : int
        Components with fewer points use Euclidean distance (see module notes).

    Raises
    ------
    InputError
        Non-finite coordinates, fewer than four distinct points, or all points on
        one line.
    """

    def __init__(
        self,
        points: np.ndarray,
        *,
        graph_neighbours: int = 10,
        cutoff: float = 2.0,
        t_coef: float = 1.0,
        min_heat_points: int = 16,
    ):
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InputError(None, f"points must have shape (n, 3), got {points.shape}")
        if not np.isfinite(points).all():
            raise InputError(None, "points contain non-finite coordinates")
        self.points = points
        self.distinct, first, self.inverse = np.unique(
            points, axis=0, return_index=True, return_inverse=True
        )
        self.inverse = self.inverse.reshape(-1)
        # np.unique sorts rows; keep the distinct points in order of first appearance
        # so that ties between equal distances resolve to the lower cloud index
        order = np.argsort(first, kind="stable")
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        self.distinct = self.distinct[order]
        self.inverse = rank[self.inverse]
        self.n_distinct = len(self.distinct)
        self.has_duplicates = self.n_distinct < len(points)
        if self.n_distinct < 4:
            raise InputError(
                None, f"cloud has {self.n_distinct} distinct points; at least 4 are needed"
            )
        centred = self.distinct - self.distinct.mean(axis=0)
        singular = np.linalg.svd(centred, compute_uv=False)
        if singular[1] <= 1e-9 * singular[0]:
            raise InputError(None, "points are collinear; a surface is needed for geodesic patches")
        self.t_coef = float(t_coef)
        self.min_heat_points = int(min_heat_points)
        self.graph_neighbours = int(graph_neighbours)
        self.cutoff = float(cutoff)
        self.graph, self.reach = knn_graph(self.distinct, graph_neighbours, cutoff)
        self.n_components, self.labels = connected_components(self.graph, directed=False)
        self.component_sizes = np.bincount(self.labels, minlength=self.n_components)
        self._faces: np.ndarray | None = None
        self._face_start: np.ndarray | None = None
        self._component_solvers: dict[int, object] = {}
        self._component_regions: dict[int, _Region | None] = {}

    def params(self) -> dict[str, float | int]:
        """The parameters that define the distances (for provenance)."""
        return {
            "graph_neighbours": self.graph_neighbours,
            "cutoff": self.cutoff,
            "t_coef": self.t_coef,
            "min_heat_points": self.min_heat_points,
        }

    # ---------------------------------------------------------------- structure
    @property
    def faces(self) -> np.ndarray:
        """(f, 3) int64 distinct local-triangulation triangles inside one component.

        potpourri3d's local Delaunay triangulations of every point's neighbourhood,
        each triangle once (the point-cloud heat solver uses every copy, which
        costs 2-3x the time for the same distances to ~1 %); triangles joining two
        components, or with an edge longer than the neighbour graph's cutoff, are
        dropped, so heat cannot jump a gap that the graph does not cross.
        """
        if self._faces is None:
            triangulation = pp3d.PointCloudLocalTriangulation(self.distinct, True)
            local = triangulation.get_local_triangulation().reshape(-1, 3)
            local = local[(local >= 0).all(axis=1)]
            faces = np.unique(np.sort(local, axis=1), axis=0).astype(np.int64)
            label = self.labels[faces]
            same = (label[:, 0] == label[:, 1]) & (label[:, 1] == label[:, 2])
            # a triangle may not bridge a gap the neighbour graph does not bridge
            corner = self.distinct[faces]
            longest = np.max(np.linalg.norm(corner - np.roll(corner, 1, axis=1), axis=2), axis=1)
            self._faces = faces[same & (longest <= self.cutoff * self.reach)]
        return self._faces

    def faces_starting_at(self, vertices: np.ndarray) -> np.ndarray:
        """(f, 3) triangles whose smallest vertex id is in ``vertices`` (distinct ids).

        The triangle rows are sorted, so these are contiguous runs; a region takes
        its triangles from here instead of scanning all of them.
        """
        faces = self.faces
        if self._face_start is None:
            self._face_start = np.searchsorted(faces[:, 0], np.arange(self.n_distinct + 1))
        begin = self._face_start[vertices]
        length = self._face_start[np.asarray(vertices) + 1] - begin
        offsets = np.repeat(begin - np.cumsum(length) + length, length)
        return faces[offsets + np.arange(length.sum())]

    def prepare(self) -> GeodesicSolver:
        """Build the triangulation now (before forking workers that share it)."""
        _ = self.faces
        return self

    def component_of(self, index: np.ndarray | int) -> np.ndarray:
        """Component label of cloud indices."""
        return self.labels[self.inverse[np.asarray(index)]]

    def _heat_capable(self, component: int) -> bool:
        return bool(self.component_sizes[component] >= self.min_heat_points)

    # ------------------------------------------------------ straightforward
    def distances(self, sources: np.ndarray, *, backend: str = "mesh") -> np.ndarray:
        """Geodesic distances from each source to every cloud point (one full solve each).

        The solver of each component is built on first use and reused for every
        source (one factorisation per component).

        Parameters
        ----------
        sources : (m,) int
            Cloud indices.
        backend : {"mesh", "pointcloud"}
            ``"mesh"``: the heat method on the same filtered triangulation that
            :meth:`nearest` uses, on the whole component (the exact counterpart of
            the local regions). ``"pointcloud"``: potpourri3d's
            ``PointCloudHeatSolver`` on the component, the literal straightforward
            method; its own triangulation can bridge gaps of about two neighbour
            distances (see the folded-sheet test).

        Returns
        -------
        distance : (m, n) float64
            ``inf`` on other components.
        """
        if backend not in ("mesh", "pointcloud"):
            raise ValueError(f"backend must be 'mesh' or 'pointcloud', got {backend!r}")
        sources = self._check_sources(sources)
        out = np.full((len(sources), len(self.points)), np.inf)
        for row, source in enumerate(sources):
            distinct_source = self.inverse[source]
            component = int(self.labels[distinct_source])
            members = np.flatnonzero(self.labels == component)
            distance = np.full(self.n_distinct, np.inf)
            if backend == "mesh":
                region = self._whole_component_region(component, members)
                solver = None
            else:
                region = None
                solver = self._component_solver(component, members)
            if region is not None:
                distance[members] = region.distance_from(int(distinct_source))
            elif solver is not None:
                local = int(np.searchsorted(members, distinct_source))
                distance[members] = np.maximum(solver.compute_distance(local), 0.0)
            else:
                distance[members] = np.linalg.norm(
                    self.distinct[members] - self.distinct[distinct_source], axis=1
                )
            distance[distinct_source] = 0.0
            out[row] = distance[self.inverse]
        return out

    def _component_solver(self, component: int, members: np.ndarray):
        """potpourri3d's PointCloudHeatSolver on one component (None: Euclidean)."""
        if component not in self._component_solvers:
            solver = None
            if self._heat_capable(component):
                try:
                    solver = pp3d.PointCloudHeatSolver(self.distinct[members], self.t_coef)
                except (RuntimeError, ValueError):
                    # too degenerate to triangulate (a thin strand): Euclidean fallback
                    solver = None
            self._component_solvers[component] = solver
        return self._component_solvers[component]

    # --------------------------------------------------------------- nearest
    def nearest(
        self,
        sources: np.ndarray,
        k: int,
        *,
        spread: float = 0.4,
        max_group: int = 64,
        margin: float = 1.05,
        check: float = 1.03,
    ) -> Nearest:
        """The ``k`` geodesically nearest cloud points of each source.

        Parameters
        ----------
        sources : (m,) int
            Cloud indices (repeats allowed).
        k : int
            Points per source (the largest patch size).
        spread : float
            Sources within about ``spread`` patch radii of each other share one local
            heat solver (one factorisation); see :meth:`plan`.
        max_group : int
            At most this many sources share a solver.
        margin : float
            Region radius beyond the group's spread, as a multiple of the graph
            distance from the group's seed to its k-th nearest point.
        check : float
            A result is accepted when every point on the region's cut is at least
            ``check`` times the k-th nearest distance away; otherwise the source is
            retried with a margin 1.5x as wide, and finally on its whole component.

        Returns
        -------
        Nearest
            Rows in the order of ``sources``; ties in distance go to the lower
            cloud index, and each row starts with its source. The distances depend
            slightly (about 1 % of patch membership) on the region a source was
            solved in, hence on the other sources of the call; a given call is
            fully deterministic.
        """
        sources = self._check_sources(sources)
        index = np.full((len(sources), k), -1, dtype=np.int64)
        distance = np.full((len(sources), k), np.inf)
        count = np.zeros(len(sources), dtype=np.int64)
        for task in self.plan(sources, k, spread=spread, max_group=max_group):
            for rows, block in self.solve(task, k, margin=margin, check=check):
                index[rows], distance[rows], count[rows] = block.index, block.distance, block.count
        return Nearest(index, distance, count)

    def plan(
        self, sources: np.ndarray, k: int, *, spread: float = 0.4, max_group: int = 64
    ) -> list[NearestTask]:
        """Split sources into independent tasks of nearby sources (for :meth:`solve`).

        Seeds are a farthest point sample of the sources, dense enough that every
        source lies within ``spread`` times the estimated radius of a k-point patch
        of a seed (Euclidean), and numerous enough that groups average at most
        ``max_group``; each source joins the seed nearest along the neighbour graph.
        Each task is solved on its own, so tasks can go to separate processes; the
        result does not depend on that.

        Parameters
        ----------
        sources : (m,) int
            Cloud indices.
        k : int
            Points per source.
        spread, max_group
            See :meth:`nearest`.

        Returns
        -------
        list of NearestTask
        """
        sources = self._check_sources(sources)
        if k < 1:
            raise ValueError(f"k must be positive, got {k}")
        distinct = self.inverse[sources]
        # a flat disc holding k points: the neighbour graph's reach holds about 10
        patch_radius = self.reach * np.sqrt(k / 10.0)
        tasks = []
        for component in np.unique(self.labels[distinct]):
            positions = np.flatnonzero(self.labels[distinct] == component)
            members_count = int(self.component_sizes[component])
            # local regions pay off once a component is several patches large; below
            # that one solver on the whole component is cheaper (and exact)
            if members_count <= 4 * k or not self._heat_capable(component):
                # one solver for the component (each process builds it once); tasks of
                # max_group sources keep the (rows, k) result blocks small
                for chunk in np.array_split(positions, -(-len(positions) // max_group)):
                    tasks.append(NearestTask(int(component), sources[chunk], chunk, None))
                continue
            unique_distinct = np.unique(distinct[positions])
            seeds = unique_distinct[
                _cover(
                    self.distinct[unique_distinct],
                    spread * patch_radius,
                    -(-len(unique_distinct) // max_group),
                )
            ]
            if len(seeds) == 1:
                group_of = np.zeros(len(positions), dtype=np.int64)
            else:
                # each source joins the seed nearest along the graph (not through the
                # air, so the two plates of a folded sheet stay apart)
                _, _, seed_of = dijkstra(
                    self.graph,
                    directed=True,
                    indices=seeds,
                    min_only=True,
                    return_predecessors=True,
                )
                group_of_node = np.full(self.n_distinct, -1, dtype=np.int64)
                group_of_node[seeds] = np.arange(len(seeds))
                group_of = group_of_node[seed_of[distinct[positions]]]
            for group, seed in enumerate(seeds):
                in_group = positions[group_of == group]
                if len(in_group):
                    tasks.append(
                        NearestTask(int(component), sources[in_group], in_group, int(seed))
                    )
        return tasks

    def solve(
        self, task: NearestTask, k: int, *, margin: float = 1.05, check: float = 1.03
    ) -> Iterator[tuple[np.ndarray, Nearest]]:
        """Solve one task of :meth:`plan`; yields (positions, rows) blocks.

        ``positions`` index the ``sources`` given to :meth:`plan`. A group gets a
        local region unless the cost model says the whole component is cheaper
        (a factorisation costs about ``BUILD_COST`` solves on the same points). See
        :meth:`nearest` for the parameters.
        """
        members = np.flatnonzero(self.labels == task.component)
        distinct = self.inverse[task.sources]
        if task.seed is None:
            region = self._whole_component_region(task.component, members)
            yield task.positions, self._rows(region, members, task.sources, distinct, k)
            return
        groups = [(task.seed, np.arange(len(task.sources)))]
        scale = margin
        while groups:
            if scale > 4 * margin:
                pending = np.concatenate([group for _, group in groups])
                region = self._whole_component_region(task.component, members)
                yield (
                    task.positions[pending],
                    self._rows(region, members, task.sources[pending], distinct[pending], k),
                )
                return
            retry = []
            for seed, group in groups:
                ball = self._graph_ball(seed, k, scale, distinct[group], len(members))
                region, accept = None, None
                local_cost = (BUILD_COST + len(group)) * len(ball)
                if local_cost < len(group) * len(members):
                    region, accept = _Region(self, ball, self.t_coef), check
                if region is None or region.heat is None:
                    region = self._whole_component_region(task.component, members)
                    accept = None
                block = self._rows(
                    region, members, task.sources[group], distinct[group], k, check=accept
                )
                ok = block.count > 0
                if ok.any():
                    yield (
                        task.positions[group[ok]],
                        Nearest(block.index[ok], block.distance[ok], block.count[ok]),
                    )
                if not ok.all():
                    retry.append((seed, group[~ok]))
            # sources whose region proved too small try again together, with a
            # margin half as wide again (failures cluster where patches stretch)
            groups = retry
            scale *= 1.5

    def _rows(self, region, members, sources, distinct, k, *, check=None) -> Nearest:
        """Nearest rows for cloud ``sources`` from one region; count 0 marks a rejection."""
        index = np.full((len(sources), k), -1, dtype=np.int64)
        distance = np.full((len(sources), k), np.inf)
        count = np.zeros(len(sources), dtype=np.int64)
        for row, source in enumerate(distinct):
            chosen, values = self._select(region, members, int(source), k, check=check)
            if chosen is None:
                continue
            index[row, : len(chosen)] = chosen
            distance[row, : len(chosen)] = values
            count[row] = len(chosen)
        return self._expand_duplicates(Nearest(index, distance, count), sources, k)

    def _whole_component_region(self, component: int, members: np.ndarray) -> _Region | None:
        """The heat solver on a whole component (None: Euclidean fallback)."""
        if component not in self._component_regions:
            region = None
            if self._heat_capable(component):
                try:
                    region = _Region(self, members, self.t_coef)
                except (RuntimeError, ValueError):
                    region = None
                if region is not None and region.heat is None:
                    region = None
            self._component_regions[component] = region
        return self._component_regions[component]

    def _graph_ball(self, seed, k, scale, group, component_size) -> np.ndarray:
        """Points within (group spread + scale * r_k(seed)) graph distance of ``seed``."""
        # first guess: twice the radius of a flat disc of k points; grown as needed
        limit = 2.0 * self.reach * np.sqrt(k / 10.0) * scale
        while True:
            distance = dijkstra(self.graph, directed=True, indices=int(seed), limit=limit)
            reached = np.flatnonzero(np.isfinite(distance))
            if len(reached) == component_size:
                return reached
            if len(reached) > k and np.isfinite(distance[group]).all():
                kth = np.partition(distance[reached], k - 1)[k - 1]
                # plus a few neighbour reaches: small patches need an absolute margin too
                radius = distance[group].max() + scale * kth + 2.0 * self.reach
                if radius <= limit:
                    return np.flatnonzero(distance <= radius)
                limit = radius
            else:
                limit *= 2.0

    def _select(self, region, members, source, k, *, check=None):
        """(distinct ids, distances) of the k nearest of ``source``; (None, None) if rejected."""
        if region is None:
            values = np.linalg.norm(self.distinct[members] - self.distinct[source], axis=1)
            vertices = members
        else:
            values = region.distance_from(source)
            vertices = region.vertices
        chosen = smallest_k(values, k)
        # the source first, even if a tie at distance zero would order it later
        source_position = np.searchsorted(vertices, source)
        chosen = np.concatenate([[source_position], chosen[chosen != source_position]])
        chosen = chosen[: max(1, min(k, len(chosen)))]
        if check is not None and len(region.boundary):
            boundary = values[region.boundary]
            boundary = boundary[np.isfinite(boundary)]
            if len(chosen) < k or (len(boundary) and boundary.min() < check * values[chosen[-1]]):
                return None, None
        return vertices[chosen], values[chosen]

    # ----------------------------------------------------------------- helpers
    def _check_sources(self, sources) -> np.ndarray:
        sources = np.atleast_1d(np.asarray(sources))
        if sources.ndim != 1 or not np.issubdtype(sources.dtype, np.integer):
            raise ValueError("sources must be a 1-d array of integer indices")
        if len(sources) and (sources.min() < 0 or sources.max() >= len(self.points)):
            raise ValueError(f"source index out of range for {len(self.points)} points")
        return sources.astype(np.int64)

    def _expand_duplicates(self, result: Nearest, sources: np.ndarray, k: int) -> Nearest:
        """Map distinct-point results to cloud indices; copies share their distance."""
        if not self.has_duplicates:
            index = result.index.copy()
            index[:, 0] = np.where(result.count > 0, sources, -1)
            return Nearest(index, result.distance, result.count)
        copies = sp.csr_matrix(
            (np.ones(len(self.points)), (self.inverse, np.arange(len(self.points)))),
            shape=(self.n_distinct, len(self.points)),
        )
        index = np.full((len(sources), k), -1, dtype=np.int64)
        distance = np.full((len(sources), k), np.inf)
        count = np.zeros(len(sources), dtype=np.int64)
        for row, source in enumerate(sources):
            valid = result.count[row]
            if valid == 0:  # a rejected row stays rejected
                continue
            distinct = result.index[row, :valid]
            expanded = [copies.indices[copies.indptr[d] : copies.indptr[d + 1]] for d in distinct]
            lengths = np.array([len(e) for e in expanded], dtype=np.int64)
            cloud = np.concatenate(expanded) if expanded else np.zeros(0, dtype=np.int64)
            values = np.repeat(result.distance[row, :valid], lengths)
            # the source first, then by (distance, cloud index)
            order = np.lexsort((cloud, values))
            cloud, values = cloud[order], values[order]
            first = np.flatnonzero(cloud == source)
            cloud = np.concatenate([[source], np.delete(cloud, first)])
            values = np.concatenate([[0.0], np.delete(values, first)])
            n = min(k, len(cloud))
            index[row, :n] = cloud[:n]
            distance[row, :n] = values[:n]
            count[row] = n
        return Nearest(index, distance, count)
