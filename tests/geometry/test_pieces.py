"""partsym.geometry.pieces: mesh pieces and the subdivision samples copies share.

References: constructed meshes whose pieces and copies are known, exact
barycentric identities of a triangle's uniform subdivision, and the similarity
maps that place the copies.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from partsym.constants import DELTA_SIM
from partsym.geometry.pieces import PieceSampler, piece_labels, subdivision_samples
from partsym.icp.align import icp_distance

# An asymmetric piece: an L of two boxes, one mesh.
ELL = trimesh.util.concatenate(
    [
        trimesh.creation.box((1.0, 0.3, 0.2)),
        trimesh.creation.box((0.3, 0.8, 0.2)).apply_translation((0.35, 0.55, 0)),
    ]
)


def _similarity(seed: int, scale: float, shift, reflect: bool = False) -> np.ndarray:
    matrix = np.eye(4)
    rotation = Rotation.random(random_state=seed).as_matrix()
    if reflect:
        rotation = rotation @ np.diag([1.0, 1.0, -1.0])
    matrix[:3, :3] = scale * rotation
    matrix[:3, 3] = shift
    return matrix


def _sorted_rows(points: np.ndarray) -> np.ndarray:
    return points[np.lexsort(np.round(points, 9).T)]


def test_pieces_of_an_unmerged_stl_soup():
    # two boxes, every vertex repeated per face as an STL file stores them
    mesh = trimesh.util.concatenate([trimesh.creation.box(), trimesh.creation.box().apply_translation((3, 0, 0))])
    soup = mesh.vertices[mesh.faces].reshape(-1, 3)
    faces = np.arange(len(soup)).reshape(-1, 3)
    labels = piece_labels(soup, faces)
    np.testing.assert_array_equal(labels, np.repeat([0, 1], 12))


@pytest.mark.parametrize("k_wanted", [1, 2, 5])
def test_one_triangle_subdivided_exactly(k_wanted):
    triangle = np.array([[[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.3, 1.1, 0.0]]])
    samples = subdivision_samples(triangle, n_points=k_wanted**2)
    assert len(samples) == k_wanted**2
    # the centroids of the k^2 equal sub-triangles average to the triangle's centroid
    np.testing.assert_allclose(samples.mean(axis=0), triangle[0].mean(axis=0), atol=1e-12)
    # all strictly inside: positive barycentric coordinates
    a, b, c = triangle[0]
    uv = np.linalg.lstsq(np.column_stack([b - a, c - a])[:2], (samples - a)[:, :2].T, rcond=None)[0]
    assert (uv > 0).all() and (uv.sum(axis=0) < 1).all()


def test_samples_ignore_face_and_vertex_order():
    triangles = ELL.triangles
    rng = np.random.default_rng(0)
    shuffled = triangles[rng.permutation(len(triangles))]
    shuffled = np.stack([np.roll(t, rng.integers(3), axis=0) for t in shuffled])
    first, second = subdivision_samples(triangles), subdivision_samples(shuffled)
    assert len(first) <= 512
    np.testing.assert_allclose(_sorted_rows(first), _sorted_rows(second), atol=1e-12)


@pytest.mark.parametrize("reflect", [False, True])
def test_samples_move_with_the_piece(reflect):
    matrix = _similarity(3, 0.37, (5.0, -2.0, 1.0), reflect)
    moved = trimesh.transformations.transform_points(ELL.triangles.reshape(-1, 3), matrix)
    expected = trimesh.transformations.transform_points(subdivision_samples(ELL.triangles), matrix)
    got = subdivision_samples(moved.reshape(-1, 3, 3))
    np.testing.assert_allclose(_sorted_rows(got), _sorted_rows(expected), atol=1e-9)


def test_copies_compare_at_zero_where_sparse_random_samples_do_not():
    # a small copy: 150 random points of each (a bead of a 16k-point cloud) lie far
    # apart in d_ICP from the sampling alone; their subdivision samples coincide
    matrix = _similarity(5, 0.5, (4.0, 0.0, 0.0), reflect=True)
    copy = ELL.copy().apply_transform(matrix)
    sparse = [trimesh.sample.sample_surface(m, 150, seed=s)[0] for m, s in ((ELL, 1), (copy, 2))]
    assert icp_distance(*sparse, seed=0) > DELTA_SIM
    assert icp_distance(subdivision_samples(ELL.triangles), subdivision_samples(copy.triangles),
                        seed=0) < 1e-6  # fmt: skip


def test_a_region_is_whole_pieces_or_not():
    mesh = trimesh.util.concatenate([ELL, ELL.copy().apply_translation((3, 0, 0))])
    points, face = trimesh.sample.sample_surface(mesh, 2000, seed=0)
    sampler = PieceSampler(mesh.vertices, mesh.faces, face)
    # each L is two overlapping boxes: two pieces
    first = np.flatnonzero(sampler.point_piece < 2)
    assert sampler.n_pieces == 4
    assert sampler.pieces_of(first) == (0, 1)
    assert sampler.pieces_of(np.arange(len(points))) == (0, 1, 2, 3)
    assert sampler.pieces_of(first[:-1]) is None and sampler.samples(first[:-1]) is None
    np.testing.assert_allclose(_sorted_rows(sampler.samples(first)),
                               _sorted_rows(subdivision_samples(ELL.triangles)), atol=1e-12)  # fmt: skip
    assert sampler.samples(first) is sampler.samples(first)  # cached


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="triangles"):
        subdivision_samples(np.zeros((0, 3, 3)))
    with pytest.raises(ValueError, match="index the faces"):
        PieceSampler(ELL.vertices, ELL.faces, np.array([0, len(ELL.faces)]))


def test_a_zero_area_triangle_gives_its_centroid_once(recwarn):
    triangles = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0], [1, 0, 0], [2, 0, 0]]], float)
    samples = subdivision_samples(triangles, n_points=50)
    assert len(samples) == 7**2 + 1  # the largest k with k^2 + 1 <= 50, and the sliver once
    np.testing.assert_allclose(samples[np.isclose(samples[:, 1], 0.0)].mean(axis=0), [1.0, 0.0, 0.0])
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
