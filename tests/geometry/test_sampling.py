"""FPS against the textbook loop, normalisation, and area-uniform sampling."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from partsym.geometry.cloud import sample_shape
from partsym.geometry.sampling import (
    farthest_point_sampling,
    farthest_point_sampling_reference,
    normalize,
)
from partsym.io import shape_from_arrays
from partsym.io.artefacts import load_cloud, save_cloud


@pytest.mark.parametrize("n", [70, 1000, 20000])
def test_fps_is_exact_textbook_fps(rng, n):
    points = rng.normal(size=(n, 3)).astype(np.float32)
    k = min(300, n)
    fast = farthest_point_sampling(points, k)
    assert fast.dtype == np.int64 and len(np.unique(fast)) == k
    assert np.array_equal(fast, farthest_point_sampling_reference(points, k, start=int(fast[0])))
    explicit = farthest_point_sampling(points, k, start=5)
    assert explicit[0] == 5
    assert np.array_equal(explicit, farthest_point_sampling_reference(points, k, start=5))


def test_fps_deterministic_and_covers(rng):
    points = rng.random((5000, 3))
    a = farthest_point_sampling(points, 256)
    assert np.array_equal(a, farthest_point_sampling(points.copy(), 256))
    # FPS covering radius is within 2x of the optimal k-centre radius, so it must beat
    # a random subset of the same size on a uniform cube.
    from scipy.spatial import cKDTree

    fps_radius = cKDTree(points[a]).query(points)[0].max()
    random_radius = cKDTree(points[rng.choice(5000, 256, replace=False)]).query(points)[0].max()
    assert fps_radius < random_radius


def test_fps_rejects_bad_counts(rng):
    with pytest.raises(ValueError):
        farthest_point_sampling(rng.random((10, 3)), 11)
    with pytest.raises(ValueError):
        farthest_point_sampling(rng.random((10, 2)), 3)


def test_normalize_unit_ball(rng):
    points = rng.normal(size=(500, 3)) * 7.0 + 3.0
    normalized, centre, scale = normalize(points)
    assert np.allclose(normalized.mean(axis=0), 0.0, atol=1e-12)
    assert np.isclose(np.linalg.norm(normalized, axis=1).max(), 1.0)
    assert np.allclose(normalized * scale + centre, points)


def test_sampling_is_area_uniform_and_on_surface():
    # Two unit squares side by side, one subdivided finely: area, not face count, decides.
    coarse = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    fine = coarse.copy()
    fine.apply_translation((2.0, 0, 0))
    for _ in range(5):
        fine = fine.subdivide()
    mesh = trimesh.util.concatenate([coarse, fine])
    face_part = np.r_[np.zeros(len(coarse.faces)), np.ones(len(fine.faces))].astype(np.int32)
    shape = shape_from_arrays(mesh.vertices, mesh.faces, face_part=face_part, part_names=["a", "b"], part_ids=[1, 2])
    cloud = sample_shape(shape, 20000, 16, seed=3)
    original = cloud.to_input_units()
    assert np.allclose(original[:, 2], 0.0, atol=1e-6)
    share = (cloud.part == 0).mean()
    assert abs(share - 0.5) < 0.02  # binomial sd = 0.0035
    assert np.array_equal(cloud.part == 0, original[:, 0] <= 1.0 + 1e-6)
    assert np.allclose(np.abs(cloud.normals[:, 2]), 1.0, atol=1e-6)


def test_shape_without_face_parts_samples_as_unsegmented():
    """A Shape built directly (no face_part) samples like shape_from_arrays's -1 labels."""
    from partsym.io.mesh import Shape

    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    direct = sample_shape(Shape(vertices, faces, source="tetra"), 512, 8, seed=1)
    reference = sample_shape(shape_from_arrays(vertices, faces, source="tetra"), 512, 8, seed=1)
    assert np.array_equal(direct.part, np.full(512, -1, dtype=np.int32))
    assert np.array_equal(direct.points, reference.points)


def test_sampling_deterministic_and_seeded(box_obj):
    from partsym.io import load_shape

    shape = load_shape(box_obj)
    a = sample_shape(shape, 4096, 64, seed=1)
    b = sample_shape(shape, 4096, 64, seed=1)
    c = sample_shape(shape, 4096, 64, seed=2)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.centres, b.centres)
    assert not np.array_equal(a.points, c.points)
    assert a.points.dtype == np.float32 and a.part.dtype == np.int32
    assert (a.part == -1).all()
    assert np.isclose(np.linalg.norm(a.points, axis=1).max(), 1.0, atol=1e-6)


def test_cloud_roundtrip_and_corruption(box_obj, tmp_path):
    from partsym.errors import InputError
    from partsym.io import load_shape

    cloud = sample_shape(load_shape(box_obj), 2048, 32, seed=0)
    path = tmp_path / "cloud.npz"
    save_cloud(cloud, path)
    again = load_cloud(path)
    assert np.array_equal(again.points, cloud.points) and again.meta["seed"] == 0
    assert again.scale == cloud.scale
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(InputError, match="truncated or corrupt"):
        load_cloud(truncated)
    # Same container, altered content: the digest catches it.
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["points"] = arrays["points"] + 1e-3
    tampered = tmp_path / "tampered.npz"
    np.savez(tampered, **arrays)
    with pytest.raises(InputError, match="digest"):
        load_cloud(tampered)


def test_point_file_subsampling(tmp_path, rng):
    from partsym.errors import InputError
    from partsym.io import load_shape

    points = rng.normal(size=(3000, 3))
    np.save(tmp_path / "points.npy", points)
    cloud = sample_shape(load_shape(tmp_path / "points.npy"), 1000, 10, seed=0)
    original = cloud.to_input_units()
    # Every sampled point is one of the file's points.
    from scipy.spatial import cKDTree

    assert cKDTree(points).query(original)[0].max() < 1e-5
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-5)
    with pytest.raises(InputError, match="fewer than the 5000 requested"):
        sample_shape(load_shape(tmp_path / "points.npy"), 5000, 10)
