"""The literal VN-DGCNN formulation: the reference for tests and the benchmark.

This follows the Vector Neurons reference code (Deng et al. 2021,
``models/vn_layers.py`` and ``models/utils/vn_dgcnn_util.py``) step by step, in its
layout ``(B, C, 3, N[, k])``: gather every neighbour, build the
``(B, 2C, 3, N, k)`` edge tensor ``[x_j - x_i; x_i]``, apply the VN linear maps to
every edge, batch-normalise, leaky-ReLU, pool. It is slow on purpose and shares no
layer code with :mod:`partsym.nn.vn` / :mod:`partsym.nn.encoder`, so that agreement
between the two checks both. It reads its parameters from a :class:`PatchEncoder`
module tree, so the two have identical ``state_dict``.

Differences from the reference code, both deliberate and shared with the fast
formulation: no cross-product edge channel (reflections must leave z unchanged),
and vector norms are ``sqrt(|x|^2 + EPS^2)`` (the reference divides by an exact
norm, which is 0/0 for a zero vector). The kNN routine is shared with the fast
formulation: it is not what is being reformulated, and a shared routine gives both
formulations the same graph on the same input.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import cast

import torch
import torch.nn.functional as F
from torch import nn

from partsym.nn.edgeconv import VNEdgeConv, knn_indices
from partsym.nn.encoder import EncoderConfig, PatchEncoder
from partsym.nn.vn import EPS, VNInvariant, VNLinearLeakyReLU, VNMaxPool


def literal_linear(x: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """VN linear in the VN layout: ``x : (B, C_in, 3, ...) -> (B, C_out, 3, ...)``."""
    return F.linear(x.transpose(1, -1), weight).transpose(1, -1)


def literal_batchnorm(bn: nn.BatchNorm1d, x: torch.Tensor) -> torch.Tensor:
    """VN batch norm: ``x : (B, C, 3, ...) -> x / |x| * BN(|x|)``, statistics over B and ``...``."""
    norm = torch.sqrt((x * x).sum(2) + EPS * EPS)  # (B, C, ...)
    norm_bn = bn(norm.reshape(norm.shape[0], norm.shape[1], -1)).view(norm.shape)
    return x / norm.unsqueeze(2) * norm_bn.unsqueeze(2)


def literal_linear_leaky_relu(block: VNLinearLeakyReLU, x: torch.Tensor) -> torch.Tensor:
    """``VNLinearLeakyReLU.forward`` of the reference code: ``(B, C_in, 3, ...) -> (B, C_out, 3, ...)``."""
    p = literal_linear(x, block.map_to_feat.weight)
    p = literal_batchnorm(block.batchnorm.bn, p)
    d = literal_linear(x, block.map_to_dir.weight)
    dotprod = (p * d).sum(2, keepdim=True)
    mask = (dotprod >= 0).to(p.dtype)
    d_norm_sq = (d * d).sum(2, keepdim=True)
    slope = block.negative_slope
    return slope * p + (1 - slope) * (
        mask * p + (1 - mask) * (p - (dotprod / (d_norm_sq + EPS)) * d)
    )


def literal_max_pool(pool: VNMaxPool, x: torch.Tensor) -> torch.Tensor:
    """``VNMaxPool.forward`` of the reference code: ``(B, C, 3, N, k) -> (B, C, 3, N)``."""
    d = literal_linear(x, pool.map_to_dir.weight)
    dotprod = (x * d).sum(2, keepdim=True)
    idx = dotprod.max(dim=-1, keepdim=False)[1]  # (B, C, 1, N)
    index_tuple = torch.meshgrid(
        [torch.arange(j, device=x.device) for j in x.shape[:-1]], indexing="ij"
    ) + (idx.expand(x.shape[:-1]),)
    return x[index_tuple]


def literal_graph_feature(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``get_graph_feature`` of the reference code without the cross product.

    Parameters
    ----------
    x : (B, C, 3, N) float
    idx : (B, N, k) int64

    Returns
    -------
    (B, 2C, 3, N, k) float
        ``[x_j - x_i; x_i]`` for every edge.
    """
    batch_size, num_dims, _, num_points = x.shape
    k = idx.shape[-1]
    idx_base = torch.arange(0, batch_size, device=x.device).view(-1, 1, 1) * num_points
    idx = (idx + idx_base).view(-1)
    x = x.reshape(batch_size, -1, num_points).transpose(2, 1).contiguous()  # (B, N, 3C)
    feature = x.view(batch_size * num_points, -1)[idx, :]
    feature = feature.view(batch_size, num_points, k, num_dims, 3)
    x = x.view(batch_size, num_points, 1, num_dims, 3).repeat(1, 1, k, 1, 1)
    return torch.cat((feature - x, x), dim=3).permute(0, 3, 4, 1, 2).contiguous()


def literal_invariant(invariant: VNInvariant, x: torch.Tensor) -> torch.Tensor:
    """``VNStdFeature(normalize_frame=False)``: ``(B, C, 3, N) -> (B, C, 3, N)`` invariants."""
    z0 = literal_linear_leaky_relu(invariant.vn1, x)
    z0 = literal_linear_leaky_relu(invariant.vn2, z0)
    z0 = literal_linear(z0, invariant.vn_lin.weight)  # (B, 3 frame vectors, 3, N)
    z0 = z0.transpose(1, 2)
    return torch.einsum("bijm,bjkm->bikm", x, z0)


class LiteralPatchEncoder(PatchEncoder):
    """:class:`PatchEncoder` computed the VN paper's way (edge tensor, per-edge maps).

    Same constructor, parameters and ``state_dict`` as :class:`PatchEncoder`; only
    :meth:`embed_normalized` differs. It inherits ``forward`` and so also the
    eval-mode chunking of the batch, which if anything flatters it in comparisons.
    Use it as a reference, not for work: it is several times slower.
    """

    def __init__(self, config: EncoderConfig | None = None):
        super().__init__(config)

    def embed_normalized(self, x: torch.Tensor) -> torch.Tensor:
        """The pooled invariant features; see :meth:`PatchEncoder.embed_normalized`.

        Parameters
        ----------
        x : (B, N, 3) float
            Normalised patches.

        Returns
        -------
        (B, 12 * fuse_width) float
        """
        batch_size, num_points, _ = x.shape
        k = self.config.k
        feature = x.transpose(1, 2).unsqueeze(1)  # (B, 1, 3, N)
        idx = knn_indices(x, k)
        pooled_layers = []
        # nn.ModuleList is not generic; PatchEncoder fills it with VNEdgeConv layers.
        edge_convs = cast(Iterable[VNEdgeConv], self.edge_convs)
        for layer, conv in enumerate(edge_convs):
            if layer > 0 and self.config.dynamic_knn:
                flat = feature.reshape(batch_size, -1, num_points).transpose(1, 2)
                idx = knn_indices(flat, k)
            edges = literal_graph_feature(feature, idx)
            edges = literal_linear_leaky_relu(conv.conv, edges)
            if conv.pool is None:
                feature = edges.mean(dim=-1)
            else:
                feature = literal_max_pool(conv.pool, edges)
            pooled_layers.append(feature)
        fused = literal_linear_leaky_relu(self.fuse, torch.cat(pooled_layers, dim=1))
        fused_mean = fused.mean(dim=-1, keepdim=True).expand(fused.shape)
        invariant = literal_invariant(self.invariant, torch.cat((fused, fused_mean), 1))
        invariant = invariant.reshape(batch_size, -1, num_points)
        return torch.cat(
            (F.adaptive_max_pool1d(invariant, 1), F.adaptive_avg_pool1d(invariant, 1)), dim=1
        ).view(batch_size, -1)
