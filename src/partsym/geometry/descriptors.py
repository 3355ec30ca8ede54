"""A hand-crafted patch descriptor: the learning-free baseline for the encoders.

``describe(patches)`` maps each patch to a vector that is invariant to rotation,
reflection, translation and uniform scale, and whose cosine distance is
meaningful, so it can stand wherever an encoder's embedding is used (retrieval
metrics, PSPSB, detection).

Each patch is normalised as docs/design.md §3 defines (mean 0, largest norm 1). Then four
blocks of distribution features, each a probability vector ``p`` (non-negative,
summing to 1), all invariant by construction:

* ``radial`` — histogram of the points' distances to the centroid, in [0, 1];
* ``d2`` — histogram of all pairwise point distances, in [0, 2] (Osada et al.'s
  D2 shape distribution, over every pair rather than a random sample, so it is
  deterministic and independent of the point order);
* ``axes`` — per principal axis (largest variance first), the histogram of the
  absolute coordinates along that axis, in [0, 1]. Absolute values remove the
  sign ambiguity of the axes, hence reflections;
* ``spectrum`` — the covariance eigenvalues divided by their sum, sorted.

Histograms use linear (triangular) soft binning, so a point moving slightly
moves mass smoothly between neighbouring bins instead of jumping.

**Why cosine works.** Every block enters as ``w_b * sqrt(p_b)``: the square root
of a probability vector has unit norm, and the dot product of two of them is
the Bhattacharyya coefficient ``BC_b``. With fixed weights the concatenation has
norm ``sqrt(sum w_b^2)`` and is divided by it, so for two descriptors

    1 - cos = sum_b w_b^2 (1 - BC_b) / sum_b w_b^2,

the weighted mean of the blocks' squared Hellinger distances: 0 for identical
distributions, 1 for disjoint ones, with fixed constants only (nothing depends
on the data set).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from partsym.errors import InputError

RADIAL_BINS = 16


D2_BINS = 24


AXIS_BINS = 8


#: Weights of the blocks in the cosine (see the module docstring). The shape
#: distributions carry most of the information; the spectrum is 3 numbers.
BLOCK_WEIGHTS = {"radial": 1.0, "d2": 1.0, "axes": 1.0, "spectrum": 0.5}


#: Length of a descriptor.
DESCRIPTOR_DIM = RADIAL_BINS + D2_BINS + 3 * AXIS_BINS + 3


def _normalise(patches: np.ndarray) -> np.ndarray:
    centred = patches - patches.mean(axis=1, keepdims=True)
    scale = np.sqrt((centred**2).sum(axis=-1).max(axis=1))
    scale = np.where(scale > 0, scale, 1.0)
    return centred / scale[:, None, None]


def _soft_histogram(values: np.ndarray, low: float, high: float, bins: int) -> np.ndarray:
    """Row-wise linear-interpolation histogram, normalised to sum 1.

    Parameters
    ----------
    values : (n, m) float
        Clipped to [low, high].
    low, high : float
    bins : int
        At least 2.

    Returns
    -------
    (n, bins) float64
        Bin ``b`` is centred at ``low + (b + 0.5) (high - low) / bins``.
    """
    n, m = values.shape
    position = (np.clip(values, low, high) - low) / (high - low) * bins - 0.5
    position = np.clip(position, 0.0, bins - 1.0)
    left = np.minimum(np.floor(position).astype(np.int64), bins - 2)
    right_weight = (position - left).ravel()
    # One bincount over (row, bin) pairs: each value splits its mass between two bins.
    flat = (np.arange(n)[:, None] * bins + left).ravel()
    histogram = np.bincount(flat, weights=1.0 - right_weight, minlength=n * bins)
    histogram += np.bincount(flat + 1, weights=right_weight, minlength=n * bins)
    return histogram.reshape(n, bins) / m


@njit(cache=True, nogil=True)
def _d2_kernel(points: np.ndarray, bins: int) -> np.ndarray:  # pragma: no cover - compiled
    n, m = points.shape[0], points.shape[1]
    out = np.zeros((n, bins))
    scale = bins / 2.0  # distances lie in [0, 2] after normalisation
    for b in range(n):
        histogram = np.zeros(bins)
        for i in range(m):
            xi, yi, zi = points[b, i, 0], points[b, i, 1], points[b, i, 2]
            for j in range(i + 1, m):
                dx = points[b, j, 0] - xi
                dy = points[b, j, 1] - yi
                dz = points[b, j, 2] - zi
                position = min(np.sqrt(dx * dx + dy * dy + dz * dz), 2.0) * scale - 0.5
                position = min(max(position, 0.0), bins - 1.0)
                left = min(int(np.floor(position)), bins - 2)
                right_weight = position - left
                histogram[left] += 1.0 - right_weight
                histogram[left + 1] += right_weight
        out[b] = histogram / (m * (m - 1) / 2)
    return out


def _d2_histogram(points: np.ndarray) -> np.ndarray:
    """D2 over all pairs i < j of each patch: ``(n, N, 3) -> (n, D2_BINS)``.

    The soft histogram of :func:`_soft_histogram` over [0, 2], in one compiled
    pass: the N (N - 1) / 2 distances of a patch are never stored (building
    them as arrays made this block most of the descriptor's time).
    """
    return _d2_kernel(np.ascontiguousarray(points, dtype=np.float64), D2_BINS)


def describe(patches: np.ndarray) -> np.ndarray:
    """Invariant descriptors of point-cloud patches.

    Parameters
    ----------
    patches : (n, N, 3) float
        Raw patch coordinates, N >= 2 (the paper's patches: N = 512).

    Returns
    -------
    (n, DESCRIPTOR_DIM) float32
        Unit vectors; ``1 - cos`` between two is the weighted mean squared
        Hellinger distance of their feature distributions (module docstring).
        Invariant to rotation, reflection, translation, uniform scale and the
        order of the points.

    Raises
    ------
    partsym.errors.InputError
        Wrong shape, or non-finite coordinates.
    """
    patches = np.asarray(patches)
    if patches.ndim != 3 or patches.shape[-1] != 3 or patches.shape[1] < 2:
        raise InputError(None, f"patches must have shape (n, N >= 2, 3), got {patches.shape}")
    if not np.issubdtype(patches.dtype, np.number) or not np.isfinite(patches).all():
        raise InputError(None, "patches contain non-finite or non-numeric coordinates")
    if len(patches) == 0:
        return np.zeros((0, DESCRIPTOR_DIM), dtype=np.float32)
    points = _normalise(patches.astype(np.float64))
    radial = _soft_histogram(np.sqrt((points**2).sum(axis=-1)), 0.0, 1.0, RADIAL_BINS)
    d2 = _d2_histogram(points)
    covariance = np.einsum("bik,bil->bkl", points, points) / points.shape[1]
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)  # ascending
    eigenvalues, eigenvectors = eigenvalues[:, ::-1], eigenvectors[:, :, ::-1]
    eigenvalues = np.maximum(eigenvalues, 0.0)
    total = eigenvalues.sum(axis=1, keepdims=True)
    spectrum = np.where(total > 0, eigenvalues / np.where(total > 0, total, 1.0), 1.0 / 3.0)
    # |coordinate| along each principal axis: the eigenvector's sign does not matter.
    along = np.abs(np.einsum("bik,bka->bai", points, eigenvectors))  # (n, 3, N)
    axes = _soft_histogram(along.reshape(-1, points.shape[1]), 0.0, 1.0, AXIS_BINS)
    axes = axes.reshape(len(points), 3 * AXIS_BINS)
    blocks = {
        "radial": np.sqrt(radial),
        "d2": np.sqrt(d2),
        # Three unit sub-blocks, scaled to one unit block: BC = mean of the axes' BCs.
        "axes": np.sqrt(axes) / np.sqrt(3.0),
        "spectrum": np.sqrt(spectrum),
    }
    vector = np.concatenate([BLOCK_WEIGHTS[name] * blocks[name] for name in BLOCK_WEIGHTS], axis=1)
    norm = np.sqrt(sum(weight**2 for weight in BLOCK_WEIGHTS.values()))
    return (vector / norm).astype(np.float32)
