"""One function per workflow job: what a Snakemake script calls, usable without Snakemake.

Each job writes its declared output atomically. A shape that cannot be processed
does not raise: its output becomes a failure record (see :mod:`partsym.io.store`)
and the problem goes to the log, so the rest of the dataset goes on.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from partsym.errors import InputError
from partsym.io.store import ShapeFailed, write_store_failure

__all__ = [
    "annotate_status_table",
    "build_dataset",
    "delta_sym_job",
    "gt_job",
    "icp_matrix_job",
    "icp_status_table",
    "log_to_file",
    "patch_job",
    "parts_job",
    "patch_status_table",
    "read_icp_store",
    "sample_job",
    "sample_status_table",
    "view_job",
]

log = logging.getLogger("partsym.pipeline")


def log_to_file(path: str | os.PathLike | None, level: int = logging.INFO) -> None:
    """Send partsym's log records to ``path`` (a job's Snakemake log) as well as stderr."""
    root = logging.getLogger("partsym")
    root.setLevel(level)
    formatter = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handlers: list[logging.Handler] = [logging.StreamHandler()]
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(path, mode="w"))
    for handler in handlers:
        handler.setFormatter(formatter)
        root.addHandler(handler)


def build_dataset(
    dataset: dict, root: str | os.PathLike, index_path: str | os.PathLike
) -> pd.DataFrame:
    """Materialise a dataset and write its index (the ``dataset`` stage).

    Parameters
    ----------
    dataset : dict
        The config's ``dataset`` section.
    root : path
        For ``kind: synthetic`` the folder to generate into; for ``kind:
        partnet`` ignored (``dataset["root"]`` is read in place).
    index_path : path
        Parquet index to write (``sid, category, split, model_id, n_parts, source, error``).
    """
    from partsym.datasets.index import build_index, write_index

    splits = tuple(dataset.get("splits", ("train", "val", "test")))
    if dataset["kind"] == "synthetic":
        from partsym.datasets import synthetic

        log.info(
            "generating %d shapes per category for %s",
            dataset["per_category"],
            dataset["categories"],
        )
        synthetic.write_dataset(
            root,
            categories=tuple(dataset["categories"]),
            per_category=int(dataset["per_category"]),
            seed=int(dataset["seed"]),
            progress=True,
        )
        source_root = root
    else:
        source_root = dataset["root"]
    table = build_index(source_root, categories=list(dataset["categories"]), splits=splits)
    broken = table[table["n_parts"] < 0]
    for row in broken.itertuples():
        log.warning("shape %s: %s", row.sid, row.error)
    write_index(table, index_path, metadata={"dataset": dataset, "root": str(source_root)})
    log.info("indexed %d shapes (%d unreadable) from %s", len(table), len(broken), source_root)
    return table


def sample_job(
    shape_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    points: int,
    centres: int,
    seed: int,
) -> bool:
    """Sample one shape into ``output`` (the ``sample`` stage); ``False`` if it failed.

    A failure is recorded at ``output`` with its one-line message.
    """
    from partsym.cloud import sample_shape, save_cloud, save_cloud_failure
    from partsym.io import load_any

    def work() -> None:
        cloud = sample_shape(load_any(shape_path), points, centres, seed=seed)
        save_cloud(cloud, output)
        log.info("sampled %s: %d points, %d centres", shape_path, len(cloud), len(cloud.centres))

    return _run_job(output, str(shape_path), work, record_failure=save_cloud_failure)


def sample_status_table(clouds: dict[str, str | os.PathLike], index: pd.DataFrame) -> pd.DataFrame:
    """One row per shape: whether its cloud was made, and if not, why.

    Parameters
    ----------
    clouds : dict
        ``sid -> cloud path``.
    index : DataFrame
        The dataset index (for category and split).
    """
    from partsym.cloud import load_cloud

    info = index.set_index("sid")
    rows = []
    for sid, path in clouds.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        try:
            cloud = load_cloud(path)
            row |= {
                "status": "ok",
                "points": len(cloud),
                "centres": len(cloud.centres),
                "parts": len(cloud.meta["part_names"]),
                "message": "",
                "path": str(path),
            }
        except (ShapeFailed, InputError) as error:
            message = error.message if isinstance(error, ShapeFailed) else str(error)
            row |= {
                "status": "failed",
                "points": 0,
                "centres": 0,
                "parts": 0,
                "message": message,
                "path": str(path),
            }
        rows.append(row)
    return pd.DataFrame(
        rows,
        columns=[
            "sid",
            "category",
            "split",
            "status",
            "points",
            "centres",
            "parts",
            "message",
            "path",
        ],
    )


def _run_job(
    output: str | os.PathLike, what: str, work, record_failure=write_store_failure
) -> bool:
    """Run ``work()`` (which writes ``output``); on failure record the problem there instead.

    ``record_failure(output, message)`` writes the failure record in the artefact's
    own format (a Zarr store by default, ``save_cloud_failure`` for clouds).
    """
    try:
        work()
    except ShapeFailed as upstream:
        log.warning("skipping %s: upstream stage failed: %s", what, upstream.message)
        record_failure(output, upstream.message)
        return False
    except InputError as error:
        log.error("skipping %s: %s", what, error)
        record_failure(output, str(error))
        return False
    except Exception as error:  # one shape's internal error must not stop a dataset run
        log.exception("skipping %s after an internal error", what)
        record_failure(output, f"{what}: internal error {type(error).__name__}: {error}")
        return False
    return True


def patch_job(
    cloud_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    method: str,
    sizes: list[int],
    n_fps: int,
    n_jobs: int = 1,
    key: str = "",
) -> bool:
    """Inference patches of one shape (the ``patches`` stage); ``False`` if it failed."""
    import time

    from partsym.cloud import load_cloud
    from partsym.patches import compute_patches, write_patch_store

    def work() -> None:
        cloud = load_cloud(cloud_path)
        started = time.perf_counter()
        patches = compute_patches(
            cloud.points, cloud.centres, sizes, method=method, n_fps=n_fps, n_jobs=n_jobs
        )
        write_patch_store(output, patches, attrs={"cloud": str(cloud_path), "key": key})
        log.info(
            "%s: %d centres x %d sizes (%s) in %.1f s",
            cloud_path,
            len(cloud.centres),
            len(patches.sizes),
            method,
            time.perf_counter() - started,
        )

    return _run_job(output, str(cloud_path), work)


def view_job(
    cloud_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    method: str,
    sizes: list[int],
    counts: list[int],
    n_fps: int,
    seed: int,
    offset: bool,
    anisotropic: bool,
    reflection: bool,
    n_jobs: int = 1,
    key: str = "",
) -> bool:
    """SymCL training view pairs of one shape (the ``views`` stage); ``False`` if it failed."""
    from partsym.cloud import load_cloud
    from partsym.patches import training_views, write_view_store

    def work() -> None:
        cloud = load_cloud(cloud_path)
        # A shape with fewer FPS centres than asked gets as many views as it has centres.
        capped = [min(c, len(cloud.centres)) for c in counts]
        views = training_views(
            cloud.points,
            cloud.centres,
            sizes,
            capped,
            seed=seed,
            offset=offset,
            anisotropic=anisotropic,
            reflect=reflection,
            method=method,
            n_fps=n_fps,
            n_jobs=n_jobs,
        )
        write_view_store(output, views, attrs={"cloud": str(cloud_path), "key": key})
        log.info("%s: %d view pairs", cloud_path, len(views.size))

    return _run_job(output, str(cloud_path), work)


def patch_status_table(
    patches: dict[str, str | os.PathLike], views: dict[str, str | os.PathLike], index: pd.DataFrame
) -> pd.DataFrame:
    """One row per shape: its patch store (and view store for training shapes), or why not.

    Parameters
    ----------
    patches : dict
        ``sid -> patch store``.
    views : dict
        ``sid -> view store`` for the shapes that have training views.
    index : DataFrame
        The dataset index (category, split).
    """
    from partsym.patches import read_patch_store, read_view_store

    info = index.set_index("sid")
    rows = []
    for sid, path in patches.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        status, message, n_patches, n_views = "ok", "", 0, 0
        for reader, store in ((read_patch_store, path), (read_view_store, views.get(sid))):
            if store is None:
                continue
            try:
                result = reader(store)
            except ShapeFailed as failure:
                status, message = "failed", failure.message
                break
            except InputError as error:
                status, message = "failed", str(error)
                break
            if reader is read_patch_store:
                n_patches = len(result.centres) * len(result.sizes)
            else:
                n_views = len(result.size)
        row |= {"status": status, "patches": n_patches, "view_pairs": n_views, "message": message}
        rows.append(row)
    columns = ["sid", "category", "split", "status", "patches", "view_pairs", "message"]
    return pd.DataFrame(rows, columns=columns)


ICP_FORMAT = "partsym.icp"


def icp_patch_clouds(
    cloud_path, patch_path, n_patches: int, size: int
) -> tuple[list[np.ndarray], np.ndarray]:
    """The first ``n_patches`` patches of one size (the FPS order of the centres makes them an FPS)."""
    from partsym.cloud import load_cloud
    from partsym.patches import read_patch_store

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


def _open_partial_icp(path: Path, n: int, params: dict):
    """Open (or restart) the partial ICP store; returns (group, matrix, done)."""
    import zarr

    if path.exists():
        try:
            group = zarr.open_group(str(path), mode="r+")
            if group.attrs.get("params") == params and group["matrix"].shape == (n, n):
                matrix = group["matrix"][...]
                done = group["done"][...].astype(bool)
                # A row marked done must be complete; anything else is recomputed.
                done &= np.isfinite(matrix).all(axis=1)
                return group, matrix, done
            log.warning("partial ICP store %s was made with other parameters; starting over", path)
        except Exception as error:  # a store broken by a kill mid-write is rebuilt
            log.warning("partial ICP store %s unreadable (%s); starting over", path, error)
        shutil.rmtree(path)
    group = zarr.open_group(str(path), mode="w")
    group.create_array("matrix", data=np.full((n, n), np.nan), chunks=(1, n))
    group.create_array("done", data=np.zeros(n, dtype=bool), chunks=(n,))
    group.attrs["params"] = params
    return group, np.full((n, n), np.nan), np.zeros(n, dtype=bool)


def icp_matrix_job(
    cloud_path: str | os.PathLike,
    patch_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    n_patches: int,
    size: int,
    restarts: int,
    max_iter: int,
    method: str,
    seed: int,
    row_block: int,
    n_jobs: int = 1,
    key: str = "",
    progress: bool = True,
) -> bool:
    """The d_ICP matrix between a shape's FPS-chosen patches (the ``icp`` stage), resumably.

    Rows are computed block by block into ``<output stem>.partial.zarr`` beside the
    declared output, with a per-row done mask, so a killed job loses at most one
    block: the rerun reuses every finished row (and the mirrored entries of those
    rows) and ends with the same matrix as an uninterrupted run. Only when the
    matrix is complete is it written to ``output`` and the partial store removed.
    """
    from tqdm import tqdm

    from partsym.icp import icp_rows, prepare

    output = Path(output)
    partial_path = output.with_name(output.name.replace(".zarr", ".partial.zarr"))

    def work() -> None:
        clouds, centres = icp_patch_clouds(cloud_path, patch_path, n_patches, size)
        params = {
            "n_patches": n_patches,
            "size": size,
            "restarts": restarts,
            "max_iter": max_iter,
            "method": method,
            "seed": seed,
            "cloud": str(cloud_path),
        }
        group, matrix, done = _open_partial_icp(partial_path, n_patches, params)
        reused = int(done.sum())
        log.info("%s: %d of %d rows reused from %s", cloud_path, reused, n_patches, partial_path)
        prepared = [prepare(c) for c in clouds]
        todo = np.flatnonzero(~done)
        blocks = [todo[i : i + row_block] for i in range(0, len(todo), row_block)]
        for block in tqdm(blocks, desc="icp rows", unit="block", disable=not progress):
            rows = icp_rows(
                prepared,
                block,
                known=matrix,
                restarts=restarts,
                max_iter=max_iter,
                seed=seed,
                method=method,
                n_jobs=n_jobs,
            )
            matrix[block] = rows
            # Rows first, then the mask: a kill in between only costs recomputing the block.
            group["matrix"][block[0] : block[-1] + 1] = matrix[block[0] : block[-1] + 1]
            done[block] = True
            group["done"][...] = done
        _write_icp_store(output, matrix, centres, dict(params, reused_rows=reused, key=key))
        shutil.rmtree(partial_path, ignore_errors=True)
        log.info("%s: ICP matrix %dx%d written to %s", cloud_path, n_patches, n_patches, output)

    return _run_job(output, str(cloud_path), work)


def _write_icp_store(path: Path, matrix: np.ndarray, centres: np.ndarray, params: dict) -> None:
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


def icp_status_table(stores: dict[str, str | os.PathLike], index: pd.DataFrame) -> pd.DataFrame:
    """One row per training shape: its ICP matrix (size, d_ICP quantiles, pairs ≤ δ_sim) or why not."""
    from partsym.icp import DELTA_SIM

    info = index.set_index("sid")
    rows = []
    for sid, path in stores.items():
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        try:
            matrix, _, params = read_icp_store(path)
            upper = matrix[np.triu_indices(len(matrix), k=1)]
            row |= {
                "status": "ok",
                "patches": len(matrix),
                "median_dicp": float(np.median(upper)),
                "min_dicp": float(upper.min()),
                "pairs_below_delta_sim": int((upper <= DELTA_SIM).sum()),
                "reused_rows": int(params.get("reused_rows", 0)),
                "message": "",
            }
        except ShapeFailed as failure:
            row |= {"status": "failed", "message": failure.message}
        except InputError as error:
            row |= {"status": "failed", "message": str(error)}
        rows.append(row)
    columns = [
        "sid",
        "category",
        "split",
        "status",
        "patches",
        "median_dicp",
        "min_dicp",
        "pairs_below_delta_sim",
        "reused_rows",
        "message",
    ]
    return pd.DataFrame(rows, columns=columns)


# ------------------------------------------------------------------- annotate
def parts_job(
    shape_dir: str | os.PathLike,
    output: str | os.PathLike,
    *,
    points_per_part: int,
    max_parts: int,
    seed: int,
    icp: dict,
    n_jobs: int = 1,
) -> bool:
    """Part clouds and part d_ICP matrix of one shape (first step of ``annotate``)."""
    from partsym.annotate import annotate_parts, save_part_set, save_part_set_failure

    def work() -> None:
        parts = annotate_parts(
            shape_dir,
            points_per_part=points_per_part,
            max_parts=max_parts,
            seed=seed,
            icp=icp,
            n_jobs=n_jobs,
        )
        save_part_set(parts, output)
        log.info(
            "%s: %d parts%s",
            shape_dir,
            len(parts.part_ids),
            f" ({parts.skipped})" if parts.skipped else "",
        )

    return _run_job(output, str(shape_dir), work, record_failure=save_part_set_failure)


def delta_sym_job(
    category: str,
    part_stores: list[str | os.PathLike],
    output: str | os.PathLike,
    *,
    given: float | None,
    grid: dict,
) -> dict:
    """δ_sym of one category from its calibration shapes' part stores (``delta_{cat}.json``).

    Failed shapes are left out with a log line. Unlike per-shape jobs this one
    raises when no threshold can be chosen: every ground truth of the category
    depends on it.
    """
    from partsym.annotate import choose_delta_sym, load_part_set
    from partsym.io.store import write_json

    part_sets = []
    if given is None:
        for path in part_stores:
            try:
                part_sets.append(load_part_set(path))
            except (ShapeFailed, InputError) as error:
                log.warning("calibration of %s leaves out %s: %s", category, path, error)
    choice = choose_delta_sym(category, part_sets, given=given, grid=grid)
    write_json(output, choice)
    log.info(
        "%s: delta_sym %.5f (%s on %d shapes)",
        category,
        choice["delta_sym"],
        choice["source"],
        choice["shapes"],
    )
    return choice


def gt_job(
    part_store: str | os.PathLike,
    delta_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    sid: str,
    category: str,
) -> bool:
    """Ground-truth groups of one shape at its category's δ_sym (``gt/{sid}.json``)."""
    import json

    from partsym.annotate import ground_truth, load_part_set
    from partsym.io.store import write_json

    def work() -> None:
        delta = json.loads(Path(delta_path).read_text())["delta_sym"]
        record = ground_truth(load_part_set(part_store), delta, sid=sid, category=category)
        write_json(output, record)

    def record_failure(path: str | os.PathLike, message: str) -> None:
        write_json(path, {"sid": sid, "category": category, "failed": message})

    return _run_job(output, str(part_store), work, record_failure=record_failure)


def annotate_status_table(
    gt_paths: dict[str, str | os.PathLike], index: pd.DataFrame
) -> pd.DataFrame:
    """One row per shape: its ground-truth groups and, on synthetic data, their agreement
    with the constructed groups (pairwise precision/recall)."""
    import json

    info = index.set_index("sid")
    rows = []
    for sid, path in gt_paths.items():
        record = json.loads(Path(path).read_text())
        row = {"sid": sid, "category": info.at[sid, "category"], "split": info.at[sid, "split"]}
        if "failed" in record:
            row |= {"status": "failed", "message": record["failed"]}
        elif record["skipped"]:
            row |= {
                "status": "skipped",
                "parts": len(record["part_ids"]),
                "message": record["skipped"],
            }
        else:
            row |= {
                "status": "ok",
                "parts": len(record["part_ids"]),
                "delta_sym": record["delta_sym"],
                "gt_groups": len(record["groups"]),
                "constructed_groups": (
                    len(record["constructed"]) if record["constructed"] is not None else None
                ),
                "precision": record.get("precision"),
                "recall": record.get("recall"),
                "true_positive": record.get("true_positive"),
                "false_positive": record.get("false_positive"),
                "false_negative": record.get("false_negative"),
                "message": "",
            }
        rows.append(row)
    columns = [
        "sid", "category", "split", "status", "parts", "delta_sym", "gt_groups",
        "constructed_groups", "precision", "recall", "true_positive", "false_positive",
        "false_negative", "message",
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)


# ------------------------------------------------------------------ benchmark
def _read_benchmark_shape(part_store, gt_path) -> tuple | None:
    """``(PartSet, gt record)`` of a shape usable by a benchmark, or ``None`` (logged)."""
    import json

    from partsym.annotate import load_part_set

    record = json.loads(Path(gt_path).read_text())
    if "failed" in record:
        log.warning("benchmark leaves out %s: %s", gt_path, record["failed"])
        return None
    if record["skipped"]:
        log.info("benchmark leaves out %s: %s", gt_path, record["skipped"])
        return None
    try:
        return load_part_set(part_store), record
    except (ShapeFailed, InputError) as error:
        log.warning("benchmark leaves out %s: %s", part_store, error)
        return None


def part_distances(parts, model: str, model_ref, *, part_points: int) -> np.ndarray:
    """A model's part x part distances: cosine distance of part embeddings, d_ICP for the oracle.

    Parameters
    ----------
    parts : PartSet
    model : str
        ``oracle`` uses the part d_ICP matrix; anything else embeds the parts.
    model_ref
        What :func:`partsym.embedding.resolve_embedder` takes (encoder path,
        ``"descriptor"``), or an already resolved embedder.
    part_points : int
        Each part is FPS-reduced to this many points before embedding.
    """
    from partsym.bench import cosine_distances
    from partsym.embedding import resolve_embedder
    from partsym.sampling import farthest_point_sampling

    if model == "oracle":
        return np.asarray(parts.matrix, dtype=np.float64)
    embedder = resolve_embedder(model_ref)
    clouds = np.stack(
        [c[farthest_point_sampling(c, min(part_points, len(c)))] for c in parts.clouds]
    ).astype(np.float32)
    return cosine_distances(np.asarray(embedder.features(clouds), dtype=np.float64))


def pspsb_job(
    category: str,
    models: dict,
    calibration: list[tuple[str, str, str, str]],
    test: list[tuple[str, str, str, str]],
    *,
    params: dict,
    table: str | os.PathLike,
    per_shape: str | os.PathLike,
    sweeps: str | os.PathLike,
) -> pd.DataFrame:
    """The PSPSB benchmark of one category: every model's δ_sym swept on the calibration
    shapes, then evaluated on the test shapes (``pspsb_{cat}.csv``).

    Parameters
    ----------
    models : dict
        Model name -> what :func:`part_distances` takes (``None`` for the oracle).
    calibration, test : list of (sid, split, part store, gt record)
        Train+val shapes for the sweep; test shapes for the table. Kept apart:
        nothing of a test shape reaches the threshold choice.
    params : dict
        The ``bench`` config section.
    """
    from partsym.bench import (
        CalibrationShape,
        evaluate_pspsb_shape,
        iou_points,
        shape_record,
        summarize,
        sweep_thresholds,
        write_per_shape,
        write_summary,
    )
    from partsym.embedding import resolve_embedder
    from partsym.io.store import atomic_path

    def load(entries):
        shapes = []
        for sid, split, part_store, gt_path in entries:
            found = _read_benchmark_shape(part_store, gt_path)
            if found is not None:
                parts, record = found
                _, point_part = iou_points(list(parts.clouds), params["iou_points"])
                shapes.append((sid, split, parts, record, point_part))
        return shapes

    calibration_shapes, test_shapes = load(calibration), load(test)
    rows, sweep_frames = [], []
    for model, ref in models.items():
        embedder = None if model == "oracle" else resolve_embedder(ref)
        distance = {
            sid: part_distances(parts, model, embedder, part_points=params["part_points"])
            for sid, _, parts, _, _ in calibration_shapes + test_shapes
        }
        fixed = params.get("thresholds", {}).get(model)
        if fixed is not None:
            threshold = float(fixed)
        elif not calibration_shapes:
            raise InputError(None, f"{category}: no calibration shapes for the {model} threshold")
        else:
            threshold, sweep = sweep_thresholds(
                [
                    CalibrationShape(distance[sid], record["groups"], point_part,
                                     parts.matrix, sid=sid, split=split)
                    for sid, split, parts, record, point_part in calibration_shapes
                ],
                sweep_points=params["sweep_points"],
                criterion=params["sweep_criterion"],
                min_models_fraction=params["min_models_fraction"],
            )  # fmt: skip
            sweep_frames.append(sweep.assign(model=model, chosen=sweep["threshold"] == threshold))
        log.info("%s %s: PSPSB delta_sym %.5g", category, model, threshold)
        for sid, _split, parts, record, point_part in test_shapes:
            metrics, predicted = evaluate_pspsb_shape(
                distance[sid], threshold, record["groups"], point_part, parts.matrix
            )
            rows.append(
                shape_record(sid, model, metrics, category=category, threshold=threshold,
                             predicted=json.dumps(predicted))
            )  # fmt: skip
    frame = pd.DataFrame(rows)
    summary = summarize(frame)
    write_summary(summary, table)
    write_per_shape(frame, per_shape, {"category": category, "bench": params})
    with atomic_path(sweeps) as tmp:
        (pd.concat(sweep_frames) if sweep_frames else pd.DataFrame()).to_csv(tmp, index=False)
    return summary


def psb_job(
    category: str,
    detections: dict[str, list[tuple[str, str, str, str, str]]],
    *,
    grown: bool,
    table: str | os.PathLike,
    per_shape: str | os.PathLike,
) -> pd.DataFrame:
    """The PSB benchmark of one category: every model's detections on the test shapes.

    Parameters
    ----------
    detections : dict
        Model name -> list of (sid, cloud, part store, gt record, detection record)
        where the record is ``grown/{sid}.json`` (``grown``) or ``symmetries/{sid}.json``.
    grown : bool
        Evaluate the grown regions (region growing on) or the verified ones.
    """
    from partsym.bench import (
        evaluate_psb_shape,
        shape_record,
        summarize,
        write_per_shape,
        write_summary,
    )
    from partsym.cloud import load_cloud
    from partsym.detect_jobs import read_symmetries

    rows = []
    for model, entries in detections.items():
        for sid, cloud_path, part_store, gt_path, detection_path in entries:
            found = _read_benchmark_shape(part_store, gt_path)
            if found is None:
                continue
            parts, record = found
            try:
                cloud = load_cloud(cloud_path)
                detection = read_symmetries(detection_path)
            except (ShapeFailed, InputError) as error:
                # A failed detection is a shape without predictions, not a missing row.
                log.warning("%s %s: no detection (%s)", model, sid, error)
                detection = {"symmetries": [], "grown": []}
            symmetries = detection["grown"] if grown else detection["symmetries"]
            regions = [s["regions"] for s in symmetries]
            # JSON holds null where a pair was not evaluated
            icp = [
                np.array([[np.nan if v is None else v for v in row] for row in s["pairwise_d_icp"]])
                for s in symmetries
            ]
            metrics = evaluate_psb_shape(regions, icp, record["groups"], cloud.part, parts.matrix)
            rows.append(
                shape_record(sid, model, metrics, category=category, n_symmetries=len(regions))
            )
    frame = pd.DataFrame(rows)
    summary = summarize(frame)
    write_summary(summary, table)
    write_per_shape(frame, per_shape, {"category": category, "grown": grown})
    return summary


def _run_benchmarks(logs: Path, benchmarks: list[str] | None) -> pd.DataFrame | None:
    """Per-rule runtimes of the selected benchmark files; the rule is the first folder."""
    from partsym.report import runtime_table

    places = [logs] if benchmarks is None else [logs / b for b in benchmarks]
    files = set()
    for place in places:
        if place.is_dir():
            files.update(place.rglob("*.benchmark.tsv"))
        elif place.is_file():
            files.add(place)
    if not files:
        return None
    return runtime_table(sorted(files), rule_of=lambda p: p.relative_to(logs).parts[0])


def report_job(
    out_dir: str | os.PathLike,
    categories: dict[str, dict],
    *,
    logs: str | os.PathLike,
    params: dict,
    benchmarks: list[str] | None = None,
    render_models: tuple[str, ...] = ("symcl", "symml"),
) -> dict:
    """``report.md`` and ``report.html``: the benchmark tables, the PSPSB threshold sweeps,
    GT vs SymCL vs SymML renders, region-growing d_ICP curves and per-rule runtimes.

    Parameters
    ----------
    out_dir : path
        The run folder (``results/`` or ``results/<run>/``).
    categories : dict
        Category name -> ``pspsb`` (table path), ``psb`` (table path), ``sweeps``
        (sweep CSV path), ``renders``: list of (sid, cloud, gt record, {model:
        detection record}) for the shapes to draw.
    logs : path
        Folder of the Snakemake ``benchmark:`` files (``<rule>/.../*.tsv``).
    params : dict
        Listed at the end of the report.
    benchmarks : list of str, optional
        Only these folders (searched recursively) or files, relative to ``logs``:
        this run's stage keys, so that other configs' jobs in the same ``logs``
        stay out of its runtime table. Default: all of ``logs``.
    """
    import tempfile

    from partsym.cloud import load_cloud
    from partsym.detect_jobs import read_symmetries
    from partsym.report import plot_group_panels, plot_growth_curves, write_report

    logs = Path(logs)
    pspsb, psb, sweeps, figures = {}, {}, {}, []
    with tempfile.TemporaryDirectory() as scratch:
        for category, entry in categories.items():
            pspsb[category] = pd.read_csv(entry["pspsb"])
            psb[category] = pd.read_csv(entry["psb"])
            sweep_table = (
                pd.read_csv(entry["sweeps"])
                if Path(entry["sweeps"]).stat().st_size > 1
                else pd.DataFrame()
            )
            for model, rows in sweep_table.groupby("model") if len(sweep_table) else []:
                sweeps[f"{model} / {category}"] = rows.drop(columns=["model"])
            for sid, cloud_path, gt_path, detection_paths in entry["renders"]:
                cloud = load_cloud(cloud_path)
                record = json.loads(Path(gt_path).read_text())
                panels = {
                    "ground truth": [
                        np.flatnonzero(np.isin(cloud.part, g)) for g in record.get("groups", [])
                    ]
                }
                curves, steps, chosen = {}, {}, {}
                for model in render_models:
                    if model not in detection_paths:
                        continue
                    try:
                        detection = read_symmetries(detection_paths[model])
                    except (ShapeFailed, InputError):
                        continue
                    grown = detection.get("grown", detection.get("symmetries", []))
                    panels[model] = [
                        np.unique(np.concatenate(s["regions"])) for s in grown if s["regions"]
                    ]
                    for k, s in enumerate(detection.get("grown", [])):
                        curve = s.get("curve") or []
                        if curve:
                            name = f"{model} #{k}"
                            curves[name] = [c["d_icp"] for c in curve]
                            steps[name] = [c["step"] for c in curve]
                            chosen[name] = s["step"]
                png = Path(scratch) / f"groups_{sid}.png"
                plot_group_panels(cloud.points, panels, png, title=f"{category} {sid}")
                figures.append(
                    (f"{category} {sid}: ground truth and detected groups (grown regions)", png)
                )
                if curves:
                    curve_png = Path(scratch) / f"growth_{sid}.png"
                    plot_growth_curves(curves, curve_png, steps=steps, chosen=chosen,
                                       bound=params.get("grow_delta", 0.01),
                                       title=f"Region growing, {category} {sid}")  # fmt: skip
                    figures.append((f"{category} {sid}: max pairwise d_ICP over growth", curve_png))
        runtimes = _run_benchmarks(logs, benchmarks)
        return write_report(
            out_dir,
            pspsb_tables=pspsb,
            psb_tables=psb,
            sweeps=sweeps,
            runtimes=runtimes,
            figures=figures,
            params=params,
        )
