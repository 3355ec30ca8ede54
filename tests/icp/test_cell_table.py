"""The nearest-neighbour candidate table against a brute-force reference."""

from __future__ import annotations

import numpy as np
import pytest

from partsym.icp import kernels


def _reference(points: np.ndarray, cell_size: float, band: int):
    """Every cell within ``band`` cells of an occupied one: the points within |c - p_c| + 2r."""
    lo = points.min(axis=0) - band * cell_size
    high = points.max(axis=0) + band * cell_size
    dims = np.maximum(np.ceil((high - lo) / cell_size).astype(int), 1)
    occupied = np.zeros(tuple(dims), bool)
    index = np.minimum(((points - lo) / cell_size).astype(int), dims - 1)
    occupied[tuple(index.T)] = True
    near = np.zeros_like(occupied)
    for ix, iy, iz in np.argwhere(occupied):
        near[max(ix - band, 0) : ix + band + 1, max(iy - band, 0) : iy + band + 1,
             max(iz - band, 0) : iz + band + 1] = True  # fmt: skip
    lists = {}
    for ix, iy, iz in np.argwhere(near):
        centre = lo + (np.array([ix, iy, iz]) + 0.5) * cell_size
        distance2 = ((points - centre) ** 2).sum(axis=1)
        limit = (np.sqrt(distance2.min()) + np.sqrt(3.0) * cell_size) ** 2 * (1 + 1e-9)
        listed = np.flatnonzero(distance2 <= limit)
        # rival pruning: drop p when a rival (one of the RIVALS points nearest to the
        # centre) is nearer than p at all eight corners of the cell (|q-p|^2 - |q-r|^2
        # is linear in q, so the corners decide)
        rivals = np.argsort(distance2, kind="stable")[: kernels.RIVALS]
        corners = centre + 0.5 * cell_size * np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
        )
        to_corner = ((corners[None, :, :] - points[:, None, :]) ** 2).sum(axis=2)  # (n, 8)
        gaps = (to_corner[listed, None, :] - to_corner[None, rivals, :]).min(axis=2)
        keep = (gaps <= 1e-9 * (1.0 + distance2[listed, None])).all(axis=1)
        lists[int((ix * dims[1] + iy) * dims[2] + iz)] = listed[keep]
    return dims, lists


@pytest.mark.parametrize("n_points", [40, 300])
def test_candidate_lists_match_a_brute_force_scan(n_points):
    rng = np.random.default_rng(n_points)
    # a curved sheet, like a patch: most cells lie off the surface
    uv = rng.uniform(-1, 1, size=(n_points, 2))
    points = np.column_stack([uv, 0.3 * np.sin(2 * uv[:, 0]) * uv[:, 1]])
    band = 3
    frame, dims, cell_start, candidates = kernels.build_cell_table(points, 0.2, band)
    want_dims, want = _reference(points, 0.2, band)
    np.testing.assert_array_equal(dims, want_dims)
    assert len(want) > 0
    counts = np.diff(cell_start)
    assert set(np.flatnonzero(counts > 0)) == set(want)  # lists exactly on the band
    for cell, expected in want.items():
        got = candidates[cell_start[cell] : cell_start[cell + 1]]
        np.testing.assert_array_equal(got, expected)  # the same rows, ascending


@pytest.mark.parametrize("n_points", [40, 300])
def test_every_query_in_a_cell_finds_its_nearest_point_in_the_list(n_points):
    """Exactness of the pruned lists: brute force over random queries in every cell."""
    rng = np.random.default_rng(100 + n_points)
    uv = rng.uniform(-1, 1, size=(n_points, 2))
    points = np.column_stack([uv, 0.3 * np.sin(2 * uv[:, 0]) * uv[:, 1]])
    cell_size, band = 0.2, 3
    frame, dims, cell_start, candidates = kernels.build_cell_table(points, cell_size, band)
    counts = np.diff(cell_start)
    assert counts[counts > 0].mean() < 8  # pruning keeps a few candidates per cell (~2-7)
    for cell in np.flatnonzero(counts > 0):
        ix, rest = divmod(int(cell), int(dims[1] * dims[2]))
        iy, iz = divmod(rest, int(dims[2]))
        low = frame[:3] + np.array([ix, iy, iz]) * cell_size
        queries = low + rng.uniform(0, cell_size, size=(8, 3))
        distance2 = ((queries[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
        listed = candidates[cell_start[cell] : cell_start[cell + 1]]
        np.testing.assert_array_equal(distance2[:, listed].min(axis=1), distance2.min(axis=1))
