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
        lists[int((ix * dims[1] + iy) * dims[2] + iz)] = np.flatnonzero(distance2 <= limit)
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
