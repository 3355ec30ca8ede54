"""Farthest point sampling of ``(n, 3)`` point sets, and their unit-ball normalisation.

:func:`farthest_point_sampling` returns FPS indices, :func:`normalize` the points
with mean 0 and largest norm 1 (and the centre and scale it removed);
area-uniform surface sampling is in :mod:`partsym.geometry.cloud`.

Farthest point sampling uses :mod:`fpsample`, chosen by ``benchmarks/bench_fps.py``:
its bucket (QuickFPS) variant returns exactly the textbook FPS sequence, tens of
times faster than a NumPy loop. In fpsample 1.0.2 that variant reads its
``start_idx`` in an internal order, so with no explicit start partsym lets it pick
its own (deterministic) first point. With an explicit start (every ICP sample of
a region) a compiled loop of our own runs, the textbook loop to the index:
fpsample's plain exact loop took 2.4 times as long on regions of 1-4k points
(``bench_fps.py`` prints both). See ``docs/decisions.md``.
"""

from __future__ import annotations

import fpsample
import numpy as np
from numba import njit


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {points.shape}")
    return points


def default_start(points: np.ndarray) -> int:
    """Index of the point farthest from the centroid.

    A deterministic start for FPS that moves with the cloud under rigid motions
    (ties aside), unlike a fixed index or a random draw.

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    int
    """
    points = _as_points(points)
    centred = points - points.mean(axis=0)
    return int(np.argmax(np.einsum("ij,ij->i", centred, centred)))


def farthest_point_sampling(
    points: np.ndarray, n_samples: int, *, start: int | None = None
) -> np.ndarray:
    """Farthest point sampling.

    Parameters
    ----------
    points : (n, 3) float
        The cloud to sample from.
    n_samples : int
        Number of indices to return, ``1 <= n_samples <= n``.
    start : int, optional
        Index of the first sample. By default the first sample is a deterministic
        function of the cloud chosen by the fast bucket algorithm.

    Returns
    -------
    indices : (n_samples,) int64
        Indices into ``points`` in FPS order: every prefix of length k is itself
        a k-point farthest point sample, and ``indices[0]`` is the start.
    """
    points = _as_points(points)
    n = len(points)
    if not 1 <= n_samples <= n:
        raise ValueError(f"cannot draw {n_samples} farthest points from a cloud of {n}")
    contiguous = np.ascontiguousarray(points, dtype=np.float32)
    if start is None:
        if n >= 64 and n_samples > 1:
            height = _bucket_height(n)
            return np.asarray(
                fpsample.bucket_fps_kdline_sampling(contiguous, n_samples, h=height, start_idx=0),
                dtype=np.int64,
            )
        start = default_start(points)
    if not 0 <= start < n:
        raise ValueError(f"start index {start} out of range for {n} points")
    if n_samples == 1:
        return np.array([start], dtype=np.int64)
    return _farthest_from(contiguous, int(n_samples), int(start))


@njit(cache=True, nogil=True)
def _farthest_from(
    points: np.ndarray, n_samples: int, start: int
) -> np.ndarray:  # pragma: no cover - compiled
    """The textbook loop of :func:`farthest_point_sampling_reference`, compiled.

    Float32 squared distances summed in the same order, the first of equal
    maxima taken, so the indices are the reference's exactly.
    """
    n = points.shape[0]
    x = np.ascontiguousarray(points[:, 0])
    y = np.ascontiguousarray(points[:, 1])
    z = np.ascontiguousarray(points[:, 2])
    nearest = np.full(n, np.inf, np.float32)
    indices = np.empty(n_samples, np.int64)
    indices[0] = last = start
    for k in range(1, n_samples):
        px, py, pz = x[last], y[last], z[last]
        # a loop of its own, without the running maximum, so that it vectorises
        for i in range(n):
            dx, dy, dz = x[i] - px, y[i] - py, z[i] - pz
            nearest[i] = min(nearest[i], dx * dx + dy * dy + dz * dz)
        last = int(np.argmax(nearest))
        indices[k] = last
    return indices


def _bucket_height(n: int) -> int:
    # fpsample's guidance: h=3 for small, 5-7 for medium, 9 for large clouds; 2**h <= n.
    return int(min(9, max(3, np.log2(n) - 7), np.floor(np.log2(n))))


def farthest_point_sampling_reference(
    points: np.ndarray, n_samples: int, *, start: int | None = None
) -> np.ndarray:
    """Textbook O(n·k) NumPy farthest point sampling (reference and baseline).

    Same parameters and result as :func:`farthest_point_sampling`.
    """
    points = _as_points(points).astype(np.float32)
    n = len(points)
    if not 1 <= n_samples <= n:
        raise ValueError(f"cannot draw {n_samples} farthest points from a cloud of {n}")
    if start is None:
        start = default_start(points)
    indices = np.empty(n_samples, dtype=np.int64)
    indices[0] = start
    nearest = np.full(n, np.inf, dtype=np.float32)
    for k in range(1, n_samples):
        delta = points - points[indices[k - 1]]
        np.minimum(nearest, np.einsum("ij,ij->i", delta, delta), out=nearest)
        indices[k] = int(np.argmax(nearest))
    return indices


def normalize(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre a cloud at its mean and scale it into the unit ball (docs/design.md §3).

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    normalized : (n, 3) float
        ``(points - centre) / scale``; its largest norm is 1.
    centre : (3,) float
        The mean of ``points``.
    scale : float
        The largest norm of the centred points (1 for a single point).
    """
    points = _as_points(points)
    centre = points.mean(axis=0)
    centred = points - centre
    scale = float(np.sqrt(np.max(np.einsum("ij,ij->i", centred, centred))))
    if not np.isfinite(scale):
        raise ValueError("points contain non-finite coordinates")
    if scale == 0.0:
        scale = 1.0
    return centred / scale, centre, scale
