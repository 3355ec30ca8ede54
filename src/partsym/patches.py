"""Multi-size geodesic patches, SymCL training views, and their Zarr stores.

A *patch* of size ``s`` around centre ``c`` is the ``s`` cloud points nearest to
``c`` (heat-method geodesic distance by default, Euclidean for the paper's
ablation), reduced to ``n_fps = 512`` points by farthest point sampling (DESIGN §3).
For every centre and size this module returns the 512 indices into the cloud and
the patch radius (the distance of the ``s``-th nearest point).

*Training views* (SymCL): per size, a number of centres (paper: 128, 64, 32, 16, 8
for the five sizes) get two augmented views each: re-centre at a point drawn among
the ``ceil(0.1 s)`` nearest points (centre offset), take the ``s`` nearest points
of the new centre, scale each axis by U(0.8, 1.2), reflect one random axis with
probability 1/2, FPS to 512 and normalise into the unit ball. Each augmentation
can be switched off for the ablations; the random draws do not depend on which
are switched on, so an ablation changes only what it removes.

Fallbacks (documented in ``docs/patches.md``): a centre whose connected component
has fewer than ``s`` points gets the whole component as its patch (``count < s``
records it); if that is fewer than 512 points, the FPS order of all of them is
repeated cyclically to fill the 512 slots.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from partsym import __version__
from partsym.errors import InputError
from partsym.geodesic import GeodesicSolver, Nearest, smallest_k
from partsym.io.store import (
    FAILED_KEY,
    ShapeFailed,
    array_digest,
    atomic_path,
    write_store_failure,
)
from partsym.sampling import farthest_point_sampling

__all__ = [
    "PAPER_SIZES",
    "PAPER_VIEW_COUNTS",
    "PATCH_POINTS",
    "PatchSet",
    "ViewSet",
    "compute_patches",
    "euclidean_nearest",
    "patch_fps",
    "read_patch_store",
    "read_view_store",
    "training_views",
    "write_patch_store",
    "write_store_failure",
    "write_view_store",
]

#: Patch sizes of the paper (points per patch).
PAPER_SIZES = (512, 1024, 2048, 4096, 8192)
#: Training-view centres per size in the paper.
PAPER_VIEW_COUNTS = (128, 64, 32, 16, 8)
#: Points the encoder sees per patch.
PATCH_POINTS = 512

PATCH_FORMAT = "partsym.patches"
VIEW_FORMAT = "partsym.views"
STORE_VERSION = 1
METHODS = ("geodesic", "euclidean")


# ---------------------------------------------------------------------- results
@dataclass
class PatchSet:
    """Patches of every size around every centre of one cloud.

    Attributes
    ----------
    centres : (C,) int64
        Cloud indices of the patch centres.
    sizes : tuple of int
        Patch sizes ``s`` (points before FPS).
    index : dict int -> (C, n_fps) int64
        Per size, FPS of the ``s`` nearest points, as cloud indices.
    radius : dict int -> (C,) float32
        Per size, the distance of the ``s``-th nearest point (geodesic or
        Euclidean, in cloud units).
    count : dict int -> (C,) int32
        Per size, the points actually in the patch: ``s``, or the component size
        when the centre's component is smaller.
    method : str
        ``"geodesic"`` or ``"euclidean"``.
    n_points : int
        Size of the cloud the indices refer to.
    params : dict
        The parameters that made the patches (JSON-serialisable).
    """

    centres: np.ndarray
    sizes: tuple[int, ...]
    index: dict[int, np.ndarray]
    radius: dict[int, np.ndarray]
    count: dict[int, np.ndarray]
    method: str
    n_points: int
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def n_fps(self) -> int:
        return int(next(iter(self.index.values())).shape[1])


@dataclass
class ViewSet:
    """SymCL training views of one cloud: two augmented views per chosen centre.

    Attributes
    ----------
    views : (V, 2, n_fps, 3) float32
        Augmented, FPS-reduced points, normalised (mean 0, largest norm 1).
    size : (V,) int32
        Patch size of each view pair.
    centre : (V,) int64
        Cloud index of the original patch centre.
    view_centre : (V, 2) int64
        Cloud index each view was re-centred at (``centre`` without offset).
    scale : (V, 2, 3) float32
        Per-axis scale applied (ones without anisotropic scaling).
    reflect_axis : (V, 2) int8
        Axis negated (0, 1, 2), or -1 for none.
    count : (V, 2) int32
        Points in each view before FPS (``size`` unless the component is smaller).
    params : dict
        Augmentation switches and ranges, method, seed, sizes and counts.
    """

    views: np.ndarray
    size: np.ndarray
    centre: np.ndarray
    view_centre: np.ndarray
    scale: np.ndarray
    reflect_axis: np.ndarray
    count: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------ FPS
def patch_fps(points: np.ndarray, members: np.ndarray, n_fps: int = PATCH_POINTS) -> np.ndarray:
    """Farthest point sampling of one patch, as cloud indices.

    Parameters
    ----------
    points : (n, 3) float
        The cloud (or its augmented copy).
    members : (m,) int
        Cloud indices of the patch, nearest first.
    n_fps : int
        Samples wanted.

    Returns
    -------
    (n_fps,) int64
        ``members`` reduced by exact FPS (``partsym.sampling.farthest_point_sampling``,
        whose first point is a deterministic function of the patch). A patch of
        exactly ``n_fps`` points is returned as given (FPS would only reorder it);
        one of fewer points is repeated cyclically in FPS order.
    """
    members = np.asarray(members, dtype=np.int64)
    patch = np.asarray(points[members], dtype=np.float32)
    return members[_fps_positions(patch, n_fps)]


def _fps_positions(patch: np.ndarray, n_fps: int) -> np.ndarray:
    """FPS positions into ``patch`` ((m, 3)), cyclically padded to ``n_fps``."""
    m = len(patch)
    if m == n_fps:
        # FPS would only reorder the points; keep them nearest first
        return np.arange(m)
    if m > n_fps:
        return farthest_point_sampling(patch, n_fps)
    order = farthest_point_sampling(patch, m)
    return np.resize(order, n_fps)


# ------------------------------------------------------------------ Euclidean
def euclidean_nearest(points: np.ndarray, sources: np.ndarray, k: int) -> Nearest:
    """The ``k`` Euclidean nearest cloud points of each source (the paper's ablation).

    Unlike the geodesic patches this crosses gaps between components, which is
    the point of the ablation.

    Parameters
    ----------
    points : (n, 3) float
    sources : (m,) int
    k : int
        At most ``n``.

    Returns
    -------
    Nearest
        Rows start with the source; ties go to the lower index.
    """
    points = np.asarray(points, dtype=np.float64)
    sources = np.asarray(sources, dtype=np.int64)
    k = min(k, len(points))
    index = np.empty((len(sources), k), dtype=np.int64)
    distance = np.empty((len(sources), k))
    for row, source in enumerate(sources):
        delta = points - points[source]
        values = np.sqrt(np.einsum("ij,ij->i", delta, delta))
        chosen = smallest_k(values, k)
        chosen = np.concatenate([[source], chosen[chosen != source]])[:k]
        index[row], distance[row] = chosen, values[chosen]
    return Nearest(index, distance, np.full(len(sources), k, dtype=np.int64))


# ------------------------------------------------------------- parallel helper
_WORKER: dict[str, Any] = {}


def _run(function: Callable, tasks: Sequence, n_jobs: int, state: dict[str, Any]) -> list:
    """``[function(task) for task in tasks]`` over ``n_jobs`` forked processes.

    The workers inherit ``state`` (the cloud, the solver) by fork, so nothing large
    is pickled; results come back in task order, so they do not depend on
    ``n_jobs``. Without fork (not Linux) the work runs in this process.
    """
    _WORKER.clear()
    _WORKER.update(state)
    try:
        if n_jobs <= 1 or len(tasks) <= 1 or "fork" not in multiprocessing.get_all_start_methods():
            return [function(task) for task in tasks]
        context = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(min(n_jobs, len(tasks)), mp_context=context) as pool:
            return list(pool.map(function, tasks, chunksize=1))
    finally:
        _WORKER.clear()


def _resolve_jobs(n_jobs: int | None) -> int:
    if n_jobs is None or n_jobs < 1:
        return os.cpu_count() or 1
    return int(n_jobs)


# -------------------------------------------------------------------- patches
def _check_cloud(points: np.ndarray, sizes: Sequence[int], n_fps: int) -> np.ndarray:
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(None, f"points must have shape (n, 3), got {points.shape}")
    if not np.isfinite(points).all():
        raise InputError(None, "points contain non-finite coordinates")
    if not sizes:
        raise ValueError("at least one patch size is needed")
    if min(sizes) < 1 or n_fps < 1:
        raise ValueError("patch sizes and n_fps must be positive")
    if len(points) < max(sizes):
        raise InputError(
            None,
            f"cloud has {len(points)} points, fewer than the largest patch size {max(sizes)}",
        )
    return points


def _check_centres(centres: np.ndarray, n: int) -> np.ndarray:
    centres = np.atleast_1d(np.asarray(centres))
    if centres.ndim != 1 or len(centres) == 0 or not np.issubdtype(centres.dtype, np.integer):
        raise ValueError("centres must be a non-empty 1-d array of cloud indices")
    if centres.min() < 0 or centres.max() >= n:
        raise ValueError(f"centre index out of range for {n} points")
    return centres.astype(np.int64)


def _patch_rows(points, nearest: Nearest, sizes, n_fps):
    """FPS index, radius and count of every size for a block of nearest rows."""
    out = {}
    for size in sizes:
        index = np.empty((len(nearest.count), n_fps), dtype=np.int64)
        radius = np.empty(len(nearest.count), dtype=np.float32)
        count = np.minimum(nearest.count, size).astype(np.int32)
        for row in range(len(count)):
            members = nearest.index[row, : count[row]]
            index[row] = patch_fps(points, members, n_fps)
            radius[row] = nearest.distance[row, count[row] - 1]
        out[size] = (index, radius, count)
    return out


def _geodesic_task(task):
    solver: GeodesicSolver = _WORKER["solver"]
    blocks = []
    for positions, block in solver.solve(task, _WORKER["k"], **_WORKER["solve_options"]):
        blocks.append(
            (positions, _patch_rows(solver.points, block, _WORKER["sizes"], _WORKER["n_fps"]))
        )
    return blocks


def _euclidean_task(chunk):
    points = _WORKER["points"]
    nearest = euclidean_nearest(points, _WORKER["centres"][chunk], _WORKER["k"])
    return [(chunk, _patch_rows(points, nearest, _WORKER["sizes"], _WORKER["n_fps"]))]


def compute_patches(
    points: np.ndarray,
    centres: np.ndarray,
    sizes: Sequence[int] = PAPER_SIZES,
    *,
    method: str = "geodesic",
    n_fps: int = PATCH_POINTS,
    solver: GeodesicSolver | None = None,
    n_jobs: int | None = 1,
    spread: float = 0.4,
    max_group: int = 64,
    margin: float = 1.05,
    check: float = 1.03,
) -> PatchSet:
    """Patches of every size around every centre.

    Parameters
    ----------
    points : (n, 3) float
        The cloud (normalised, area-uniform samples).
    centres : (C,) int
        Cloud indices of the patch centres (FPS of the cloud).
    sizes : sequence of int
        Patch sizes ``s``; all come from one distance computation per centre.
    method : {"geodesic", "euclidean"}
        Heat-method geodesic distance, or Euclidean (the paper's ablation).
    n_fps : int
        Points kept per patch by FPS.
    solver : GeodesicSolver, optional
        Reuse a solver built on ``points`` (e.g. shared with :func:`training_views`).
    n_jobs : int or None
        Worker processes (None: all cores). The result does not depend on it.
    spread, max_group, margin, check
        Local-region parameters of :meth:`GeodesicSolver.nearest`.

    Returns
    -------
    PatchSet

    Raises
    ------
    InputError
        Fewer points than the largest size, non-finite, collinear or fewer than
        four distinct points.
    """
    sizes = tuple(sorted({int(s) for s in sizes}))
    points = _check_cloud(points, sizes, n_fps)
    centres = _check_centres(centres, len(points))
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    n_jobs = _resolve_jobs(n_jobs)
    k = max(sizes)
    state = {"sizes": sizes, "n_fps": n_fps, "k": k}
    params: dict[str, Any] = {"method": method, "sizes": list(sizes), "n_fps": n_fps}
    if method == "geodesic":
        if solver is None:
            solver = GeodesicSolver(points)
        _check_solver(solver, points)
        solve_options = {"margin": margin, "check": check}
        tasks = solver.plan(centres, k, spread=spread, max_group=max_group)
        solver.prepare()  # triangulate once here; forked workers inherit it
        state.update(solver=solver, solve_options=solve_options)
        results = _run(_geodesic_task, tasks, n_jobs, state)
        params.update(
            solver.params(), spread=spread, max_group=max_group, margin=margin, check=check
        )
    else:
        chunks = np.array_split(np.arange(len(centres)), max(1, math.ceil(len(centres) / 64)))
        state.update(points=np.asarray(points, dtype=np.float64), centres=centres)
        results = _run(_euclidean_task, chunks, n_jobs, state)
    index = {s: np.empty((len(centres), n_fps), dtype=np.int64) for s in sizes}
    radius = {s: np.empty(len(centres), dtype=np.float32) for s in sizes}
    count = {s: np.empty(len(centres), dtype=np.int32) for s in sizes}
    for blocks in results:
        for positions, per_size in blocks:
            for size, (block_index, block_radius, block_count) in per_size.items():
                index[size][positions] = block_index
                radius[size][positions] = block_radius
                count[size][positions] = block_count
    return PatchSet(centres, sizes, index, radius, count, method, len(points), params)


def _check_solver(solver: GeodesicSolver, points: np.ndarray) -> None:
    if solver.points.shape != np.shape(points) or not np.array_equal(solver.points, points):
        raise ValueError("solver was built on a different cloud")


# ---------------------------------------------------------------------- views
def training_views(
    points: np.ndarray,
    centres: np.ndarray,
    sizes: Sequence[int] = PAPER_SIZES,
    counts: Sequence[int] = PAPER_VIEW_COUNTS,
    *,
    seed: int | np.random.Generator,
    offset: bool = True,
    anisotropic: bool = True,
    reflect: bool = True,
    method: str = "geodesic",
    offset_fraction: float = 0.1,
    scale_range: tuple[float, float] = (0.8, 1.2),
    n_fps: int = PATCH_POINTS,
    solver: GeodesicSolver | None = None,
    n_jobs: int | None = 1,
) -> ViewSet:
    """Two augmented views per chosen centre for contrastive training (SymCL).

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    centres : (C,) int
        Candidate centres (the shape's FPS patch centres); per size ``counts[i]``
        are drawn from them without replacement.
    sizes, counts : sequences of int, same length
        Patch sizes and how many centres each gets.
    seed : int or numpy.random.Generator
        All randomness (centre choice, offsets, scales, reflections) comes from it.
    offset, anisotropic, reflect : bool
        Switch each augmentation (the leave-one-out ablations).
    method : {"geodesic", "euclidean"}
        Distance for both the offset candidates and the view's points.
    offset_fraction : float
        The new centre is drawn uniformly among the ``ceil(offset_fraction * s)``
        nearest points of the centre (the centre itself included).
    scale_range : (float, float)
        Per-axis scale factors are uniform in this range.
    n_fps : int
        Points per view.
    solver : GeodesicSolver, optional
        Reuse a solver built on ``points``.
    n_jobs : int or None
        Worker processes for the distance computations.

    Returns
    -------
    ViewSet
    """
    sizes = tuple(int(s) for s in sizes)
    counts = tuple(int(c) for c in counts)
    if len(sizes) != len(counts):
        raise ValueError("sizes and counts must have the same length")
    points = _check_cloud(points, sizes, n_fps)
    centres = _check_centres(centres, len(points))
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    low, high = (float(v) for v in scale_range)
    if not 0 < low <= high:
        raise ValueError(f"scale_range must satisfy 0 < low <= high, got {scale_range}")
    if max(counts) > len(centres):
        raise ValueError(f"{max(counts)} view centres asked for, only {len(centres)} centres")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    # every draw is made whether or not its augmentation is on, in a fixed order,
    # so switching one augmentation off leaves all the others unchanged
    chosen = [centres[rng.choice(len(centres), c, replace=False)] for c in counts]
    view_size = np.repeat(np.asarray(sizes, dtype=np.int32), counts)
    view_centre_of_pair = np.concatenate(chosen).astype(np.int64)
    n_views = len(view_size)
    offset_draw = rng.random((n_views, 2))
    scale = rng.uniform(low, high, size=(n_views, 2, 3))
    flip = rng.random((n_views, 2)) < 0.5
    axis = rng.integers(0, 3, size=(n_views, 2))

    if method == "geodesic":
        if solver is None:
            solver = GeodesicSolver(points)
        _check_solver(solver, points)

    def nearest(sources: np.ndarray, k: int) -> Nearest:
        unique, inverse = np.unique(sources, return_inverse=True)
        if method == "euclidean":
            result = euclidean_nearest(points, unique, k)
        else:
            result = _parallel_nearest(solver, unique, k, _resolve_jobs(n_jobs))
        return Nearest(result.index[inverse], result.distance[inverse], result.count[inverse])

    view_centre = np.repeat(view_centre_of_pair[:, None], 2, axis=1)
    if offset:
        for size in sorted(set(sizes)):
            pairs = np.flatnonzero(view_size == size)
            candidates = max(1, math.ceil(offset_fraction * size))
            around = nearest(view_centre_of_pair[pairs], candidates)
            available = np.minimum(candidates, around.count)[:, None]
            rank = np.minimum((offset_draw[pairs] * available).astype(np.int64), available - 1)
            view_centre[pairs] = np.take_along_axis(around.index, rank, axis=1)

    views = np.empty((n_views, 2, n_fps, 3), dtype=np.float32)
    view_count = np.empty((n_views, 2), dtype=np.int32)
    applied_scale = scale if anisotropic else np.ones_like(scale)
    reflect_axis = np.where(flip & reflect, axis, -1).astype(np.int8)
    cloud = np.asarray(points, dtype=np.float64)
    for size in sorted(set(sizes)):
        pairs = np.flatnonzero(view_size == size)
        rows = nearest(view_centre[pairs].ravel(), size)
        for row, (pair, copy) in enumerate(np.ndindex(len(pairs), 2)):
            v = pairs[pair]
            members = rows.index[row, : rows.count[row]]
            patch = cloud[members] * applied_scale[v, copy]
            if reflect_axis[v, copy] >= 0:
                patch[:, reflect_axis[v, copy]] *= -1.0
            reduced = patch[_fps_positions(patch.astype(np.float32), n_fps)]
            views[v, copy] = _normalise(reduced)
            view_count[v, copy] = rows.count[row]
    params = {
        "method": method,
        "sizes": list(sizes),
        "counts": list(counts),
        "offset": bool(offset),
        "anisotropic": bool(anisotropic),
        "reflect": bool(reflect),
        "offset_fraction": float(offset_fraction),
        "scale_range": [low, high],
        "n_fps": n_fps,
        "seed": int(seed) if not isinstance(seed, np.random.Generator) else None,
    }
    return ViewSet(
        views,
        view_size,
        view_centre_of_pair,
        view_centre,
        applied_scale.astype(np.float32),
        reflect_axis,
        view_count,
        params,
    )


def _normalise(patch: np.ndarray) -> np.ndarray:
    centred = patch - patch.mean(axis=0)
    scale = np.sqrt(np.einsum("ij,ij->i", centred, centred).max())
    return (centred / (scale if scale > 0 else 1.0)).astype(np.float32)


def _nearest_task(task):
    solver: GeodesicSolver = _WORKER["solver"]
    return list(solver.solve(task, _WORKER["k"]))


def _parallel_nearest(solver: GeodesicSolver, sources: np.ndarray, k: int, n_jobs: int) -> Nearest:
    """:meth:`GeodesicSolver.nearest` with its tasks spread over processes."""
    tasks = solver.plan(sources, k)
    solver.prepare()
    index = np.full((len(sources), k), -1, dtype=np.int64)
    distance = np.full((len(sources), k), np.inf)
    count = np.zeros(len(sources), dtype=np.int64)
    for blocks in _run(_nearest_task, tasks, n_jobs, {"solver": solver, "k": k}):
        for positions, block in blocks:
            index[positions], distance[positions], count[positions] = (
                block.index,
                block.distance,
                block.count,
            )
    return Nearest(index, distance, count)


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
