"""The two training losses (paper eqs. 6-8) and the latent distance they use.

* :func:`nt_xent_loss` -- SymCL's NT-Xent (normalised temperature-scaled cross
  entropy, cosine similarity) over ``N`` view pairs, embeddings ``z1, z2`` of shape
  ``(N, d)``: the two views of one centre are the positive pair, every other view
  in the batch is a negative.
* :func:`log_ratio_loss` -- SymML's log-ratio loss (paper eq. 8, after Kim et al.
  2019) between latent distances and precomputed d_ICP, over every triplet of a
  batch of ``m`` embeddings ``(m, d)`` and their ``(m, m)`` d_ICP;
  :data:`LATENT_EPS` and :data:`TARGET_EPS` keep the logs finite.

Latent distance is the cosine distance ``1 - cos(z_a, z_b)`` throughout
(:func:`cosine_distance_matrix`, ``(n, d) -> (n, n)``). The paper writes eq. 8 with
"sim", but uses sim as a quantity that is *small* for symmetric patches
(``sim(z_i, z_j) <= delta_sym``, §4.1), i.e. a distance; a ratio of similarities
could not match a ratio of distances (it would have to be inverted, and cosine
similarity can be negative). For unit vectors the cosine distance is half the
squared Euclidean distance Kim et al. use, so the ratio is the same.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

#: Added to latent cosine distances before the log in the log-ratio loss: a pair
#: embedded at exactly the same point must not give log(0).
LATENT_EPS = 1e-6


#: Added to d_ICP before the log. Distances below ~1e-4 are at the level of the
#: FPS discretisation of two copies of one patch, so their ratios carry no
#: information; the offset keeps such pairs from dominating the loss.
TARGET_EPS = 1e-4


# ------------------------------------------------------------------------- losses
def nt_xent_loss(z1: torch.Tensor, z2: torch.Tensor, temperature: float) -> torch.Tensor:
    """NT-Xent (paper eq. 6-7), averaged over all 2N views of N pairs.

    Parameters
    ----------
    z1, z2 : (N, d) float
        Embeddings of the first and second view of each pair (need not be unit
        vectors: cosine similarity normalises them).
    temperature : float
        tau > 0.

    Returns
    -------
    () float
        ``mean_i -log(exp(s_ip / tau) / sum_{k != i} exp(s_ik / tau))`` with ``p``
        the other view of ``i``'s pair and ``s`` the cosine similarity.
    """
    if z1.shape != z2.shape or z1.dim() != 2:
        raise ValueError(f"z1, z2 must both be (N, d), got {tuple(z1.shape)}, {tuple(z2.shape)}")
    n = z1.shape[0]
    z = F.normalize(torch.cat([z1, z2]), dim=-1)
    logits = z @ z.T / temperature
    # k != i: a view is never its own negative.
    logits = logits.masked_fill(torch.eye(2 * n, dtype=torch.bool, device=z.device), -math.inf)
    partner = torch.cat([torch.arange(n, 2 * n), torch.arange(n)]).to(z.device)
    return F.cross_entropy(logits, partner)


def cosine_distance_matrix(z: torch.Tensor) -> torch.Tensor:
    """``1 - cos(z_a, z_b)`` for all pairs: ``(n, d) -> (n, n)``, in [0, 2]."""
    unit = F.normalize(z, dim=-1)
    return (1.0 - unit @ unit.T).clamp_min(0.0)


def log_ratio_loss(
    z: torch.Tensor,
    target: torch.Tensor,
    *,
    latent_eps: float = LATENT_EPS,
    target_eps: float = TARGET_EPS,
) -> torch.Tensor:
    """Log-ratio loss (paper eq. 8) over every triplet of one batch, averaged.

    For an anchor ``a`` and two other, distinct patches ``i``, ``j``::

        (log (D(a,i) + e_z) / (D(a,j) + e_z) - log (d(a,i) + e_d) / (d(a,j) + e_d))^2

    with ``D`` the latent cosine distance and ``d`` the target (d_ICP). The term
    is symmetric in ``i, j``, so each unordered pair is counted once.

    Parameters
    ----------
    z : (m, d) float
        Embeddings of the batch's patches, m >= 3.
    target : (m, m) float
        d_ICP between them (the sub-matrix of the shape's matrix).
    latent_eps, target_eps : float
        Offsets inside the logs (:data:`LATENT_EPS`, :data:`TARGET_EPS`).

    Returns
    -------
    () float
    """
    m = z.shape[0]
    if m < 3 or target.shape != (m, m):
        raise ValueError(f"need m >= 3 embeddings and an (m, m) target, got {tuple(target.shape)}")
    log_latent = torch.log(cosine_distance_matrix(z) + latent_eps)  # (m, m)
    log_target = torch.log(target.to(z.dtype) + target_eps)
    # diff[a, i, j] = (log D_ai - log D_aj) - (log d_ai - log d_aj)
    residual = log_latent - log_target
    diff = residual.unsqueeze(2) - residual.unsqueeze(1)
    index = torch.arange(m, device=z.device)
    a, i, j = index.view(m, 1, 1), index.view(1, m, 1), index.view(1, 1, m)
    valid = (i < j) & (i != a) & (j != a)
    return diff.pow(2)[valid].mean()
