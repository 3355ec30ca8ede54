"""Retrieval metrics: how well latent distances rank the d_ICP of a shape's patches.

:func:`retrieval_metrics` takes ``(n, d)`` embeddings and the ``(n, n)`` d_ICP
matrix of the same patches and returns, over the pairs ``i < j``, ``spearman`` (the
rank correlation between latent cosine distance and d_ICP) and ``auroc`` (the
negated latent distance as a score for the symmetric pairs, d_ICP <= δ_sim (``partsym.constants.DELTA_SIM``),
against the rest; Mann-Whitney rank sum, ties count one half), NaN where
undefined. The training loop logs both on the validation shapes at every epoch
end; ``benchmarks/bench_retrieval.py`` reports them on held-out shapes.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import rankdata

from partsym.errors import InputError
from partsym.icp.align import DELTA_SIM


# ------------------------------------------------------------------------ metrics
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
        others (ties count one half). Either is NaN where undefined (fewer than two
        pairs or a constant variable; no symmetric or no non-symmetric pair).
    """
    embeddings = np.asarray(embeddings, dtype=np.float64)
    matrix = np.asarray(matrix, dtype=np.float64)
    n = len(embeddings)
    if embeddings.ndim != 2 or matrix.shape != (n, n):
        raise InputError(
            None,
            f"need (n, d) embeddings and an (n, n) matrix, got {embeddings.shape}, {matrix.shape}",
        )
    unit = embeddings / np.maximum(np.linalg.norm(embeddings, axis=1, keepdims=True), 1e-12)
    upper = np.triu_indices(n, k=1)
    latent = (1.0 - unit @ unit.T)[upper]
    target = matrix[upper]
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
    return {"spearman": spearman, "auroc": auroc}
