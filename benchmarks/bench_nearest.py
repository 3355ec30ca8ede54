"""Nearest-point queries of region growing: the compiled grids against SciPy's k-d tree.

Two query kinds dominate :mod:`partsym.detect.grow` once verification is done:

* local symmetric ICP (:func:`partsym.detect.merge.refine_symmetric`): the nearest
  of 1024 points to each of 1024 queries, tens of times per refinement —
  :class:`partsym.geometry.nearest.NearestPoints` against ``cKDTree.query``;
* consistent growth: the nearest of a 16k-point cloud within a few spacings of
  each of 16k queries — :class:`partsym.geometry.nearest.NearestWithin` against
  ``cKDTree.query(distance_upper_bound=...)``.

Both on a sphere's surface sample (queries: the points moved by a third of a
spacing), one thread, best of ``--repeat`` runs; the answers are checked equal
(distances for the exact grid, indices for the bounded one) before timing. The
printed ratio is tree time over grid time, measured in the same run.

Usage::

    python benchmarks/bench_nearest.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial import cKDTree


def _sphere(n: int, rng: np.random.Generator) -> np.ndarray:
    points = rng.normal(size=(n, 3))
    return points / np.linalg.norm(points, axis=1, keepdims=True)


def _best(function, repeat: int) -> float:
    function()  # compiled on first use
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        function()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    from partsym.geometry.nearest import NearestPoints, NearestWithin

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rows = []

    small = _sphere(1024, rng)
    spacing = float(np.median(cKDTree(small).query(small, 2)[0][:, 1]))
    queries = small + rng.normal(scale=spacing / 3, size=small.shape)
    grid, tree = NearestPoints(small), cKDTree(small)
    found = np.linalg.norm(small[grid.query(queries)] - queries, axis=1)
    assert np.allclose(found, tree.query(queries)[0], rtol=0, atol=1e-12)
    rows.append((
        "refine_symmetric: 1024 in 1024",
        _best(lambda: tree.query(queries), args.repeat),
        _best(lambda: grid.query(queries), args.repeat),
    ))  # fmt: skip

    cloud = _sphere(16384, rng)
    spacing = float(np.median(cKDTree(cloud).query(cloud, 2)[0][:, 1]))
    radius = 3.0 * spacing
    queries = cloud + rng.normal(scale=spacing / 3, size=cloud.shape)
    within, tree = NearestWithin(cloud, radius), cKDTree(cloud)
    distance, index = tree.query(queries, distance_upper_bound=radius)
    assert np.array_equal(within.query(queries), np.where(np.isfinite(distance), index, -1))
    rows.append((
        "consistent growth: 16384 in 16384, bounded",
        _best(lambda: tree.query(queries, distance_upper_bound=radius), args.repeat),
        _best(lambda: within.query(queries), args.repeat),
    ))  # fmt: skip

    print(f"{'query':44s} {'k-d tree ms':>12s} {'grid ms':>9s} {'ratio':>6s}")
    for name, tree_s, grid_s in rows:
        print(f"{name:44s} {1e3 * tree_s:12.3f} {1e3 * grid_s:9.3f} {tree_s / grid_s:6.2f}")


if __name__ == "__main__":
    main()
