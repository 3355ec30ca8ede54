"""Exact nearest points in a small fixed set, on a uniform grid (compiled).

Local ICP (:func:`partsym.detect.merge.refine_symmetric`) asks, tens of times per
refinement and hundreds of refinements per shape, for the nearest of ~1000
points to each of ~1000 queries. A SciPy k-d tree answers in about 0.5 µs per
query plus its call overhead; scanning the grid cells around a query, ring by
ring until no unscanned cell can hold a nearer point (and skipping the cells
whose box is no nearer than the best point so far), answers the same question
several times faster (``benchmarks/bench_nearest.py``).

Exact: every query gets a point at the smallest distance (of equally near
points, the first scanned: ties are resolved differently from a k-d tree's, and
only ties).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Mean points per occupied cell that the grid's cell size aims at (points on a
#: surface fill about n^(2/3) of n^(3/3) cells, so the size follows the area).
POINTS_PER_CELL = 2.0
#: Cells per axis, at most.
MAX_CELLS = 32


@njit(cache=True, nogil=True)
def _nearest(queries, points, cell_start, origin, cell, dims):  # pragma: no cover - compiled
    """Row (in ``points``, sorted by cell) of the nearest point to each query."""
    n = queries.shape[0]
    found = np.empty(n, np.int64)
    for k in range(n):
        qx, qy, qz = queries[k, 0], queries[k, 1], queries[k, 2]
        # the query's cell, clamped to the grid: a query outside it is only farther
        # from every cell beyond the clamped one, so the ring bound below holds
        cx = min(max(int(np.floor((qx - origin[0]) / cell)), 0), dims[0] - 1)
        cy = min(max(int(np.floor((qy - origin[1]) / cell)), 0), dims[1] - 1)
        cz = min(max(int(np.floor((qz - origin[2]) / cell)), 0), dims[2] - 1)
        best = np.inf
        best_row = -1
        ring = 0
        last = max(dims[0], dims[1], dims[2])
        while ring <= last:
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
            ring += 1
        found[k] = best_row
    return found


class NearestPoints:
    """The nearest of a fixed point set to any query point (exact; compiled grid).

    Parameters
    ----------
    points : (n, 3) float
        At least one point, finite.
    """

    def __init__(self, points: np.ndarray) -> None:
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or not len(points):
            raise ValueError(f"points must have shape (n, 3) with n >= 1, got {points.shape}")
        if not np.isfinite(points).all():
            raise ValueError("points must be finite")
        low, high = points.min(axis=0), points.max(axis=0)
        extent = high - low
        # cells of a size where a surface of that extent holds POINTS_PER_CELL per cell
        area = 2.0 * (extent[0] * extent[1] + extent[1] * extent[2] + extent[0] * extent[2])
        cell = float(np.sqrt(max(area, 1e-24) * POINTS_PER_CELL / len(points)))
        cell = max(cell, float(extent.max()) / MAX_CELLS, 1e-12)
        self.origin = low
        self.cell = cell
        self.dims = np.maximum(np.floor(extent / cell).astype(np.int64) + 1, 1)
        index = np.minimum(np.floor((points - low) / cell).astype(np.int64), self.dims - 1)
        flat = (index[:, 0] * self.dims[1] + index[:, 1]) * self.dims[2] + index[:, 2]
        self.order = np.argsort(flat, kind="stable")
        self.sorted = np.ascontiguousarray(points[self.order])
        counts = np.bincount(flat, minlength=int(np.prod(self.dims)))
        self.cell_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)

    def query(self, queries: np.ndarray) -> np.ndarray:
        """``(q,)`` int64: index (into the points given) of the nearest point to each query."""
        rows = _nearest(
            np.ascontiguousarray(queries, dtype=np.float64), self.sorted, self.cell_start,
            self.origin, self.cell, self.dims,
        )  # fmt: skip
        return self.order[rows]
