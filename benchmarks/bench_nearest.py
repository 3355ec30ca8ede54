"""Kernels of region growing: the compiled grids against SciPy's k-d tree, and the fit.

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
printed ratio is baseline time over ours (tree over grid), measured in the same run.

A third row times :func:`partsym.detect.merge.fit_similarity` (2048 point pairs,
the size of one symmetric-ICP iteration: compiled one-pass moments) against the
two-pass NumPy Umeyama fit it replaced (:func:`numpy_fit`), after checking that
both give the same map within 1e-9.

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


def numpy_fit(source: np.ndarray, target: np.ndarray, reflection: bool, scale) -> np.ndarray:
    """The NumPy Umeyama fit (centred copies, ``b.T @ a``), the baseline of the third row."""
    mu_s, mu_t = source.mean(axis=0), target.mean(axis=0)
    a, b = source - mu_s, target - mu_t
    u, sigma, vt = np.linalg.svd(b.T @ a / len(a))
    signs = np.ones(3)
    if (np.linalg.det(u @ vt) < 0) != reflection:
        signs[2] = -1.0
    rotation = u @ np.diag(signs) @ vt
    if scale is None:
        scale = float(np.sum(sigma * signs) / np.mean(np.sum(a * a, axis=1)))
    m = np.eye(4)
    m[:3, :3] = scale * rotation
    m[:3, 3] = mu_t - scale * rotation @ mu_s
    return m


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

    from partsym.detect.merge import fit_similarity

    source = rng.normal(size=(2048, 3))
    turn, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    turn *= np.sign(np.linalg.det(turn))
    target = source @ turn.T + 0.3 + rng.normal(scale=0.01, size=source.shape)
    assert np.allclose(fit_similarity(source, target, False, None),
                       numpy_fit(source, target, False, None), atol=1e-9)  # fmt: skip
    rows.append((
        "fit_similarity: 2048 pairs (NumPy / compiled)",
        _best(lambda: numpy_fit(source, target, False, 1.0), args.repeat),
        _best(lambda: fit_similarity(source, target, False, 1.0), args.repeat),
    ))  # fmt: skip

    print(f"{'kernel':44s} {'baseline ms':>12s} {'ours ms':>9s} {'ratio':>6s}")
    for name, tree_s, grid_s in rows:
        print(f"{name:44s} {1e3 * tree_s:12.3f} {1e3 * grid_s:9.3f} {tree_s / grid_s:6.2f}")


if __name__ == "__main__":
    main()
