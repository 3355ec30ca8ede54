"""Symmetry hypotheses by clustering patch embeddings (the ``cluster`` stage).

Cosine distance between embeddings, then HDBSCAN (scikit-learn's, with
``metric="precomputed"``): every cluster is a hypothesis, label ``-1`` marks
patches that belong to none (HDBSCAN's noise: distinctive, non-repeated
geometry).
"""

from __future__ import annotations

import threading

import numpy as np

from partsym.errors import InputError


def import_in_background() -> threading.Thread:
    """Start importing scikit-learn's HDBSCAN in a thread; join it before clustering.

    The import takes about a second of one core (scikit-learn pulls in SciPy's
    statistics and pandas), which on a small mesh was a tenth of detection; the
    embedding stage before clustering leaves a core free for it. Join the thread
    before forking workers: a fork while another thread holds an import lock
    leaves the child waiting on it.
    """
    thread = threading.Thread(target=_import_hdbscan, name="import-hdbscan", daemon=True)
    thread.start()
    return thread


def _import_hdbscan() -> None:
    try:
        from sklearn.cluster import HDBSCAN  # noqa: F401
    except ImportError:  # reported where clustering imports it
        pass


def cosine_distance_matrix(features: np.ndarray) -> np.ndarray:
    """Pairwise cosine distance ``1 - cos(z_i, z_j)``.

    Parameters
    ----------
    features : (n, d) float
        Need not be normalised; an all-zero row is at distance 1 from everything
        (its direction is undefined) and 0 from itself.

    Returns
    -------
    (n, n) float64
        Symmetric, in [0, 2], exactly 0 on the diagonal.
    """
    features = np.asarray(features, dtype=np.float64)
    if features.ndim != 2:
        raise InputError(None, f"features must have shape (n, d), got {features.shape}")
    if not np.isfinite(features).all():
        raise InputError(None, "features contain non-finite values")
    norms = np.linalg.norm(features, axis=1, keepdims=True)
    unit = np.divide(features, norms, out=np.zeros_like(features), where=norms > 0)
    distance = 1.0 - unit @ unit.T
    # round-off makes the product slightly asymmetric and can leave -1e-16
    distance = np.clip(0.5 * (distance + distance.T), 0.0, 2.0)
    np.fill_diagonal(distance, 0.0)
    return distance


#: Patches at the default scale (256 centres, 3 sizes), for which ``detect.hdbscan``'s
#: sizes were chosen; :func:`scaled_sizes` scales them for more patches.
REFERENCE_PATCHES = 768


def scaled_sizes(min_cluster_size: int, min_samples: int, n_patches: int) -> tuple[int, int]:
    """HDBSCAN's sizes for ``n_patches`` patches (``detect.hdbscan.scale_with_patches``).

    A copy holds more patches as the centres get denser, so a cluster of copies
    grows with the patch count, and sizes chosen for 768 patches split it into
    many small clusters (683 on a chair at the paper's 10,240 patches, each one
    hypothesis to verify and grow). Both sizes are multiplied by
    ``sqrt(n_patches / REFERENCE_PATCHES)``, rounded, and never made smaller than
    given: at the paper's scale ``(4, 2)`` becomes ``(15, 7)``, about the
    authors' own ``min_cluster_size`` 15-20 and ``min_samples`` 5.

    Returns
    -------
    (min_cluster_size, min_samples) : tuple of int
    """
    factor = max(1.0, float(np.sqrt(n_patches / REFERENCE_PATCHES)))
    return int(round(min_cluster_size * factor)), int(round(min_samples * factor))


def cluster_embeddings(
    features: np.ndarray,
    *,
    min_cluster_size: int = 4,
    min_samples: int = 2,
    cluster_selection_epsilon: float = 0.0,
    scale_with_patches: bool = False,
    max_cluster_share: float = 1.0,
) -> np.ndarray:
    """HDBSCAN labels of patch embeddings under the cosine distance.

    Parameters
    ----------
    features : (n, d) float
    min_cluster_size, min_samples, cluster_selection_epsilon
        HDBSCAN's parameters (the config's ``detect.hdbscan``).
    scale_with_patches : bool
        Scale the two sizes with the number of rows (:func:`scaled_sizes`).
    max_cluster_share : float
        A cluster holding more than this share of the rows is clustered again on
        its own (:func:`cluster_distances`); 1 keeps HDBSCAN's selection as it is.

    Returns
    -------
    labels : (n,) int64
        Cluster of each row, ``-1`` for noise; clusters are numbered 0.. in order
        of their first row, so the labelling depends on the data only.
    """
    if scale_with_patches:
        min_cluster_size, min_samples = scaled_sizes(min_cluster_size, min_samples, len(features))
    return cluster_distances(
        cosine_distance_matrix(features),
        min_cluster_size=min_cluster_size,
        min_samples=min_samples,
        cluster_selection_epsilon=cluster_selection_epsilon,
        max_cluster_share=max_cluster_share,
    )


def cluster_distances(
    distance: np.ndarray,
    *,
    min_cluster_size: int = 4,
    min_samples: int = 2,
    cluster_selection_epsilon: float = 0.0,
    max_cluster_share: float = 1.0,
) -> np.ndarray:
    """HDBSCAN labels from any precomputed distance matrix (e.g. d_ICP for the oracle).

    Parameters
    ----------
    distance : (n, n) float
        Symmetric, non-negative, zero diagonal.
    min_cluster_size, min_samples, cluster_selection_epsilon, max_cluster_share
        As for :func:`cluster_embeddings`.

    Returns
    -------
    labels : (n,) int64
        As for :func:`cluster_embeddings`.

    Notes
    -----
    HDBSCAN's excess-of-mass selection keeps a parent cluster when its children are
    less stable than it, and on a shape where most patches look alike it can keep
    one cluster of nearly every patch (719 of 768 on an 8-vertex cube at one
    sampling seed, 30-38 clusters at seeds 1-4). Such a cluster is no hypothesis:
    its regions run together into one. With ``max_cluster_share < 1`` a cluster
    larger than that share of the rows is clustered again on its own rows, and
    replaced by what that finds when it finds at least two clusters (its rows
    outside them become noise); recursively, so every cluster kept is either
    within the share or holds no further structure.
    """
    distance = np.array(distance, dtype=np.float64)
    n = len(distance)
    if distance.shape != (n, n) or not np.isfinite(distance).all() or (distance < 0).any():
        raise InputError(
            None, f"distance must be a finite non-negative (n, n) matrix, got {distance.shape}"
        )
    if not 0.0 < max_cluster_share <= 1.0:
        raise ValueError(f"max_cluster_share must be in (0, 1], got {max_cluster_share}")
    sizes = (int(min_cluster_size), int(min_samples), float(cluster_selection_epsilon))
    # HDBSCAN overwrites its input with mutual reachability; a split needs the
    # distances afterwards (its own calls get fresh sub-matrices)
    labels = _hdbscan(distance.copy() if max_cluster_share < 1.0 else distance, *sizes)
    if max_cluster_share < 1.0:
        labels = _split_large(distance, labels, sizes, int(max_cluster_share * n))
    return _canonical_labels(labels)


def _split_large(
    distance: np.ndarray, labels: np.ndarray, sizes: tuple[int, int, float], limit: int
) -> np.ndarray:
    """Cluster every cluster of more than ``limit`` rows again on its own rows."""
    labels = labels.copy()
    pending = [label for label in np.unique(labels) if label >= 0]
    next_label = int(labels.max()) + 1 if len(labels) else 0
    while pending:
        label = pending.pop()
        rows = np.flatnonzero(labels == label)
        if len(rows) <= limit:
            continue
        inner = _hdbscan(distance[np.ix_(rows, rows)], *sizes)
        found = [value for value in np.unique(inner) if value >= 0]
        if len(found) < 2:
            continue  # no structure inside: the cluster stays as it is
        labels[rows] = -1
        for value in found:
            labels[rows[inner == value]] = next_label
            pending.append(next_label)
            next_label += 1
    return labels


def _hdbscan(
    distance: np.ndarray, min_cluster_size: int, min_samples: int, epsilon: float
) -> np.ndarray:
    """scikit-learn's HDBSCAN labels of a precomputed distance matrix (overwritten)."""
    from sklearn.cluster import HDBSCAN

    n = len(distance)
    if n < max(2, min_cluster_size):
        return np.full(n, -1, dtype=np.int64)
    model = HDBSCAN(
        min_cluster_size=int(min_cluster_size),
        min_samples=int(min(min_samples, n - 1)),
        cluster_selection_epsilon=float(epsilon),
        metric="precomputed",
        copy=False,
    )
    return model.fit_predict(distance).astype(np.int64)


def _canonical_labels(labels: np.ndarray) -> np.ndarray:
    """Renumber clusters 0.. by first occurrence; noise stays -1."""
    out = np.full_like(labels, -1)
    found = [label for label in dict.fromkeys(labels.tolist()) if label >= 0]
    for new, old in enumerate(found):
        out[labels == old] = new
    return out
