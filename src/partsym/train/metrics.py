"""Retrieval metrics: how well latent distances rank the d_ICP of a shape's patches.

:func:`retrieval_metrics` takes ``(n, d)`` embeddings and the ``(n, n)`` d_ICP
matrix of the same patches and returns, over the pairs ``i < j``, ``spearman`` (the
rank correlation between latent cosine distance and d_ICP) and ``auroc`` (the
negated latent distance as a score for the symmetric pairs, d_ICP <= δ_sim (``partsym.constants.DELTA_SIM``),
against the rest; Mann-Whitney rank sum, ties count one half) and ``map`` (mean
average precision: every patch queries the others by latent distance, its
symmetric partners are the relevant ones), NaN where undefined.
:func:`pooled_retrieval_metrics` computes the same three over several shapes at
once (all pairs of all shapes in one ranking, all queries in one mean). The
training loop logs them on the validation shapes at every epoch end;
``benchmarks/bench_retrieval.py`` reports them on held-out and real shapes.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import rankdata

from partsym.errors import InputError
from partsym.icp.align import DELTA_SIM


# ------------------------------------------------------------------------ metrics
def latent_distances(embeddings: np.ndarray) -> np.ndarray:
    """Cosine distances ``1 - cos`` of all pairs: ``(n, d) -> (n, n)`` float64."""
    embeddings = np.asarray(embeddings, dtype=np.float64)
    unit = embeddings / np.maximum(np.linalg.norm(embeddings, axis=1, keepdims=True), 1e-12)
    return 1.0 - unit @ unit.T


def average_precision(scores: np.ndarray, relevant: np.ndarray) -> float:
    """Average precision of ranking by descending ``scores``: ``(m,), (m,) bool -> float``.

    Tied scores form one step of the precision-recall curve (as
    ``sklearn.metrics.average_precision_score``), so the order within a tie does
    not matter. NaN when nothing is relevant.
    """
    relevant = np.asarray(relevant, dtype=bool)
    n_relevant = int(relevant.sum())
    if n_relevant == 0:
        return math.nan
    order = np.argsort(-np.asarray(scores, dtype=np.float64), kind="stable")
    ranked_scores, ranked = np.asarray(scores)[order], relevant[order]
    hits = np.cumsum(ranked)
    # The last position of every run of equal scores is a threshold of the curve.
    last = np.r_[np.flatnonzero(np.diff(ranked_scores) != 0), len(ranked) - 1]
    precision = hits[last] / (last + 1)
    recall_step = np.diff(np.r_[0, hits[last]]) / n_relevant
    return float((precision * recall_step).sum())


def _spearman_auroc(latent: np.ndarray, target: np.ndarray, delta: float) -> tuple[float, float]:
    spearman = math.nan
    if len(target) >= 2:
        latent_rank, target_rank = rankdata(latent), rankdata(target)
        if latent_rank.std() > 0 and target_rank.std() > 0:
            spearman = float(np.corrcoef(latent_rank, target_rank)[0, 1])
    positive = target <= delta
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    auroc = math.nan
    if n_pos and n_neg:
        # Mann-Whitney: the AUROC is the normalised rank sum of the positives' scores.
        ranks = rankdata(-latent)
        auroc = float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))
    return spearman, auroc


def _query_precisions(distances: np.ndarray, matrix: np.ndarray, delta: float) -> list[float]:
    """Average precision of every patch with at least one symmetric partner."""
    n = len(matrix)
    values = []
    for query in range(n):
        others = np.arange(n) != query
        relevant = matrix[query, others] <= delta
        if relevant.any():
            values.append(average_precision(-distances[query, others], relevant))
    return values


def _check(embeddings: np.ndarray, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    embeddings = np.asarray(embeddings, dtype=np.float64)
    matrix = np.asarray(matrix, dtype=np.float64)
    n = len(embeddings)
    if embeddings.ndim != 2 or matrix.shape != (n, n):
        raise InputError(
            None,
            f"need (n, d) embeddings and an (n, n) matrix, got {embeddings.shape}, {matrix.shape}",
        )
    return embeddings, matrix


def retrieval_metrics(
    embeddings: np.ndarray, matrix: np.ndarray, delta: float = DELTA_SIM
) -> dict[str, float]:
    """How well latent distances rank the d_ICP of a shape's patches.

    Parameters
    ----------
    embeddings : (n, d) float
    matrix : (n, n) float
        d_ICP between the same patches.
    delta : float
        A pair with d_ICP <= delta is "symmetric" (default
        :data:`partsym.icp.DELTA_SIM`).

    Returns
    -------
    dict
        ``spearman``: Spearman rank correlation between latent cosine distance and
        d_ICP over the pairs i < j; ``auroc``: area under the ROC curve of the
        negated latent distance as a score for the symmetric pairs against the
        others (ties count one half); ``map``: the mean, over the patches with a
        symmetric partner, of the average precision of ranking the other patches
        by latent distance (:func:`average_precision`). Each is NaN where
        undefined (fewer than two pairs or a constant variable; no symmetric or no
        non-symmetric pair).
    """
    return pooled_retrieval_metrics([(embeddings, matrix)], delta)


def pooled_retrieval_metrics(
    shapes: list[tuple[np.ndarray, np.ndarray]], delta: float = DELTA_SIM
) -> dict[str, float]:
    """:func:`retrieval_metrics` over several shapes pooled.

    Parameters
    ----------
    shapes : list of ((n_s, d) float, (n_s, n_s) float)
        Embeddings and d_ICP matrix per shape; pairs never cross shapes.
    delta : float

    Returns
    -------
    dict
        ``spearman`` and ``auroc`` over the pairs ``i < j`` of all shapes in one
        ranking (one model's latent distances are comparable across shapes), ``map``
        the mean over the queries of all shapes, and ``pairs``, ``positives`` (the
        counts they rest on).
    """
    latent, target, precisions = [], [], []
    for embeddings, matrix in shapes:
        embeddings, matrix = _check(embeddings, matrix)
        distances = latent_distances(embeddings)
        upper = np.triu_indices(len(matrix), k=1)
        latent.append(distances[upper])
        target.append(matrix[upper])
        precisions += _query_precisions(distances, matrix, delta)
    all_latent = np.concatenate(latent) if latent else np.zeros(0)
    all_target = np.concatenate(target) if target else np.zeros(0)
    spearman, auroc = _spearman_auroc(all_latent, all_target, delta)
    return {
        "spearman": spearman,
        "auroc": auroc,
        "map": float(np.mean(precisions)) if precisions else math.nan,
        "pairs": int(len(all_target)),
        "positives": int((all_target <= delta).sum()),
    }
