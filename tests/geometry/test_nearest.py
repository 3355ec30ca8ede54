"""partsym.geometry.nearest: exact nearest points on a grid, against SciPy's k-d tree."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from partsym.geometry.nearest import NearestPoints


def _clouds(rng):
    sphere = rng.normal(size=(1000, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    return {
        "sphere": sphere * (4.0, 1.0, 0.5),  # elongated: many empty cells
        "plane": np.c_[rng.random((800, 2)), np.zeros(800)],
        "line": np.c_[rng.random(300), np.zeros((300, 2))],
        "volume": rng.random((700, 3)),
        "one point": np.array([[0.2, -0.1, 0.3]]),
        "duplicates": np.repeat(rng.random((50, 3)), 3, axis=0),
    }


@pytest.mark.parametrize("name", list(_clouds(np.random.default_rng(0))))
def test_nearest_points_are_at_the_kdtree_distance(name):
    rng = np.random.default_rng(1)
    points = _clouds(np.random.default_rng(0))[name]
    grid = NearestPoints(points)
    near = points[rng.integers(0, len(points), 1500)] + rng.normal(scale=0.05, size=(1500, 3))
    far = rng.uniform(-20, 20, size=(300, 3))  # outside the grid, most of them
    queries = np.concatenate([near, far, points])
    index = grid.query(queries)
    expected, _ = cKDTree(points).query(queries)
    found = np.linalg.norm(points[index] - queries, axis=1)
    # exact up to rounding: equally near points may be told apart differently
    np.testing.assert_allclose(found, expected, rtol=0, atol=1e-12)


def test_nearest_points_reject_an_empty_or_misshapen_set():
    with pytest.raises(ValueError, match="shape"):
        NearestPoints(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="shape"):
        NearestPoints(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="finite"):
        NearestPoints(np.array([[0.0, np.nan, 0.0]]))
