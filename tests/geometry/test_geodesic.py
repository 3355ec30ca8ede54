"""Heat-method geodesic distances against analytic references (partsym.geodesic).

Tolerances are stated where they are used; they come from the heat method's own
accuracy at these sampling densities (measured margins are about 1.5-2x).
"""

from __future__ import annotations

import numpy as np
import pytest

from partsym.errors import InputError
from partsym.geometry.geodesic import GeodesicSolver, knn_graph, smallest_k


def great_circle(points, sources):
    return np.arccos(np.clip(points[sources] @ points.T, -1.0, 1.0))


@pytest.fixture(scope="module")
def sphere(sphere_cloud):
    points = sphere_cloud(8192)
    return points, GeodesicSolver(points).prepare()


def test_reference_distances_match_great_circle(sphere):
    points, solver = sphere
    sources = np.array([0, 1, 2, 3])
    exact = great_circle(points, sources)
    heat = solver.distances(sources)
    assert heat.shape == (4, len(points))
    near = exact <= 1.0
    # 8192 points: measured max 0.039 within 1 rad, 0.070 overall, mean relative 1.9 %
    assert np.abs(heat - exact)[near].max() < 0.06
    assert np.abs(heat - exact).max() < 0.10
    far = exact > 0.1
    assert np.mean(np.abs(heat - exact)[far] / exact[far]) < 0.035


def test_nearest_distances_match_great_circle_and_form_caps(sphere):
    points, solver = sphere
    sources = np.arange(8)
    k = 1024
    result = solver.nearest(sources, k)
    exact = great_circle(points, sources)
    assert result.index.shape == (8, k) and result.distance.shape == (8, k)
    assert np.all(result.count == k)
    assert np.array_equal(result.index[:, 0], sources)
    assert np.all(np.diff(result.distance, axis=1) >= 0)
    for row in range(len(sources)):
        members = result.index[row]
        assert len(np.unique(members)) == k
        # measured max 0.030 over patches of radius ~0.7 rad
        assert np.abs(result.distance[row] - exact[row, members]).max() < 0.045
        true_cap = np.argsort(exact[row], kind="stable")[:k]
        true_radius = exact[row, true_cap[-1]]
        overlap = len(np.intersect1d(true_cap, members))
        assert overlap / (2 * k - overlap) > 0.95  # measured >= 0.984
        assert exact[row, members].max() < 1.05 * true_radius  # a cap, not a blob


def test_local_regions_agree_with_whole_component_solve(sphere):
    points, solver = sphere
    sources = np.arange(0, 64, 8)
    local = solver.nearest(sources, 512)
    # regions cover the whole sphere when k is a large share of it: the reference
    whole = solver.nearest(sources, 4096)
    for row in range(len(sources)):
        a, b = set(local.index[row]), set(whole.index[row, :512])
        assert len(a & b) / len(a | b) > 0.95


def test_two_separate_spheres_never_mix(sphere_cloud):
    left = sphere_cloud(3000, seed=1, centre=(-2.0, 0.0, 0.0))
    right = sphere_cloud(1000, seed=2, centre=(2.0, 0.0, 0.0), radius=0.6)
    points = np.concatenate([left, right])
    solver = GeodesicSolver(points)
    assert solver.n_components == 2
    assert np.array_equal(np.bincount(solver.labels), [3000, 1000])
    assert solver.component_of([0, 3999]).tolist() == [0, 1]
    heat = solver.distances(np.array([0, 3000]))
    assert np.isinf(heat[0, 3000:]).all() and np.isfinite(heat[0, :3000]).all()
    assert np.isinf(heat[1, :3000]).all() and np.isfinite(heat[1, 3000:]).all()
    result = solver.nearest(np.array([0, 5, 3000, 3001]), 1500)
    # left sphere: a full patch on its own sphere
    assert np.all(result.count[:2] == 1500) and np.all(result.index[:2] < 3000)
    # right sphere has 1000 points < k: the patch is the whole component
    assert np.all(result.count[2:] == 1000)
    for row in (2, 3):
        assert set(result.index[row, :1000]) == set(range(3000, 4000))
        assert np.all(result.index[row, 1000:] == -1)
        assert np.isinf(result.distance[row, 1000:]).all()


def test_folded_sheet_patch_stays_on_its_plate(folded_sheet):
    gap = 0.06  # about 2 neighbour distances at 8192 points
    points = folded_sheet(8192, gap)
    solver = GeodesicSolver(points)
    assert solver.n_components == 1
    centre = int(np.argmin(np.linalg.norm(points - [0.3, 0.5, 0.0], axis=1)))
    result = solver.nearest(np.array([centre]), 512)
    assert np.all(points[result.index[0], 2] < gap / 2)
    # the upper plate at x < 0.5 is >= 0.7 + 0.06 + 0.5 along the surface, 0.06 through the air
    upper = (points[:, 2] >= gap * 0.999) & (points[:, 0] < 0.5)
    heat = solver.distances(np.array([centre]))[0]
    assert heat[upper].min() > 1.1
    # potpourri3d's own point-cloud triangulation bridges this gap (why partsym filters)
    bridged = solver.distances(np.array([centre]), backend="pointcloud")[0]
    assert bridged[upper].min() < 0.5


def test_planar_cloud_geodesic_is_euclidean():
    rng = np.random.default_rng(3)
    points = np.c_[rng.uniform(0, 1, (4096, 2)), np.zeros(4096)]
    solver = GeodesicSolver(points)
    centre = int(np.argmin(np.linalg.norm(points - [0.5, 0.5, 0.0], axis=1)))
    result = solver.nearest(np.array([centre]), 512)
    euclid = np.linalg.norm(points[result.index[0]] - points[centre], axis=1)
    # patch radius ~0.2; heat error at 4096 points measured 0.006
    assert np.abs(result.distance[0] - euclid).max() < 0.015


def test_duplicate_points_share_their_distance(sphere_cloud):
    base = sphere_cloud(2048, seed=4)
    points = np.concatenate([base, base[:100]])  # points 2048.. copy 0..99
    solver = GeodesicSolver(points)
    assert solver.has_duplicates and solver.n_distinct == 2048
    heat = solver.distances(np.array([5, 2048 + 5]))
    assert np.array_equal(heat[0], heat[1])
    assert np.array_equal(heat[0, :100], heat[0, 2048:])
    result = solver.nearest(np.array([2048 + 7]), 256)
    assert result.index[0, 0] == 2048 + 7  # the source itself first
    assert 7 in result.index[0, :2]  # its copy right after, at distance 0
    assert len(np.unique(result.index[0])) == 256


def test_deterministic(sphere_cloud):
    points = sphere_cloud(4096, seed=5)
    a = GeodesicSolver(points).nearest(np.arange(0, 4096, 97), 700)
    b = GeodesicSolver(points).nearest(np.arange(0, 4096, 97), 700)
    assert np.array_equal(a.index, b.index)
    assert np.array_equal(a.distance, b.distance)


@pytest.mark.parametrize(
    ("points", "problem"),
    [
        (np.c_[np.linspace(0, 1, 50), 2 * np.linspace(0, 1, 50), np.zeros(50)], "collinear"),
        (np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]] * 5), "distinct"),
        (np.array([[0.0, 0, 0], [1, 0, np.nan], [0, 1, 0], [0, 0, 1]]), "non-finite"),
        (np.zeros((5, 2)), "shape"),
    ],
)
def test_bad_clouds_are_refused(points, problem):
    with pytest.raises(InputError, match=problem):
        GeodesicSolver(points)


def test_tiny_component_falls_back_to_euclidean(sphere_cloud):
    main = sphere_cloud(2000, seed=6)
    speck = np.array([[5.0, 0, 0], [5.01, 0, 0], [5.0, 0.01, 0], [5.0, 0, 0.01], [5.01, 0.01, 0]])
    points = np.concatenate([main, speck])
    solver = GeodesicSolver(points)
    assert solver.n_components == 2
    result = solver.nearest(np.array([2001]), 10)
    assert result.count[0] == 5
    expected = np.linalg.norm(points[result.index[0, :5]] - points[2001], axis=1)
    assert np.allclose(result.distance[0, :5], expected)


def test_smallest_k_breaks_ties_by_index():
    values = np.array([3.0, 1.0, 2.0, 1.0, np.inf, 2.0, 1.0])
    assert smallest_k(values, 4).tolist() == [1, 3, 6, 2]
    assert smallest_k(values, 10).tolist() == [1, 3, 6, 2, 5, 0]


def test_knn_graph_cuts_long_edges(sphere_cloud):
    points = np.concatenate([sphere_cloud(500, seed=7), sphere_cloud(20, seed=8, centre=(9, 0, 0))])
    graph, reach = knn_graph(points, k=10, cutoff=2.0)
    assert (graph != graph.T).nnz == 0
    assert graph.data.max() <= 2.0 * reach
    rows, cols = graph.nonzero()
    assert not np.any((rows < 500) & (cols >= 500))
