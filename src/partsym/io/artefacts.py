"""TODO module docstring.
"""

from __future__ import annotations

import json
import logging
import os
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from partsym import __version__
from partsym.annotate.parts import PartSet
from partsym.errors import InputError
from partsym.geometry.cloud import CLOUD_FORMAT, Cloud
from partsym.geometry.patches import METHODS, PatchSet
from partsym.io.store import (
    FAILED_KEY,
    ShapeFailed,
    array_digest,
    atomic_path,
    write_json,
)
from partsym.train.data import IcpShape
from partsym.train.views import ViewSet

log = logging.getLogger("partsym.io.artefacts")




_ARRAYS = ("points", "normals", "face", "part", "centres", "centre")


def _cloud_arrays(cloud: Cloud) -> dict[str, np.ndarray]:
    return {
        "points": np.ascontiguousarray(cloud.points, dtype=np.float32),
        "normals": np.ascontiguousarray(cloud.normals, dtype=np.float32),
        "face": np.ascontiguousarray(cloud.face, dtype=np.int64),
        "part": np.ascontiguousarray(cloud.part, dtype=np.int32),
        "centres": np.ascontiguousarray(cloud.centres, dtype=np.int64),
        "centre": np.ascontiguousarray(cloud.centre, dtype=np.float64),
        "scale": np.asarray(cloud.scale, dtype=np.float64),
    }


def save_cloud(cloud: Cloud, path: str | os.PathLike) -> None:
    """Write a cloud atomically to ``path`` (``.npz``), with a digest of its arrays."""
    arrays = _cloud_arrays(cloud)
    meta = dict(cloud.meta, digest=array_digest(arrays))
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)


def save_cloud_failure(path: str | os.PathLike, message: str) -> None:
    """Record at ``path`` that the shape could not be sampled, and why (one line)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, **{FAILED_KEY: np.array(message)})


def load_cloud(path: str | os.PathLike) -> Cloud:
    """Read a cloud written by :func:`save_cloud`, checking its integrity.

    Raises
    ------
    ShapeFailed
        The file is a failure record of an upstream stage.
    InputError
        The file is missing, truncated, or its arrays do not match their digest.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if FAILED_KEY in data.files:
                raise ShapeFailed(path, str(data[FAILED_KEY]))
            missing = [name for name in (*_ARRAYS, "scale", "meta") if name not in data.files]
            if missing:
                raise InputError(path, f"cloud store lacks {', '.join(missing)}")
            arrays = {name: data[name] for name in (*_ARRAYS, "scale")}
            meta = json.loads(str(data["meta"]))
    except FileNotFoundError:
        raise InputError(path, "no such cloud file") from None
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise InputError(
            path, f"cloud file is truncated or corrupt ({type(error).__name__})"
        ) from None
    if meta.get("format") != CLOUD_FORMAT:
        raise InputError(path, f"unknown cloud format {meta.get('format')!r}")
    if meta.get("digest") != array_digest(arrays):
        raise InputError(path, "cloud arrays do not match their digest (corrupt file)")
    n = len(arrays["points"])
    if (
        arrays["points"].shape != (n, 3)
        or arrays["part"].shape != (n,)
        or arrays["centres"].max(initial=-1) >= n
    ):
        raise InputError(path, "cloud arrays have inconsistent shapes")
    return Cloud(
        points=arrays["points"],
        normals=arrays["normals"],
        face=arrays["face"],
        part=arrays["part"],
        centres=arrays["centres"],
        centre=arrays["centre"],
        scale=float(arrays["scale"]),
        meta=meta,
    )


PATCH_FORMAT = "partsym.patches"


VIEW_FORMAT = "partsym.views"


STORE_VERSION = 1


# --------------------------------------------------------------------- stores
def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _write_arrays(root: zarr.Group, arrays: dict[str, np.ndarray]) -> None:
    for name, array in arrays.items():
        group, _, leaf = name.rpartition("/")
        target = root.require_group(group) if group else root
        target.create_array(leaf, data=array, chunks=array.shape)


def write_patch_store(
    path: str | os.PathLike, patches: PatchSet, *, attrs: dict[str, Any] | None = None
) -> Path:
    """Write a :class:`PatchSet` as a Zarr store, atomically.

    Layout: ``centres (C,) int32``; per size ``s{size}/index (C, n_fps) int32``,
    ``s{size}/radius (C,) float32``, ``s{size}/count (C,) int32``; attributes hold
    the format, the parameters, ``n_points``, the package version, a SHA-256
    digest of the arrays, and ``attrs`` under ``"extra"``.

    Parameters
    ----------
    path : path
        Target folder (``patches/{sid}.zarr``); replaced if present.
    patches : PatchSet
    attrs : dict, optional
        JSON-serialisable provenance to keep (e.g. the cache key).

    Returns
    -------
    Path
    """
    arrays = _patch_arrays(patches)
    meta = {
        "format": PATCH_FORMAT,
        "format_version": STORE_VERSION,
        "partsym_version": __version__,
        "method": patches.method,
        "sizes": [int(s) for s in patches.sizes],
        "n_centres": int(len(patches.centres)),
        "n_points": int(patches.n_points),
        "n_fps": int(patches.n_fps),
        "params": _json_safe(patches.params),
        "digest": array_digest(arrays),
        "extra": _json_safe(attrs or {}),
    }
    with atomic_path(path, directory=True) as tmp:
        root = zarr.open_group(str(tmp), mode="w")
        _write_arrays(root, arrays)
        root.attrs.update(meta)
    return Path(path)


def _patch_arrays(patches: PatchSet) -> dict[str, np.ndarray]:
    arrays = {"centres": np.asarray(patches.centres, dtype=np.int32)}
    for size in patches.sizes:
        arrays[f"s{size}/index"] = np.asarray(patches.index[size], dtype=np.int32)
        arrays[f"s{size}/radius"] = np.asarray(patches.radius[size], dtype=np.float32)
        arrays[f"s{size}/count"] = np.asarray(patches.count[size], dtype=np.int32)
    return arrays


def _open_store(path: str | os.PathLike, expected_format: str) -> tuple[zarr.Group, dict]:
    path = Path(path)
    if not path.is_dir():
        raise InputError(path, "store not found")
    try:
        root = zarr.open_group(str(path), mode="r")
        meta = dict(root.attrs)
    except Exception as error:  # zarr raises several types for a broken store
        raise InputError(
            path, f"not a readable Zarr store ({type(error).__name__}: {error})"
        ) from None
    if FAILED_KEY in meta:
        raise ShapeFailed(path, str(meta[FAILED_KEY]))
    if meta.get("format") != expected_format:
        raise InputError(path, f"not a {expected_format} store (format={meta.get('format')!r})")
    if meta.get("format_version") != STORE_VERSION:
        raise InputError(
            path, f"store format version {meta.get('format_version')!r}, expected {STORE_VERSION}"
        )
    return root, meta


def _read_arrays(path, root, expected: dict[str, tuple[tuple[int, ...], np.dtype]], digest):
    arrays = {}
    for name, (shape, dtype) in expected.items():
        try:
            array = root[name]
            data = array[...]
        except Exception as error:
            raise InputError(
                path, f"array {name} missing or unreadable ({type(error).__name__})"
            ) from None
        if data.shape != shape or data.dtype != dtype:
            raise InputError(
                path, f"array {name} has shape {data.shape} {data.dtype}, expected {shape} {dtype}"
            )
        arrays[name] = data
    if array_digest(arrays) != digest:
        # a missing chunk reads back as the fill value, so only the digest sees it
        raise InputError(
            path, "array contents do not match the stored digest (truncated or altered)"
        )
    return arrays


def _attr(path, meta: dict, key: str, kind):
    value = meta.get(key)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise InputError(path, f"attribute {key!r} missing or malformed")
    return value


def read_patch_store(path: str | os.PathLike) -> PatchSet:
    """Read and validate a store written by :func:`write_patch_store`.

    Raises
    ------
    ShapeFailed
        The store is a failure record (:func:`write_store_failure`).
    InputError
        Missing, not Zarr, wrong format or version, missing or mis-shaped arrays,
        indices out of range, or contents that do not match the digest.
    """
    root, meta = _open_store(path, PATCH_FORMAT)
    sizes = _attr(path, meta, "sizes", list)
    n_centres = _attr(path, meta, "n_centres", int)
    n_points = _attr(path, meta, "n_points", int)
    n_fps = _attr(path, meta, "n_fps", int)
    digest = _attr(path, meta, "digest", str)
    method = meta.get("method")
    if method not in METHODS or not sizes or not all(isinstance(s, int) for s in sizes):
        raise InputError(path, "attributes 'method' or 'sizes' malformed")
    expected = {"centres": ((n_centres,), np.dtype(np.int32))}
    for size in sizes:
        expected[f"s{size}/index"] = ((n_centres, n_fps), np.dtype(np.int32))
        expected[f"s{size}/radius"] = ((n_centres,), np.dtype(np.float32))
        expected[f"s{size}/count"] = ((n_centres,), np.dtype(np.int32))
    arrays = _read_arrays(path, root, expected, digest)
    for name, array in arrays.items():
        if (name == "centres" or name.endswith("/index")) and (
            array.min() < 0 or array.max() >= n_points
        ):
            raise InputError(path, f"array {name} holds indices outside the {n_points}-point cloud")
    return PatchSet(
        centres=arrays["centres"].astype(np.int64),
        sizes=tuple(sizes),
        index={s: arrays[f"s{s}/index"].astype(np.int64) for s in sizes},
        radius={s: arrays[f"s{s}/radius"] for s in sizes},
        count={s: arrays[f"s{s}/count"] for s in sizes},
        method=method,
        n_points=n_points,
        params=meta.get("params", {}),
    )


def _view_arrays(views: ViewSet) -> dict[str, np.ndarray]:
    return {
        "views": np.asarray(views.views, dtype=np.float32),
        "size": np.asarray(views.size, dtype=np.int32),
        "centre": np.asarray(views.centre, dtype=np.int32),
        "view_centre": np.asarray(views.view_centre, dtype=np.int32),
        "scale": np.asarray(views.scale, dtype=np.float32),
        "reflect_axis": np.asarray(views.reflect_axis, dtype=np.int8),
        "count": np.asarray(views.count, dtype=np.int32),
    }


def write_view_store(
    path: str | os.PathLike, views: ViewSet, *, attrs: dict[str, Any] | None = None
) -> Path:
    """Write a :class:`ViewSet` as a Zarr store, atomically.

    Arrays: ``views (V, 2, n_fps, 3) float32``, ``size (V,) int32``, ``centre (V,)
    int32``, ``view_centre (V, 2) int32``, ``scale (V, 2, 3) float32``,
    ``reflect_axis (V, 2) int8``, ``count (V, 2) int32``; attributes as for
    :func:`write_patch_store`, with the augmentation parameters.
    """
    arrays = _view_arrays(views)
    meta = {
        "format": VIEW_FORMAT,
        "format_version": STORE_VERSION,
        "partsym_version": __version__,
        "n_views": int(len(views.size)),
        "n_fps": int(views.views.shape[2]),
        "params": _json_safe(views.params),
        "digest": array_digest(arrays),
        "extra": _json_safe(attrs or {}),
    }
    with atomic_path(path, directory=True) as tmp:
        root = zarr.open_group(str(tmp), mode="w")
        _write_arrays(root, arrays)
        root.attrs.update(meta)
    return Path(path)


def read_view_store(path: str | os.PathLike) -> ViewSet:
    """Read and validate a store written by :func:`write_view_store`.

    Raises
    ------
    ShapeFailed, InputError
        As :func:`read_patch_store`.
    """
    root, meta = _open_store(path, VIEW_FORMAT)
    n_views = _attr(path, meta, "n_views", int)
    n_fps = _attr(path, meta, "n_fps", int)
    digest = _attr(path, meta, "digest", str)
    expected = {
        "views": ((n_views, 2, n_fps, 3), np.dtype(np.float32)),
        "size": ((n_views,), np.dtype(np.int32)),
        "centre": ((n_views,), np.dtype(np.int32)),
        "view_centre": ((n_views, 2), np.dtype(np.int32)),
        "scale": ((n_views, 2, 3), np.dtype(np.float32)),
        "reflect_axis": ((n_views, 2), np.dtype(np.int8)),
        "count": ((n_views, 2), np.dtype(np.int32)),
    }
    arrays = _read_arrays(path, root, expected, digest)
    return ViewSet(
        views=arrays["views"],
        size=arrays["size"],
        centre=arrays["centre"].astype(np.int64),
        view_centre=arrays["view_centre"].astype(np.int64),
        scale=arrays["scale"],
        reflect_axis=arrays["reflect_axis"],
        count=arrays["count"],
        params=meta.get("params", {}),
    )


def load_icp_shape(
    cloud_path: str | os.PathLike, patch_path: str | os.PathLike, icp_path: str | os.PathLike
) -> IcpShape:
    """Rebuild the patches an ICP store was computed on, with its matrix.

    Uses the ``patches`` count and ``size`` recorded in the ICP store's params.

    Raises
    ------
    ShapeFailed
        Any of the three stores is a failure record.
    InputError
        A store is missing or inconsistent (e.g. other centres than the ICP store's).
    """
    from partsym.io.artefacts import icp_patch_clouds, read_icp_store

    matrix, centres, params = read_icp_store(icp_path)
    clouds, patch_centres = icp_patch_clouds(
        cloud_path, patch_path, int(params["n_patches"]), int(params["size"])
    )
    if not np.array_equal(np.asarray(patch_centres), np.asarray(centres)):
        raise InputError(icp_path, f"patch centres differ from those of {patch_path}")
    return IcpShape(Path(icp_path).name.removesuffix(".zarr"), np.stack(clouds), matrix)


def load_icp_shapes(triples: Iterable[tuple]) -> list[IcpShape]:
    """:func:`load_icp_shape` over ``(cloud, patches, icp)`` path triples; failed shapes skipped."""
    shapes = []
    for cloud_path, patch_path, icp_path in triples:
        try:
            shapes.append(load_icp_shape(cloud_path, patch_path, icp_path))
        except ShapeFailed as failed:
            log.warning("skipping %s: upstream stage failed: %s", icp_path, failed.message)
    return shapes


def save_embedding(path: str | os.PathLike, features: np.ndarray) -> Path:
    """Write ``(C * S, d)`` features as ``.npy`` atomically."""
    from partsym.io.store import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.save(handle, np.ascontiguousarray(features, dtype=np.float32))
    return Path(path)


PARTS_FORMAT = "partsym-parts/1"


def save_part_set(parts: PartSet, path: str | os.PathLike) -> None:
    """Write a :class:`PartSet` atomically as ``.npz`` with a digest of its arrays."""
    arrays = {
        "part_ids": np.ascontiguousarray(parts.part_ids, dtype=np.int64),
        "clouds": np.ascontiguousarray(parts.clouds, dtype=np.float32),
    }
    if parts.matrix is not None:
        arrays["matrix"] = np.ascontiguousarray(parts.matrix, dtype=np.float64)
    meta = {
        "format": PARTS_FORMAT,
        "part_names": parts.part_names,
        "constructed": parts.constructed,
        "skipped": parts.skipped,
        "params": parts.params,
        "digest": array_digest(arrays),
    }
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)


def save_part_set_failure(path: str | os.PathLike, message: str) -> None:
    """Record at ``path`` that the shape's parts could not be annotated, and why."""
    from partsym.io.artefacts import save_cloud_failure

    save_cloud_failure(path, message)


def load_part_set(path: str | os.PathLike) -> PartSet:
    """Read a part store written by :func:`save_part_set`, checking its digest.

    Raises
    ------
    ShapeFailed
        The file is a failure record.
    InputError
        Missing, truncated, or altered.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if FAILED_KEY in data.files:
                raise ShapeFailed(path, str(data[FAILED_KEY]))
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in data.files if name != "meta"}
    except FileNotFoundError:
        raise InputError(path, "no such part store") from None
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as error:
        raise InputError(
            path, f"part store is truncated or corrupt ({type(error).__name__})"
        ) from None
    if meta.get("format") != PARTS_FORMAT:
        raise InputError(path, f"not a part store (format {meta.get('format')!r})")
    if meta.get("digest") != array_digest(arrays):
        raise InputError(path, "part store arrays do not match their digest (corrupt file)")
    return PartSet(
        part_ids=arrays["part_ids"],
        part_names=list(meta["part_names"]),
        clouds=arrays["clouds"],
        matrix=arrays.get("matrix"),
        constructed=meta["constructed"],
        skipped=meta["skipped"],
        params=meta["params"],
    )


ICP_FORMAT = "partsym.icp"


def icp_patch_clouds(
    cloud_path, patch_path, n_patches: int, size: int
) -> tuple[list[np.ndarray], np.ndarray]:
    """The first ``n_patches`` patches of one size (the FPS order of the centres makes them an FPS)."""
    from partsym.io.artefacts import load_cloud, read_patch_store

    cloud = load_cloud(cloud_path)
    patches = read_patch_store(patch_path)
    if size not in patches.index:
        raise InputError(patch_path, f"patch store has no size {size} (has {list(patches.sizes)})")
    index = patches.index[size][:n_patches]
    if len(index) < n_patches:
        raise InputError(
            patch_path, f"only {len(index)} patches, {n_patches} needed for the ICP matrix"
        )
    return [cloud.points[rows].astype(np.float64) for rows in index], patches.centres[:n_patches]


def write_icp_store(path: Path, matrix: np.ndarray, centres: np.ndarray, params: dict) -> None:
    import zarr

    from partsym import __version__
    from partsym.io.store import array_digest, atomic_path

    arrays = {
        "matrix": np.ascontiguousarray(matrix, dtype=np.float64),
        "centres": np.ascontiguousarray(centres, dtype=np.int64),
    }
    with atomic_path(path, directory=True) as tmp:
        group = zarr.open_group(str(tmp), mode="w")
        for name, array in arrays.items():
            group.create_array(name, data=array, chunks=array.shape)
        group.create_array("done", data=np.ones(len(matrix), dtype=bool), chunks=(len(matrix),))
        group.attrs.update(
            {
                "format": ICP_FORMAT,
                "params": params,
                "digest": array_digest(arrays),
                "partsym_version": __version__,
            }
        )


def read_icp_store(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, dict]:
    """Read an ICP matrix store: ``matrix (n, n) float64``, patch ``centres (n,)``, ``params``.

    Raises
    ------
    ShapeFailed
        The store is a failure record.
    InputError
        Missing, incomplete, or not matching its digest.
    """
    import zarr

    from partsym.io.store import FAILED_KEY, array_digest

    try:
        group = zarr.open_group(str(path), mode="r")
        attrs = dict(group.attrs)
    except Exception as error:  # zarr raises several types for a broken store
        raise InputError(path, f"not a readable ICP store ({type(error).__name__})") from None
    if FAILED_KEY in attrs:
        raise ShapeFailed(path, str(attrs[FAILED_KEY]))
    if attrs.get("format") != ICP_FORMAT:
        raise InputError(path, "not an ICP matrix store")
    try:
        arrays = {"matrix": group["matrix"][...], "centres": group["centres"][...]}
    except Exception as error:
        raise InputError(path, f"ICP store arrays unreadable ({type(error).__name__})") from None
    if array_digest(arrays) != attrs.get("digest"):
        raise InputError(path, "ICP matrix does not match its digest (truncated or altered)")
    matrix = arrays["matrix"]
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1] or not np.isfinite(matrix).all():
        raise InputError(path, "ICP matrix is not a complete square matrix")
    return matrix, arrays["centres"], attrs["params"]


FAILED_PREFIX = "__failed__: "


# ----------------------------------------------------------------- embed (.npy)
def write_npy_failure(path: str | os.PathLike, message: str) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.save(handle, np.array(FAILED_PREFIX + message))


def read_embedding(path: str | os.PathLike) -> np.ndarray:
    """``(C * S, d)`` features written by :func:`embed_job`.

    Raises
    ------
    ShapeFailed
        A failure record.
    InputError
        Missing or unreadable.
    """
    try:
        array = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(path, "no such embedding file") from None
    except (ValueError, OSError, EOFError) as error:
        raise InputError(path, f"embedding file is corrupt ({type(error).__name__})") from None
    if array.dtype.kind == "U":
        raise ShapeFailed(path, str(array)[len(FAILED_PREFIX) :])
    if array.ndim != 2:
        raise InputError(path, f"embedding must be (n, d), got {array.shape}")
    return array


# ------------------------------------------------------------- cluster (.parquet)
def write_parquet_failure(path: str | os.PathLike, message: str) -> None:
    import pandas as pd

    write_parquet(
        path,
        pd.DataFrame({"row": [], "size": [], "centre": [], "label": []}),
        {FAILED_KEY: message},
    )


def write_parquet(path, table, metadata: dict[str, Any]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrow = pa.Table.from_pandas(table, preserve_index=False)
    arrow = arrow.replace_schema_metadata(
        {**(arrow.schema.metadata or {}), b"partsym": json.dumps(metadata, sort_keys=True).encode()}
    )
    with atomic_path(path) as tmp:
        pq.write_table(arrow, tmp)


def read_clusters(path: str | os.PathLike):
    """The cluster table (``row, size, centre, label``) and its metadata.

    Raises
    ------
    ShapeFailed, InputError
    """
    import pyarrow.parquet as pq

    try:
        arrow = pq.read_table(path)
    except FileNotFoundError:
        raise InputError(path, "no such cluster table") from None
    except Exception as error:  # pyarrow raises several types for a bad file
        raise InputError(path, f"cluster table is unreadable ({type(error).__name__})") from None
    metadata = json.loads((arrow.schema.metadata or {}).get(b"partsym", b"{}"))
    if FAILED_KEY in metadata:
        raise ShapeFailed(path, metadata[FAILED_KEY])
    return arrow.to_pandas(), metadata


# ------------------------------------------------------------- verify/grow (.json)
def write_json_failure(path: str | os.PathLike, message: str) -> None:
    write_json(path, {FAILED_KEY: message})


def read_symmetries(path: str | os.PathLike) -> dict:
    """A ``symmetries/{sid}.json`` or ``grown/{sid}.json`` record.

    Raises
    ------
    ShapeFailed, InputError
    """
    try:
        record = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError(path, "no such symmetries file") from None
    except (OSError, ValueError) as error:
        raise InputError(path, f"symmetries file is unreadable ({type(error).__name__})") from None
    if FAILED_KEY in record:
        raise ShapeFailed(path, record[FAILED_KEY])
    return record


def read_view_stores(paths: Iterable[str | os.PathLike]) -> dict[str, ViewSet]:
    """The readable view stores among ``paths``, named by file stem; failure records skipped.

    Parameters
    ----------
    paths : iterable of path
        SymCL view stores (:func:`write_view_store`).

    Returns
    -------
    dict of str to ViewSet
        In the order of ``paths``; a store that is a failure record is left out
        with a log line.
    """
    found = {}
    for path in paths:
        try:
            found[Path(path).name.removesuffix(".zarr")] = read_view_store(path)
        except ShapeFailed as failed:
            log.warning("skipping %s: upstream stage failed: %s", path, failed.message)
    return found
