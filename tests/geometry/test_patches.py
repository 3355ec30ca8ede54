"""Multi-size patches, SymCL training views and their stores (partsym.patches)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import partsym.io.artefacts as patches_module
from partsym.errors import InputError
from partsym.geometry.geodesic import GeodesicSolver
from partsym.geometry.patches import (
    PatchSet,
    compute_patches,
    euclidean_nearest,
    patch_fps,
)
from partsym.geometry.sampling import farthest_point_sampling, normalize
from partsym.io.artefacts import (
    read_patch_store,
    read_view_store,
    write_patch_store,
    write_view_store,
)
from partsym.io.store import ShapeFailed, write_store_failure
from partsym.train.views import training_views

SIZES = (128, 256, 512)
N_FPS = 64


@pytest.fixture(scope="module")
def sphere(sphere_cloud):
    points = sphere_cloud(4096, dtype=np.float32)
    centres = farthest_point_sampling(points, 48)
    solver = GeodesicSolver(points).prepare()
    patches = compute_patches(points, centres, SIZES, n_fps=N_FPS, solver=solver)
    return points, centres, solver, patches


def test_patch_shapes_ranges_and_membership(sphere):
    points, centres, solver, patches = sphere
    assert patches.sizes == SIZES and patches.method == "geodesic"
    assert np.array_equal(patches.centres, centres)
    nearest = solver.nearest(centres, max(SIZES))
    for size in SIZES:
        index = patches.index[size]
        assert index.shape == (48, N_FPS) and index.dtype == np.int64
        assert index.min() >= 0 and index.max() < len(points)
        assert patches.radius[size].shape == (48,) and patches.radius[size].dtype == np.float32
        assert np.all(patches.count[size] == size)
        for row in range(48):
            members = nearest.index[row, :size]
            assert len(np.unique(index[row])) == N_FPS
            assert set(index[row]) <= set(members)
            # radius: distance of the size-th nearest point
            assert patches.radius[size][row] == np.float32(nearest.distance[row, size - 1])
            # exactly the FPS of the size nearest points
            assert np.array_equal(index[row], patch_fps(points, members, N_FPS))
    assert np.all(patches.radius[128] < patches.radius[256])
    assert np.all(patches.radius[256] < patches.radius[512])


def test_patch_fps_is_the_project_fps(sphere_cloud):
    points = sphere_cloud(1000, seed=3, dtype=np.float32)
    members = np.arange(100, 700)
    expected = members[farthest_point_sampling(points[members], 64)]
    assert np.array_equal(patch_fps(points, members, 64), expected)
    # exactly n_fps points: the patch as given
    assert np.array_equal(patch_fps(points, members[:64], 64), members[:64])
    # fewer points than asked: FPS order of all of them, repeated cyclically
    small = patch_fps(points, members[:10], 25)
    assert len(set(small)) == 10 and np.array_equal(small[:10], small[10:20])


def test_geodesic_patches_on_sphere_are_caps(sphere):
    points, centres, _, patches = sphere
    cosine = np.clip(points[centres].astype(np.float64) @ points.T.astype(np.float64), -1, 1)
    exact = np.arccos(cosine)
    for size in SIZES:
        true_radius = np.sort(exact, axis=1)[:, size - 1]
        reached = np.take_along_axis(exact, patches.index[size], axis=1).max(axis=1)
        # 4096 points: heat error ~0.03 rad against radii of 0.35-0.72 rad
        assert np.all(reached < true_radius + 0.04)
        assert np.all(np.abs(patches.radius[size] - true_radius) < 0.04)


def test_patches_never_contain_two_components(sphere_cloud):
    left = sphere_cloud(2500, seed=1, centre=(-2, 0, 0), dtype=np.float32)
    right = sphere_cloud(400, seed=2, centre=(2, 0, 0), radius=0.5, dtype=np.float32)
    points = np.concatenate([left, right])
    centres = np.array([0, 10, 2500, 2510])
    patches = compute_patches(points, centres, (256, 512), n_fps=N_FPS)
    for size in (256, 512):
        for row, centre in enumerate(centres):
            on_left = patches.index[size][row] < 2500
            assert on_left.all() == (centre < 2500) and on_left.any() == (centre < 2500)
    # the right sphere (400 points) is smaller than the 512 patch: the whole component
    assert np.array_equal(patches.count[512], [512, 512, 400, 400])
    assert np.array_equal(patches.count[256], [256, 256, 256, 256])
    euclid = compute_patches(points, centres, (256, 512), n_fps=N_FPS, method="euclidean")
    # a Euclidean ball of 512 points around the small sphere must reach the other one
    assert (euclid.index[512][2] < 2500).any()


def test_component_smaller_than_fps_size_is_repeated_cyclically(sphere_cloud):
    main = sphere_cloud(1500, seed=4, dtype=np.float32)
    speck = sphere_cloud(40, seed=5, centre=(3, 0, 0), radius=0.1, dtype=np.float32)
    points = np.concatenate([main, speck])
    patches = compute_patches(points, [0, 1500], (256,), n_fps=N_FPS)
    assert np.array_equal(patches.count[256], [256, 40])
    row = patches.index[256][1]
    assert set(row) == set(range(1500, 1540))  # all of the speck, nothing else
    assert np.array_equal(row[40:], row[: N_FPS - 40])  # FPS order, repeated
    assert patches.radius[256][1] > 0


def test_duplicate_points_in_a_cloud(sphere_cloud):
    base = sphere_cloud(2000, seed=6, dtype=np.float32)
    points = np.concatenate([base, base[:300]])
    patches = compute_patches(points, [0, 2000 + 5], (128, 256), n_fps=N_FPS)
    for size in (128, 256):
        assert np.all(patches.count[size] == size)
        # FPS never spends two samples on one location
        for row in patches.index[size]:
            assert len(np.unique(points[row], axis=0)) == N_FPS


def test_folded_sheet_geodesic_stays_euclidean_crosses(folded_sheet):
    gap = 0.06
    points = folded_sheet(8192, gap, dtype=np.float32)
    centre = int(np.argmin(np.linalg.norm(points - [0.3, 0.5, 0.0], axis=1)))
    geodesic = compute_patches(points, [centre], (512,), n_fps=N_FPS)
    euclid = compute_patches(points, [centre], (512,), n_fps=N_FPS, method="euclidean")
    # patch radius ~0.2 > gap: the ball reaches the other plate, the geodesic patch does not
    assert np.all(points[geodesic.index[512][0], 2] < gap / 2)
    assert np.any(points[euclid.index[512][0], 2] > gap / 2)
    nearest = euclidean_nearest(points, np.array([centre]), 512)
    assert (points[nearest.index[0], 2] > gap / 2).sum() > 100


def test_deterministic_and_independent_of_jobs(sphere):
    points, centres, _, patches = sphere
    again = compute_patches(points, centres, SIZES, n_fps=N_FPS, n_jobs=2)
    for size in SIZES:
        assert np.array_equal(again.index[size], patches.index[size])
        assert np.array_equal(again.radius[size], patches.radius[size])


def test_bad_input(sphere_cloud):
    points = sphere_cloud(300, dtype=np.float32)
    with pytest.raises(InputError, match="fewer than the largest patch size"):
        compute_patches(points, [0], (512,))
    line = np.c_[np.linspace(0, 1, 600), np.zeros(600), np.zeros(600)]
    with pytest.raises(InputError, match="collinear"):
        compute_patches(line, [0], (512,))
    with pytest.raises(ValueError, match="out of range"):
        compute_patches(points, [300], (128,))
    with pytest.raises(ValueError, match="method"):
        compute_patches(points, [0], (128,), method="ball")


# ------------------------------------------------------------------- views
@pytest.fixture(scope="module")
def views(sphere):
    points, centres, solver, _ = sphere
    return training_views(points, centres, SIZES, (6, 4, 2), seed=11, n_fps=N_FPS, solver=solver)


def test_view_shapes(views):
    assert views.views.shape == (12, 2, N_FPS, 3) and views.views.dtype == np.float32
    assert np.array_equal(views.size, [128] * 6 + [256] * 4 + [512] * 2)
    assert views.view_centre.shape == (12, 2) and views.scale.shape == (12, 2, 3)
    assert np.all(views.count == views.size[:, None])


def test_views_are_normalised_into_unit_ball(views):
    norms = np.linalg.norm(views.views, axis=-1)
    assert np.allclose(norms.max(axis=-1), 1.0, atol=1e-6)
    assert np.abs(views.views.mean(axis=2)).max() < 1e-5


def test_view_offset_within_the_nearest_tenth(sphere, views):
    points, _, solver, _ = sphere
    for v in range(12):
        size = int(views.size[v])
        allowed = solver.nearest(np.array([views.centre[v]]), int(np.ceil(0.1 * size))).index[0]
        assert set(views.view_centre[v]) <= set(allowed)
    assert np.any(views.view_centre != views.centre[:, None])


def test_view_augmentations_reproduce_from_their_record(sphere):
    # Euclidean views: their members are an exact function of the view centre, so the
    # whole augmentation chain can be replayed from the recorded parameters
    points, centres, _, _ = sphere
    views = training_views(
        points, centres, SIZES, (6, 4, 2), seed=5, n_fps=N_FPS, method="euclidean"
    )
    assert views.scale.min() >= 0.8 and views.scale.max() <= 1.2
    assert len(np.unique(views.scale)) == views.scale.size  # per axis, per view
    flipped = views.reflect_axis >= 0
    assert flipped.any() and (~flipped).any()
    for v, copy in np.ndindex(12, 2):
        size = int(views.size[v])
        members = euclidean_nearest(points, np.array([views.view_centre[v, copy]]), size).index[0]
        transform = np.diag(views.scale[v, copy].astype(np.float64))
        if views.reflect_axis[v, copy] >= 0:
            transform[views.reflect_axis[v, copy]] *= -1.0
        # a reflected view is an orientation-reversing map
        assert (np.linalg.det(transform) < 0) == (views.reflect_axis[v, copy] >= 0)
        moved = points[members].astype(np.float64) @ transform
        expected = normalize(moved[farthest_point_sampling(moved.astype(np.float32), N_FPS)])[0]
        assert np.allclose(views.views[v, copy], expected, atol=1e-5)


def _median_gap(points, reference):
    gaps = np.linalg.norm(points[:, None] - reference[None], axis=-1)
    return np.median(gaps.min(axis=1))


def test_geodesic_view_points_come_from_the_view_centre(sphere, views):
    # the geodesic member set depends slightly on which sources shared a local heat
    # region, so compare the replayed view as a point set
    points, _, solver, _ = sphere
    for v in (0, 7, 11):
        size = int(views.size[v])
        members = solver.nearest(np.array([views.view_centre[v, 0]]), size).index[0]
        transform = np.diag(views.scale[v, 0].astype(np.float64))
        if views.reflect_axis[v, 0] >= 0:
            transform[views.reflect_axis[v, 0]] *= -1.0
        moved = points[members].astype(np.float64) @ transform
        expected = normalize(moved[farthest_point_sampling(moved.astype(np.float32), N_FPS)])[0]
        plain = normalize(points[members].astype(np.float64))[0]

        view = views.views[v, 0]
        # two FPS samples of (almost) the same patch lie within the FPS spacing of each
        # other (~0.1 here); without the recorded transform they would not
        assert _median_gap(view, expected) < 0.06
        assert _median_gap(view, expected) < 0.7 * _median_gap(view, plain)


def test_each_augmentation_switches_off_alone(sphere, views):
    points, centres, solver, _ = sphere
    common = {"seed": 11, "n_fps": N_FPS, "solver": solver}
    no_offset = training_views(points, centres, SIZES, (6, 4, 2), offset=False, **common)
    assert np.array_equal(no_offset.view_centre, np.repeat(no_offset.centre[:, None], 2, axis=1))
    assert np.array_equal(no_offset.scale, views.scale)
    assert np.array_equal(no_offset.reflect_axis, views.reflect_axis)
    no_scale = training_views(points, centres, SIZES, (6, 4, 2), anisotropic=False, **common)
    assert np.all(no_scale.scale == 1.0)
    assert np.array_equal(no_scale.view_centre, views.view_centre)
    no_reflect = training_views(points, centres, SIZES, (6, 4, 2), reflect=False, **common)
    assert np.all(no_reflect.reflect_axis == -1)
    assert np.array_equal(no_reflect.scale, views.scale)
    euclid = training_views(points, centres, SIZES, (6, 4, 2), method="euclidean", **common)
    assert euclid.params["method"] == "euclidean" and euclid.views.shape == views.views.shape


def test_views_deterministic(sphere, views):
    points, centres, solver, _ = sphere
    again = training_views(points, centres, SIZES, (6, 4, 2), seed=11, n_fps=N_FPS, solver=solver)
    assert np.array_equal(again.views, views.views)
    other = training_views(points, centres, SIZES, (6, 4, 2), seed=12, n_fps=N_FPS, solver=solver)
    assert not np.array_equal(other.views, views.views)


def test_views_bad_arguments(sphere):
    points, centres, solver, _ = sphere
    with pytest.raises(ValueError, match="same length"):
        training_views(points, centres, SIZES, (1, 2), seed=0, solver=solver)
    with pytest.raises(ValueError, match="only 48 centres"):
        training_views(points, centres, SIZES, (100, 1, 1), seed=0, solver=solver)


# ------------------------------------------------------------------ stores
def test_patch_store_roundtrip(sphere, tmp_path):
    points, centres, _, patches = sphere
    path = write_patch_store(tmp_path / "shape.zarr", patches, attrs={"key": "abc123"})
    back = read_patch_store(path)
    assert isinstance(back, PatchSet) and back.sizes == SIZES and back.n_points == len(points)
    assert np.array_equal(back.centres, centres)
    for size in SIZES:
        assert np.array_equal(back.index[size], patches.index[size])
        assert np.array_equal(back.radius[size], patches.radius[size])
        assert np.array_equal(back.count[size], patches.count[size])
    assert back.params["method"] == "geodesic" and back.params["sizes"] == list(SIZES)
    import zarr

    root = zarr.open_group(str(path), mode="r")
    assert root["s128/index"].dtype == np.int32 and root["centres"].dtype == np.int32
    assert dict(root.attrs)["extra"] == {"key": "abc123"}
    # no temporary left beside the target
    assert [p.name for p in tmp_path.iterdir()] == ["shape.zarr"]


def _chunk_files(store: Path, array: str):
    return [p for p in (store / array).rglob("*") if p.is_file() and p.name != "zarr.json"]


def test_patch_store_truncated_or_corrupt_is_reported(sphere, tmp_path):
    _, _, _, patches = sphere
    good = write_patch_store(tmp_path / "good.zarr", patches)

    missing_chunk = tmp_path / "missing_chunk.zarr"
    shutil.copytree(good, missing_chunk)
    for chunk in _chunk_files(missing_chunk, "s256/index"):
        chunk.unlink()
    with pytest.raises(InputError, match="digest"):
        read_patch_store(missing_chunk)

    missing_array = tmp_path / "missing_array.zarr"
    shutil.copytree(good, missing_array)
    shutil.rmtree(missing_array / "s512" / "radius")
    with pytest.raises(InputError, match="s512/radius"):
        read_patch_store(missing_array)

    flipped = tmp_path / "flipped.zarr"
    shutil.copytree(good, flipped)
    chunk = _chunk_files(flipped, "s128/radius")[0]
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2] ^= 0xFF
    chunk.write_bytes(bytes(data))
    with pytest.raises(InputError):
        read_patch_store(flipped)

    wrong_attrs = tmp_path / "wrong_attrs.zarr"
    shutil.copytree(good, wrong_attrs)
    meta_file = wrong_attrs / "zarr.json"
    meta = json.loads(meta_file.read_text())
    meta["attributes"]["n_centres"] = 47
    meta_file.write_text(json.dumps(meta))
    with pytest.raises(InputError, match="shape"):
        read_patch_store(wrong_attrs)

    with pytest.raises(InputError, match="not found"):
        read_patch_store(tmp_path / "absent.zarr")
    (tmp_path / "empty.zarr").mkdir()
    with pytest.raises(InputError, match="not a readable Zarr store|not a partsym"):
        read_patch_store(tmp_path / "empty.zarr")
    view_path = tmp_path / "views.zarr"
    shutil.copytree(good, view_path)
    with pytest.raises(InputError, match="not a partsym.views store"):
        read_view_store(view_path)


def test_failed_write_leaves_target_untouched(sphere, tmp_path, monkeypatch):
    _, _, _, patches = sphere
    target = write_patch_store(tmp_path / "shape.zarr", patches, attrs={"run": 1})

    def broken(root, arrays):
        raise OSError("disk full")

    monkeypatch.setattr(patches_module, "_write_arrays", broken)
    with pytest.raises(OSError, match="disk full"):
        write_patch_store(target, patches, attrs={"run": 2})
    assert read_patch_store(target).index[128].shape == (48, N_FPS)
    assert [p.name for p in tmp_path.iterdir()] == ["shape.zarr"]


def test_view_store_roundtrip(views, tmp_path):
    path = write_view_store(tmp_path / "views.zarr", views, attrs={"key": "v1"})
    back = read_view_store(path)
    for name in ("views", "size", "centre", "view_centre", "scale", "reflect_axis", "count"):
        assert np.array_equal(getattr(back, name), getattr(views, name)), name
    assert back.params == views.params
    for chunk in _chunk_files(path, "views"):
        chunk.unlink()
    with pytest.raises(InputError, match="digest"):
        read_view_store(path)


def test_failure_record_is_reported_as_shape_failed(tmp_path):
    path = write_store_failure(tmp_path / "bad.zarr", "mesh.obj: mesh has zero surface area")
    with pytest.raises(ShapeFailed, match="zero surface area"):
        read_patch_store(path)
    with pytest.raises(ShapeFailed):
        read_view_store(path)
