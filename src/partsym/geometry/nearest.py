"""Nearest points in a fixed set, on a uniform grid of cells (compiled).

Region growing asks two kinds of nearest-point questions, tens of thousands of
queries at a time, and a SciPy k-d tree answered both at about 0.5 µs a query
plus its call overhead (``benchmarks/bench_nearest.py`` measures both against it):

* local ICP (:func:`partsym.detect.merge.refine_symmetric`): the nearest of ~1000
  points to each of ~1000 queries, tens of times per refinement, and orbit
  completion's refinement on the whole cloud (:class:`NearestPoints`);
* consistent growth (:mod:`partsym.detect.grow`): the nearest of a 16k-point
  cloud within a few spacings of each node's image (:class:`NearestWithin`; from
  compiled code one query at a time, :func:`nearest_within_one`).

Both sort the points by cell and scan the cells around a query ring by ring
(Chebyshev distance in cells), skipping a cell whose box is no nearer than the
best point so far, and stopping once no unscanned cell can hold a nearer point
(after ring 1 for a bounded search: its cells are at least the radius wide).
Exact: every query gets a point at the smallest distance (of equally near
points, the first scanned), or ``-1`` beyond the bound, as SciPy's
``distance_upper_bound`` (strictly within).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Mean points per occupied cell that :class:`NearestPoints` aims at (points on a
#: surface fill about n^(2/3) of n^(3/3) cells, so the size follows the area).
POINTS_PER_CELL = 2.0
#: Cells per axis of :class:`NearestPoints`, at most.
MAX_CELLS = 32
#: Cells per axis of :class:`NearestWithin`, at most (cells grow beyond the radius).
GRID_CELLS = 128


@njit(cache=True, nogil=True, inline="always")
def _nearest_one(
    qx, qy, qz, points, cell_start, origin, cell, dims, bound2, last_ring
):  # pragma: no cover - compiled
    """Row (in ``points``, sorted by cell) of the point nearest to ``(qx, qy, qz)``.

    ``bound2``: squared distance a point must be strictly within (``inf``: none);
    ``last_ring``: the outermost ring scanned. ``-1`` where no point qualifies.
    """
    # the query's cell, clamped to the grid: a query outside it is only farther
    # from every cell beyond the clamped one, so the ring bound below holds
    cx = min(max(int(np.floor((qx - origin[0]) / cell)), 0), dims[0] - 1)
    cy = min(max(int(np.floor((qy - origin[1]) / cell)), 0), dims[1] - 1)
    cz = min(max(int(np.floor((qz - origin[2]) / cell)), 0), dims[2] - 1)
    best = bound2
    best_row = -1
    for ring in range(last_ring + 1):
        for ix in range(max(cx - ring, 0), min(cx + ring + 1, dims[0])):
            edge_x = ix == cx - ring or ix == cx + ring
            low = origin[0] + ix * cell
            gx = max(0.0, low - qx, qx - low - cell)
            for iy in range(max(cy - ring, 0), min(cy + ring + 1, dims[1])):
                edge_y = edge_x or iy == cy - ring or iy == cy + ring
                low = origin[1] + iy * cell
                gy = max(0.0, low - qy, qy - low - cell)
                for iz in range(max(cz - ring, 0), min(cz + ring + 1, dims[2])):
                    if not (edge_y or iz == cz - ring or iz == cz + ring):
                        continue  # inside the shell: scanned in an earlier ring
                    low = origin[2] + iz * cell
                    gz = max(0.0, low - qz, qz - low - cell)
                    if gx * gx + gy * gy + gz * gz >= best:
                        continue  # the whole cell is no nearer than the best point
                    c = (ix * dims[1] + iy) * dims[2] + iz
                    for row in range(cell_start[c], cell_start[c + 1]):
                        d2 = (
                            (points[row, 0] - qx) ** 2
                            + (points[row, 1] - qy) ** 2
                            + (points[row, 2] - qz) ** 2
                        )
                        if d2 < best:
                            best = d2
                            best_row = row
        # every point in an unscanned cell is at least ring * cell away
        if best_row >= 0 and best <= (ring * cell) ** 2:
            break
    return best_row


@njit(cache=True, nogil=True)
def _nearest(
    queries, points, cell_start, origin, cell, dims, bound2, last_ring
):  # pragma: no cover - compiled
    """:func:`_nearest_one` of every query row."""
    found = np.empty(queries.shape[0], np.int64)
    for k in range(queries.shape[0]):
        found[k] = _nearest_one(
            queries[k, 0], queries[k, 1], queries[k, 2],
            points, cell_start, origin, cell, dims, bound2, last_ring,
        )  # fmt: skip
    return found


@njit(cache=True, nogil=True)
def nearest_within_one(qx, qy, qz, grid) -> int:  # pragma: no cover - compiled
    """In compiled code: :meth:`NearestWithin.query` of one point, ``grid`` being
    :meth:`NearestWithin.kernel_args`."""
    points, cell_start, origin, cell, dims, order, bound2 = grid
    row = _nearest_one(qx, qy, qz, points, cell_start, origin, cell, dims, bound2, 1)
    return order[row] if row >= 0 else -1


class _CellGrid:
    """Points sorted by the cell of a uniform grid (cells of side ``cell``)."""

    def __init__(self, points: np.ndarray, cell: float) -> None:
        low = points.min(axis=0)
        self.origin = low
        self.cell = float(cell)
        self.dims = np.maximum(np.floor((points.max(axis=0) - low) / cell).astype(np.int64) + 1, 1)
        index = np.minimum(np.floor((points - low) / cell).astype(np.int64), self.dims - 1)
        flat = (index[:, 0] * self.dims[1] + index[:, 1]) * self.dims[2] + index[:, 2]
        self.order = np.argsort(flat, kind="stable")
        self.sorted = np.ascontiguousarray(points[self.order])
        counts = np.bincount(flat, minlength=int(np.prod(self.dims)))
        self.cell_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def _query(self, queries: np.ndarray, bound2: float, last_ring: int) -> np.ndarray:
        rows = _nearest(
            np.ascontiguousarray(queries, dtype=np.float64), self.sorted, self.cell_start,
            self.origin, self.cell, self.dims, bound2, last_ring,
        )  # fmt: skip
        return np.where(rows >= 0, self.order[np.maximum(rows, 0)], -1)


def _checked(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        raise ValueError(f"points must have shape (n, 3) with n >= 1, got {points.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points must be finite")
    return points


class NearestPoints(_CellGrid):
    """The nearest of a fixed point set to any query point (exact).

    Parameters
    ----------
    points : (n, 3) float
        At least one point, finite.
    """

    def __init__(self, points: np.ndarray) -> None:
        points = _checked(points)
        extent = points.max(axis=0) - points.min(axis=0)
        # cells of a size where a surface of that extent holds POINTS_PER_CELL per cell
        area = 2.0 * (extent[0] * extent[1] + extent[1] * extent[2] + extent[0] * extent[2])
        cell = float(np.sqrt(max(area, 1e-24) * POINTS_PER_CELL / len(points)))
        super().__init__(points, max(cell, float(extent.max()) / MAX_CELLS, 1e-12))

    def query(self, queries: np.ndarray) -> np.ndarray:
        """``(q,)`` int64: index (into the points given) of the nearest point to each query."""
        return self._query(queries, np.inf, int(self.dims.max()))


class NearestWithin(_CellGrid):
    """The nearest point within a fixed radius (exact; ``-1`` beyond it).

    Consistent growth asks for the nearest node to every node's image under every
    transform, several times per symmetry: 16k queries per transform.

    Parameters
    ----------
    points : (n, 3) float
    radius : float
        The largest radius of the queries.
    """

    def __init__(self, points: np.ndarray, radius: float) -> None:
        points = _checked(points)
        self.radius = float(radius)
        extent = float((points.max(axis=0) - points.min(axis=0)).max())
        super().__init__(points, max(self.radius, extent / GRID_CELLS, 1e-12))

    def query(self, queries: np.ndarray, radius: float | None = None) -> np.ndarray:
        """``(q,)`` int64: the nearest point's index within ``radius`` (default: the
        grid's) of each query, ``-1`` for none."""
        radius = self.radius if radius is None else float(radius)
        if radius > self.radius:
            raise ValueError(f"radius {radius} exceeds the grid's {self.radius}")
        # cells are at least the radius wide: rings 0 and 1 hold every point within it
        return self._query(queries, radius * radius, 1)

    def kernel_args(self, radius: float | None = None) -> tuple:
        """The grid as one tuple for :func:`nearest_within_one` (compiled callers)."""
        radius = self.radius if radius is None else float(radius)
        if radius > self.radius:
            raise ValueError(f"radius {radius} exceeds the grid's {self.radius}")
        return (
            self.sorted, self.cell_start, np.asarray(self.origin, dtype=np.float64),
            self.cell, self.dims, self.order, radius * radius,
        )  # fmt: skip
