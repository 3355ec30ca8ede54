"""The one artefact API (partsym.io.artefacts on partsym.io.store): every artefact kind
round-trips, corruption is caught by the digest, every format has a failure record that
its reader turns into ShapeFailed, and writes are atomic."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import zarr

from partsym.annotate.parts import PartSet
from partsym.errors import InputError
from partsym.geometry.cloud import CLOUD_FORMAT, Cloud
from partsym.geometry.patches import PatchSet
from partsym.io import artefacts
from partsym.io.store import (
    FAILED_KEY,
    FAILURE_SUFFIXES,
    ShapeFailed,
    atomic_path,
    raise_if_failed,
    read_failure,
    write_failure,
    write_npz,
)
from partsym.train.views import ViewSet

N, C, N_FPS = 200, 12, 16
MESSAGE = "chair/new-2.obj: mesh has zero surface area (é)"


# ------------------------------------------------------------------------ builders
@pytest.fixture
def cloud() -> Cloud:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(N, 3)).astype(np.float32)
    return Cloud(
        points=points,
        normals=points / np.linalg.norm(points, axis=1, keepdims=True),
        face=rng.integers(0, 50, N),
        part=rng.integers(-1, 3, N).astype(np.int32),
        centres=rng.choice(N, C, replace=False),
        centre=np.array([0.1, -0.2, 0.3]),
        scale=1.5,
        meta={"format": CLOUD_FORMAT, "seed": 7, "part_names": ["a", "b", "c"]},
    )


@pytest.fixture
def patches() -> PatchSet:
    rng = np.random.default_rng(1)
    sizes = (32, 64)
    return PatchSet(
        centres=rng.choice(N, C, replace=False).astype(np.int64),
        sizes=sizes,
        index={s: rng.integers(0, N, (C, N_FPS)) for s in sizes},
        radius={s: rng.random(C).astype(np.float32) for s in sizes},
        count={s: np.full(C, s, dtype=np.int32) for s in sizes},
        method="euclidean",
        n_points=N,
        params={"sizes": list(sizes), "n_fps": N_FPS},
    )


@pytest.fixture
def views() -> ViewSet:
    rng = np.random.default_rng(2)
    v = 5
    return ViewSet(
        views=rng.normal(size=(v, 2, N_FPS, 3)).astype(np.float32),
        size=np.full(v, 32, dtype=np.int32),
        centre=rng.integers(0, N, v),
        view_centre=rng.integers(0, N, (v, 2)),
        scale=np.ones((v, 2, 3), dtype=np.float32),
        reflect_axis=np.full((v, 2), -1, dtype=np.int8),
        count=np.full((v, 2), 32, dtype=np.int32),
        params={"seed": 3},
    )


@pytest.fixture
def parts() -> PartSet:
    rng = np.random.default_rng(3)
    matrix = rng.random((3, 3))
    return PartSet(
        part_ids=np.array([4, 8, 9]),
        part_names=["leg", "leg", "seat"],
        clouds=rng.normal(size=(3, 20, 3)).astype(np.float32),
        matrix=(matrix + matrix.T) / 2,
        constructed=[[0, 1]],
        skipped=None,
        params={"points_per_part": 20},
    )


def icp_arrays() -> tuple[np.ndarray, np.ndarray]:
    matrix = np.random.default_rng(4).random((6, 6))
    np.fill_diagonal(matrix, 0.0)
    return (matrix + matrix.T) / 2, np.arange(6, dtype=np.int64) * 3


def cluster_table() -> pd.DataFrame:
    rows = 2 * C
    return pd.DataFrame({"row": np.arange(rows, dtype=np.int64), "size": np.repeat([32, 64], C),
                         "centre": np.tile(np.arange(C, dtype=np.int64), 2),
                         "label": np.arange(rows, dtype=np.int64) % 3 - 1})


# --------------------------------------------------------------------- round trips
def test_cloud_round_trip(cloud, tmp_path):
    path = tmp_path / "cloud.npz"
    artefacts.save_cloud(cloud, path)
    back = artefacts.load_cloud(path)
    for name in ("points", "normals", "face", "part", "centres", "centre"):
        assert np.array_equal(getattr(back, name), getattr(cloud, name)), name
    assert back.points.dtype == np.float32 and back.face.dtype == np.int64 and back.part.dtype == np.int32
    assert back.scale == cloud.scale and back.meta["seed"] == 7 and "digest" in back.meta
    assert read_failure(path) is None


def test_part_set_round_trip(parts, tmp_path):
    path = tmp_path / "parts.npz"
    artefacts.save_part_set(parts, path)
    back = artefacts.load_part_set(path)
    assert np.array_equal(back.part_ids, parts.part_ids) and np.array_equal(back.clouds, parts.clouds)
    assert np.array_equal(back.matrix, parts.matrix)
    assert (back.part_names, back.constructed, back.skipped, back.params) == (
        parts.part_names, parts.constructed, parts.skipped, parts.params)
    skipped = PartSet(parts.part_ids, parts.part_names, parts.clouds, None, None, "too many parts")
    artefacts.save_part_set(skipped, path)
    assert artefacts.load_part_set(path).matrix is None


def test_patch_view_and_icp_stores_round_trip(patches, views, tmp_path):
    back = artefacts.read_patch_store(artefacts.write_patch_store(tmp_path / "p.zarr", patches, attrs={"key": "k"}))
    assert np.array_equal(back.centres, patches.centres) and back.sizes == patches.sizes
    for size in patches.sizes:
        assert np.array_equal(back.index[size], patches.index[size])
        assert np.array_equal(back.radius[size], patches.radius[size])
        assert np.array_equal(back.count[size], patches.count[size])
    assert back.method == patches.method and back.n_points == N and back.params == patches.params

    path = artefacts.write_view_store(tmp_path / "v.zarr", views)
    back_views = artefacts.read_view_store(path)
    for name in ("views", "size", "centre", "view_centre", "scale", "reflect_axis", "count"):
        assert np.array_equal(getattr(back_views, name), getattr(views, name)), name
    assert list(artefacts.read_view_stores([path])) == ["v"]

    matrix, centres = icp_arrays()
    params = {"n_patches": 6, "size": 32, "seed": 0}
    artefacts.write_icp_store(tmp_path / "i.zarr", matrix, centres, params)
    got, got_centres, got_params = artefacts.read_icp_store(tmp_path / "i.zarr")
    assert np.array_equal(got, matrix) and np.array_equal(got_centres, centres) and got_params == params
    assert zarr.open_group(str(tmp_path / "i.zarr"), mode="r")["done"][...].all()


def test_partial_icp_store_resumes_finished_rows(tmp_path):
    path = artefacts.partial_icp_path(tmp_path / "shape.zarr")
    assert path.name == "shape.partial.zarr"
    params = {"n_patches": 4}
    group, matrix, done = artefacts.open_partial_icp_store(path, 4, params)
    assert np.isnan(matrix).all() and not done.any()
    matrix[[0, 1]] = np.arange(8.0).reshape(2, 4)
    artefacts.write_partial_icp_rows(group, matrix, done, np.array([0, 1]))
    assert done.tolist() == [True, True, False, False]
    _, again, done_again = artefacts.open_partial_icp_store(path, 4, params)
    assert done_again.tolist() == [True, True, False, False]
    assert np.array_equal(again[:2], matrix[:2]) and np.isnan(again[2:]).all()
    _, _, restarted = artefacts.open_partial_icp_store(path, 4, {"n_patches": 5})
    assert not restarted.any()


def test_embedding_clusters_and_records_round_trip(tmp_path):
    features = np.random.default_rng(5).normal(size=(2 * C, 8))
    path = artefacts.save_embedding(tmp_path / "e.npy", features)
    back = artefacts.read_embedding(path)
    assert back.dtype == np.float32 and np.array_equal(back, features.astype(np.float32))

    table = cluster_table()
    artefacts.write_clusters(tmp_path / "c.parquet", table, {"hdbscan": {"min_cluster_size": 2}, "n_clusters": 2})
    got, metadata = artefacts.read_clusters(tmp_path / "c.parquet")
    pd.testing.assert_frame_equal(got, table)
    assert metadata["n_clusters"] == 2 and metadata["hdbscan"] == {"min_cluster_size": 2}

    record = {"cloud": "c.npz", "symmetries": [{"id": 0, "regions": [[1, 2], [3, 4]]}]}
    artefacts.write_record(tmp_path / "s.json", record)
    assert artefacts.read_symmetries(tmp_path / "s.json") == record
    gt = {"sid": "chair_0001", "skipped": None, "groups": [[0, 1]]}
    artefacts.write_record(tmp_path / "gt.json", gt)
    assert artefacts.read_ground_truth(tmp_path / "gt.json") == gt
    with pytest.raises(ValueError, match=FAILED_KEY):
        artefacts.write_record(tmp_path / "bad.json", {FAILED_KEY: "no"})


# ---------------------------------------------------------------------- corruption
def _rewrite_npz(path: Path, change) -> None:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez(path, **arrays)


def test_npz_corruption_is_detected(cloud, parts, tmp_path):
    cloud_path, parts_path = tmp_path / "cloud.npz", tmp_path / "parts.npz"
    artefacts.save_cloud(cloud, cloud_path)
    artefacts.save_part_set(parts, parts_path)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(cloud_path.read_bytes()[: cloud_path.stat().st_size // 2])
    with pytest.raises(InputError, match="truncated or corrupt"):
        artefacts.load_cloud(truncated)
    with pytest.raises(InputError, match="no such cloud file"):
        artefacts.load_cloud(tmp_path / "absent.npz")
    _rewrite_npz(cloud_path, lambda a: a.update(points=a["points"] + 1e-3))
    with pytest.raises(InputError, match="cloud.npz: cloud file arrays do not match their digest"):
        artefacts.load_cloud(cloud_path)
    _rewrite_npz(parts_path, lambda a: a.update(matrix=a["matrix"][::-1].copy()))
    with pytest.raises(InputError, match="digest"):
        artefacts.load_part_set(parts_path)
    _rewrite_npz(parts_path, lambda a: a.pop("clouds"))
    with pytest.raises(InputError, match="part store lacks clouds"):
        artefacts.load_part_set(parts_path)
    with pytest.raises(InputError, match="not a part store"):
        artefacts.load_part_set(truncated.with_name("cloud.npz"))


def test_zarr_corruption_is_detected(patches, views, tmp_path):
    stores = {
        "patches": (artefacts.write_patch_store(tmp_path / "p.zarr", patches), artefacts.read_patch_store, "s32/radius"),
        "views": (artefacts.write_view_store(tmp_path / "v.zarr", views), artefacts.read_view_store, "views"),
        "icp": (artefacts.write_icp_store(tmp_path / "i.zarr", *icp_arrays(), {"n_patches": 6}),
                artefacts.read_icp_store, "matrix"),
    }
    for kind, (path, read, name) in stores.items():
        group = zarr.open_group(str(path), mode="r+")
        data = group[name][...]
        data.flat[0] += 0.5
        group[name][...] = data
        with pytest.raises(InputError, match="do not match their digest"):
            read(path)
        with pytest.raises(InputError, match="store not found"):
            read(tmp_path / f"absent-{kind}.zarr")
    with pytest.raises(InputError, match="not a partsym.icp store"):
        artefacts.read_icp_store(tmp_path / "p.zarr")


def test_embedding_cluster_and_record_corruption_is_detected(tmp_path):
    path = artefacts.save_embedding(tmp_path / "e.npy", np.ones((4, 3)))
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(InputError, match="embedding file is corrupt"):
        artefacts.read_embedding(path)
    np.save(path, np.ones(4))
    with pytest.raises(InputError, match=r"\(n, d\)"):
        artefacts.read_embedding(path)

    table_path = tmp_path / "c.parquet"
    artefacts.write_clusters(table_path, cluster_table(), {"n_clusters": 2})
    import pyarrow.parquet as pq

    arrow = pq.read_table(table_path)
    altered = cluster_table().assign(label=lambda t: t["label"][::-1].to_numpy())
    import pyarrow as pa

    pq.write_table(pa.Table.from_pandas(altered, preserve_index=False).replace_schema_metadata(arrow.schema.metadata), table_path)
    with pytest.raises(InputError, match="cluster table columns do not match their digest"):
        artefacts.read_clusters(table_path)
    table_path.write_bytes(b"PAR1 not really")
    with pytest.raises(InputError, match="cluster table is unreadable"):
        artefacts.read_clusters(table_path)

    record = tmp_path / "s.json"
    record.write_text('{"symmetries": [')
    with pytest.raises(InputError, match="symmetries file is unreadable"):
        artefacts.read_symmetries(record)
    record.write_text("[1, 2]")
    with pytest.raises(InputError, match="not a JSON object"):
        artefacts.read_symmetries(record)


# ------------------------------------------------------------------ failure records
READERS = {
    "cloud.npz": artefacts.load_cloud,
    "parts.npz": artefacts.load_part_set,
    "patches.zarr": artefacts.read_patch_store,
    "views.zarr": artefacts.read_view_store,
    "icp.zarr": artefacts.read_icp_store,
    "embed.npy": artefacts.read_embedding,
    "clusters.parquet": artefacts.read_clusters,
    "symmetries.json": artefacts.read_symmetries,
    "gt.json": artefacts.read_ground_truth,
    "delta.json": artefacts.read_record,
}


@pytest.mark.parametrize("name", sorted(READERS))
def test_failure_record_reads_back_as_shape_failed(name, tmp_path):
    path = write_failure(tmp_path / name, MESSAGE)
    assert path == tmp_path / name and read_failure(path) == MESSAGE
    with pytest.raises(ShapeFailed, match="zero surface area") as failed:
        READERS[name](path)
    assert failed.value.message == MESSAGE and failed.value.path == str(path)
    with pytest.raises(ShapeFailed):
        raise_if_failed(path)
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temporary left


def test_every_format_keeps_the_message_under_the_same_key(tmp_path):
    import pyarrow.parquet as pq

    assert set(FAILURE_SUFFIXES) == {".npz", ".npy", ".zarr", ".parquet", ".json"}
    paths = {suffix: write_failure(tmp_path / f"x{suffix}", MESSAGE) for suffix in FAILURE_SUFFIXES}
    with np.load(paths[".npz"]) as data:
        assert str(data[FAILED_KEY]) == MESSAGE
    assert str(np.load(paths[".npy"])[FAILED_KEY]) == MESSAGE
    assert zarr.open_group(str(paths[".zarr"]), mode="r").attrs[FAILED_KEY] == MESSAGE
    assert json.loads(pq.read_schema(paths[".parquet"]).metadata[b"partsym"])[FAILED_KEY] == MESSAGE
    assert json.loads(paths[".json"].read_text())[FAILED_KEY] == MESSAGE


def test_failure_record_replaces_an_artefact_and_back(cloud, patches, tmp_path):
    path = tmp_path / "cloud.npz"
    artefacts.save_cloud(cloud, path)
    write_failure(path, MESSAGE)
    with pytest.raises(ShapeFailed):
        artefacts.load_cloud(path)
    artefacts.save_cloud(cloud, path)
    assert read_failure(path) is None and np.array_equal(artefacts.load_cloud(path).points, cloud.points)
    store = artefacts.write_patch_store(tmp_path / "p.zarr", patches)
    write_failure(store, MESSAGE)
    assert read_failure(store) == MESSAGE
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npz", "p.zarr"]


def test_read_failure_of_what_is_not_a_failure_record(tmp_path):
    for name in ("absent.npz", "absent.npy", "absent.zarr", "absent.parquet", "absent.json"):
        assert read_failure(tmp_path / name) is None
    (tmp_path / "junk.npy").write_bytes(b"junk")
    (tmp_path / "empty.zarr").mkdir()
    (tmp_path / "list.json").write_text("[]")
    for name in ("junk.npy", "empty.zarr", "list.json"):
        assert read_failure(tmp_path / name) is None
    with pytest.raises(ValueError, match="no failure-record encoding"):
        write_failure(tmp_path / "x.csv", MESSAGE)


def test_failed_shapes_are_skipped_by_the_batch_readers(views, tmp_path, caplog):
    good = artefacts.write_view_store(tmp_path / "good.zarr", views)
    bad = write_failure(tmp_path / "bad.zarr", MESSAGE)
    with caplog.at_level(logging.WARNING, logger="partsym"):
        assert list(artefacts.read_view_stores([bad, good])) == ["good"]
        assert artefacts.load_icp_shapes([(tmp_path / "c.npz", tmp_path / "p.zarr", bad)]) == []
    assert caplog.text.count(f"upstream stage failed: {MESSAGE}") == 2


def test_run_job_records_failures_in_the_artefacts_format(tmp_path):
    from partsym.workflow.runner import run_job

    def broken():
        raise InputError("shape.obj", "no triangles or points")

    for name, read in (("c.parquet", artefacts.read_clusters), ("e.npy", artefacts.read_embedding),
                       ("gt.json", artefacts.read_ground_truth), ("p.zarr", artefacts.read_patch_store)):
        assert run_job(tmp_path / name, "shape.obj", broken) is False
        with pytest.raises(ShapeFailed, match="shape.obj: no triangles or points"):
            read(tmp_path / name)


def test_status_tables_report_failed_shapes_with_their_message(cloud, tmp_path):
    from partsym.workflow.status import annotate_status_table, sample_status_table

    index = pd.DataFrame({"sid": ["a", "b"], "category": "Chair", "split": "test"})
    artefacts.save_cloud(cloud, tmp_path / "a.npz")
    write_failure(tmp_path / "b.npz", MESSAGE)
    clouds = sample_status_table({"a": tmp_path / "a.npz", "b": tmp_path / "b.npz"}, index).set_index("sid")
    assert clouds.loc["a", "status"] == "ok" and clouds.loc["b", "status"] == "failed"
    assert clouds.loc["b", "message"] == MESSAGE
    artefacts.write_record(tmp_path / "a.json", {"skipped": None, "part_ids": [1, 2], "delta_sym": 0.01,
                                                 "groups": [[0, 1]], "constructed": None})
    write_failure(tmp_path / "b.json", MESSAGE)
    gt = annotate_status_table({"a": tmp_path / "a.json", "b": tmp_path / "b.json"}, index).set_index("sid")
    assert gt.loc["a", "status"] == "ok" and gt.loc["a", "gt_groups"] == 1
    assert gt.loc["b", "status"] == "failed" and gt.loc["b", "message"] == MESSAGE


# ------------------------------------------------------------------- atomic writes
def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "out.json"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("new")
        raise RuntimeError("killed")
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"] and target.read_text() == "old"
    store = tmp_path / "s.zarr"
    with pytest.raises(RuntimeError), atomic_path(store, directory=True) as tmp:
        (tmp / "zarr.json").write_text("{}")
        raise RuntimeError("killed")
    assert not store.exists() and [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_writer_that_raises_mid_write_leaves_the_old_artefact(cloud, patches, tmp_path, monkeypatch):
    path = tmp_path / "cloud.npz"
    artefacts.save_cloud(cloud, path)
    before = path.read_bytes()

    def half_savez(handle, **arrays):
        handle.write(b"PK\x03\x04 half an archive")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", half_savez)
    with pytest.raises(OSError, match="disk full"):
        artefacts.save_cloud(cloud, path)
    with pytest.raises(OSError, match="disk full"):
        write_npz(tmp_path / "new.npz", {"a": np.ones(3)})
    monkeypatch.undo()
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["cloud.npz"]

    def broken(root, arrays):
        raise OSError("disk full")

    monkeypatch.setattr(artefacts, "_write_arrays", broken)
    with pytest.raises(OSError, match="disk full"):
        artefacts.write_icp_store(tmp_path / "i.zarr", *icp_arrays(), {"n_patches": 6})
    assert [p.name for p in tmp_path.iterdir()] == ["cloud.npz"]
