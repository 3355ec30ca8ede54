"""The VN edge convolution (fast formulation) and the kNN graph it runs on.

:func:`knn_indices` gives the ``(B, N, k)`` nearest neighbours of every point, the
point itself included, from ``(B, N, D)`` coordinates or flattened vector features.
:class:`VNEdgeConv` maps channels-last features ``(B, N, 3, C_in)`` to
``(B, N, 3, C_out)``: per edge ``[x_j - x_i; x_i]`` -> VN linear -> VN batch norm ->
VN leaky ReLU, then the mean (or a VN max) over the ``k`` neighbours.

The edge map is linear, ``W [x_j - x_i; x_i] = W_1 x_j + (W_2 - W_1) x_i``
(:meth:`VNEdgeConv.split_weights`), so both maps are applied per point (N rows
instead of N k) and only the projected neighbour rows are gathered. The batch norm
and leaky ReLU, which are not linear, run per edge on those gathered values in
cache-sized runs of points (:data:`EDGE_CHUNK_FLOATS`), inside a hand-fused autograd
function with its own backward (once differentiable). Max pooling, and any call
under ``torch.compile``, use a plain autograd formulation instead. The layers come
from :mod:`partsym.nn.vn`; :mod:`partsym.nn.encoder` stacks them and
:mod:`partsym.nn.literal` is the reference formulation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from partsym.nn.vn import (
    EPS,
    VNLinearLeakyReLU,
    VNMaxPool,
    batch_norm_norms,
    component_dot,
    leaky_relu_with_direction,
    vector_norm,
)


def knn_indices(features: torch.Tensor, k: int) -> torch.Tensor:
    """Indices of the k nearest points of every point (itself included).

    Parameters
    ----------
    features : (B, N, D) float
        Point coordinates (D = 3) or flattened vector features (D = 3 C); Euclidean
        distances of either are O(3)-invariant.
    k : int
        Clamped to N.

    Returns
    -------
    (B, N, min(k, N)) int64
        Into axis 1 of ``features``; order within a row is not meaningful.
    """
    k = min(k, features.shape[1])
    squared = (features * features).sum(dim=-1)
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b as one batched GEMM; only the ranking matters.
    distance = torch.baddbmm(
        squared.unsqueeze(2) + squared.unsqueeze(1), features, features.transpose(1, 2), alpha=-2.0
    )
    return distance.topk(k, dim=-1, largest=False, sorted=False).indices


#: Floats per per-edge working tensor in the fused edge convolution (2 MiB of float32):
#: big enough to amortise the per-op overhead, small enough to stay in cache, which on
#: a CPU makes each elementwise pass several times faster than streaming from memory.
EDGE_CHUNK_FLOATS = 2**19


@dataclass
class _EdgeChunk:
    """Per-edge intermediates of :class:`_EdgeConvMean` for a run of centre points."""

    edges: torch.Tensor  # (P, k, 3, W) per-edge linear outputs [features | directions]
    norms: torch.Tensor  # (P, k, C) |f|, smoothed
    normalized: torch.Tensor  # (P, k, C) (|f| - mean) / std
    weights: torch.Tensor  # (P, k, W) [BN(|f|)/|f| | -removed]
    dot: torch.Tensor  # (P, k, C) <f, d>
    scaled_dot: torch.Tensor  # (P, k, C) <BN(|f|)/|f| f, d>
    dir_sq_eps: torch.Tensor  # (P, k, C) |d|^2 + EPS


def _edge_norms(table: torch.Tensor, centre: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """``|f|`` of every edge of a run of points: ``(P, k, C)``."""
    n_points, _, width = centre.shape
    edges = table.index_select(0, rows).view(n_points, -1, 3, width).add_(centre.unsqueeze(1))
    features = edges[..., : width // 2]
    return torch.sqrt(component_dot(features, features) + EPS * EPS)


def _edge_chunk(
    table: torch.Tensor,
    centre: torch.Tensor,
    rows: torch.Tensor,
    mean: torch.Tensor,
    inv_std: torch.Tensor,
    bn_weight: torch.Tensor,
    bn_bias: torch.Tensor,
    negative_slope: float,
) -> _EdgeChunk:
    """Batch norm and leaky-ReLU coefficients of every edge of a run of P centre points.

    ``table`` is (M, 3 W), ``centre`` (P, 3, W), ``rows`` (P k,) rows of ``table``.
    """
    n_points, _, width = centre.shape
    channels = width // 2
    edges = table.index_select(0, rows).view(n_points, -1, 3, width).add_(centre.unsqueeze(1))
    features, direction = edges[..., :channels], edges[..., channels:]
    squared = component_dot(edges, edges)  # (P, k, W): |f|^2 then |d|^2, one pass
    dot = component_dot(features, direction)
    norms = torch.sqrt(squared[..., :channels] + EPS * EPS)
    normalized = (norms - mean) * inv_std
    scale = (normalized * bn_weight + bn_bias) / norms  # VN batch norm: BN(|f|) / |f|
    scaled_dot = scale * dot
    dir_sq_eps = squared[..., channels:] + EPS
    # VN leaky ReLU: remove (1 - slope) of the component along d where <f, d> < 0.
    removed = (1.0 - negative_slope) * torch.clamp(scaled_dot, max=0.0) / dir_sq_eps
    weights = torch.cat([scale, -removed], dim=-1)
    return _EdgeChunk(edges, norms, normalized, weights, dot, scaled_dot, dir_sq_eps)


def _point_runs(n_points: int, k: int, width: int, device: torch.device) -> list[tuple[int, int]]:
    """Split ``n_points`` centre points into runs whose edge tensors hold ~EDGE_CHUNK_FLOATS.

    On a CPU that keeps every pass in cache; a GPU wants few large kernels instead, so
    there all points form one run.
    """
    if device.type != "cpu":
        return [(0, n_points)]
    step = max(1, EDGE_CHUNK_FLOATS // (k * 3 * width))
    return [(start, min(start + step, n_points)) for start in range(0, n_points, step)]


class _EdgeConvMean(torch.autograd.Function):
    """Per-edge VN batch norm + VN leaky ReLU + mean over neighbours, fused by hand.

    The per-edge tensors are never materialised for the whole batch: the centre
    points are processed in runs that fit in cache (:data:`EDGE_CHUNK_FLOATS`), in
    forward and again in backward, which recomputes the gathered edges instead of
    storing them (autograd would store and re-read several full-batch edge tensors
    per step). Training-mode batch norm needs statistics over *all* edges before any
    edge can be normalised, so forward makes one extra, cheaper sweep for the norms'
    mean and variance; in backward the two batch-norm gradient means enter linearly
    and are applied after the single sweep. Once differentiable (no double backward).

    Inputs: ``table (M, 3 W)`` per-point neighbour-side outputs (``M = B N``),
    ``centre (M, 3, W)`` centre-side outputs, ``rows (M k,)`` the neighbour row of
    every edge (centre-major), then the batch-norm state. Output ``(M, 3, C)``.
    """

    @staticmethod
    def forward(
        ctx,
        table: torch.Tensor,
        centre: torch.Tensor,
        rows: torch.Tensor,
        bn_weight: torch.Tensor,
        bn_bias: torch.Tensor,
        running_mean: torch.Tensor | None,
        running_var: torch.Tensor | None,
        use_batch_stats: bool,
        momentum: float,
        bn_eps: float,
        negative_slope: float,
    ) -> torch.Tensor:
        n_points, _, width = centre.shape
        channels = width // 2
        k = rows.numel() // n_points
        runs = _point_runs(n_points, k, width, centre.device)
        if use_batch_stats:
            # Chan et al.'s pairwise combination of per-run mean and M2: no E[x^2] - E[x]^2
            # cancellation.
            count, mean, m2 = 0, torch.zeros_like(bn_weight), torch.zeros_like(bn_weight)
            for start, stop in runs:
                norms = _edge_norms(table, centre[start:stop], rows[start * k : stop * k])
                norms = norms.reshape(-1, channels)
                run_count = norms.shape[0]
                run_var, run_mean = torch.var_mean(norms, dim=0, unbiased=False)
                total = count + run_count
                delta = run_mean - mean
                mean = mean + delta * (run_count / total)
                m2 = m2 + run_var * run_count + delta * delta * (count * run_count / total)
                count = total
            var = m2 / count
            if running_mean is not None and running_var is not None:
                running_mean.mul_(1 - momentum).add_(mean, alpha=momentum)
                unbiased = var * (count / max(count - 1, 1))
                running_var.mul_(1 - momentum).add_(unbiased, alpha=momentum)
        else:
            # The caller asks for batch statistics whenever there are no running ones.
            assert running_mean is not None and running_var is not None
            mean, var = running_mean, running_var
        inv_std = torch.rsqrt(var + bn_eps)
        out = centre.new_empty(n_points, 3, channels)
        for start, stop in runs:
            chunk = _edge_chunk(
                table,
                centre[start:stop],
                rows[start * k : stop * k],
                mean,
                inv_std,
                bn_weight,
                bn_bias,
                negative_slope,
            )
            # mean_j(scale f - removed d) as one weighted sum over the neighbour axis.
            summed = (chunk.edges * chunk.weights.unsqueeze(-2)).sum(dim=1)  # (P, 3, W)
            torch.add(summed[..., :channels], summed[..., channels:], out=out[start:stop])
        out.div_(k)
        ctx.save_for_backward(table, centre, rows, bn_weight, bn_bias, mean, inv_std)
        ctx.use_batch_stats = use_batch_stats
        ctx.negative_slope = negative_slope
        return out

    @staticmethod
    def _scalar_grads(ctx, chunk: _EdgeChunk, grad_edge: torch.Tensor):
        """Gradients w.r.t. the BN scale, <f, d> and |d|^2 of every edge, and d/d y of BN."""
        channels = chunk.norms.shape[-1]
        scale, minus_removed = chunk.weights[..., :channels], chunk.weights[..., channels:]
        projections = component_dot(chunk.edges, grad_edge)  # (P, k, W): <f, g>, <d, g>
        grad_removed = -projections[..., channels:]
        # removed = (1 - s) min(t, 0) / (|d|^2 + EPS) with t = scale <f, d>.
        grad_t = torch.where(
            chunk.scaled_dot < 0, grad_removed * (1.0 - ctx.negative_slope) / chunk.dir_sq_eps, 0.0
        )
        grad_dir_sq = grad_removed * minus_removed / chunk.dir_sq_eps  # -g removed / (|d|^2+EPS)
        grad_scale = projections[..., :channels] + grad_t * chunk.dot
        grad_dot = grad_t * scale
        grad_y = grad_scale / chunk.norms  # scale = y / n
        return grad_scale, grad_dot, grad_dir_sq, grad_y

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):
        table, centre, rows, bn_weight, bn_bias, mean, inv_std = ctx.saved_tensors
        n_points, _, width = centre.shape
        channels = width // 2
        k = rows.numel() // n_points
        runs = _point_runs(n_points, k, width, centre.device)
        # out = 1/k sum_j (scale f - removed d): every edge of i receives grad_out_i / k,
        # for its feature half and its direction half alike.
        grad_edge_all = (grad_out / k).repeat(1, 1, 2)  # (M, 3, W)
        slope = ctx.negative_slope

        def chunk_at(start: int, stop: int) -> _EdgeChunk:
            return _edge_chunk(
                table,
                centre[start:stop],
                rows[start * k : stop * k],
                mean,
                inv_std,
                bn_weight,
                bn_bias,
                slope,
            )

        grad_bn_weight = torch.zeros_like(bn_weight)
        grad_bn_bias = torch.zeros_like(bn_bias)
        grad_table = torch.zeros_like(table)
        grad_centre = torch.empty_like(centre)
        if ctx.use_batch_stats:
            # Training-mode BN adds -inv_std (c1 + normalized c2) to every d/d|f|, with the
            # per-channel means c1 = mean(g_hat), c2 = mean(g_hat normalized) known only
            # after all edges are seen. Its effect on the edges is linear in (c1, c2), so
            # one sweep scatters f/|f| and normalized f/|f| separately and combines at the end
            # instead of a second sweep.
            unit_table = table.new_zeros(2, table.shape[0], 3, channels)
            unit_centre = centre.new_empty(2, n_points, 3, channels)
        for start, stop in runs:
            chunk = chunk_at(start, stop)
            edge_rows = rows[start * k : stop * k]
            grad_edge = grad_edge_all[start:stop].unsqueeze(1)  # (P, 1, 3, W)
            grad_scale, grad_dot, grad_dir_sq, grad_y = _EdgeConvMean._scalar_grads(
                ctx, chunk, grad_edge
            )
            grad_bn_bias += grad_y.sum(dim=(0, 1))
            grad_bn_weight += (grad_y * chunk.normalized).sum(dim=(0, 1))
            scale = chunk.weights[..., :channels]
            grad_norms = grad_y * bn_weight * inv_std - grad_scale * scale / chunk.norms
            grad_sq_f = grad_norms / (2.0 * chunk.norms)  # n = sqrt(|f|^2 + EPS^2)
            # d/df = 2 g_{|f|^2} f + g_{<f,d>} d + scale g;  d/dd = 2 g_{|d|^2} d + g_{<f,d>} f - removed g
            edges = chunk.edges
            own = torch.cat([2.0 * grad_sq_f, 2.0 * grad_dir_sq], dim=-1).unsqueeze(-2)
            crossed = torch.cat([edges[..., channels:], edges[..., :channels]], dim=-1)
            grad_edges = torch.mul(edges, own)
            grad_edges.addcmul_(crossed, grad_dot.repeat(1, 1, 2).unsqueeze(-2))
            grad_edges.addcmul_(grad_edge, chunk.weights.unsqueeze(-2))
            torch.sum(grad_edges, dim=1, out=grad_centre[start:stop])
            grad_table.index_add_(0, edge_rows, grad_edges.view(-1, table.shape[-1]))
            if ctx.use_batch_stats:
                unit = edges[..., :channels] / chunk.norms.unsqueeze(-2)  # (P, k, 3, C)
                for which, term in enumerate((unit, unit * chunk.normalized.unsqueeze(-2))):
                    torch.sum(term, dim=1, out=unit_centre[which, start:stop])
                    unit_table[which].index_add_(0, edge_rows, term.reshape(-1, 3, channels))
        if ctx.use_batch_stats:
            count = rows.numel()
            # g_hat = g_y * gamma; the coefficients of f/|f| and normalized f/|f| in d/df.
            coefficients = (
                -inv_std * bn_weight / count * torch.stack([grad_bn_bias, grad_bn_weight])
            )
            coefficients = coefficients.view(2, 1, 1, channels)
            grad_table.view(-1, 3, width)[..., :channels] += (unit_table * coefficients).sum(dim=0)
            grad_centre[..., :channels] += (unit_centre * coefficients).sum(dim=0)
        return (
            grad_table,
            grad_centre,
            None,
            grad_bn_weight,
            grad_bn_bias,
            None,
            None,
            None,
            None,
            None,
            None,
        )


class VNEdgeConv(nn.Module):
    """One VN edge convolution: [x_j - x_i; x_i] -> VN linear/BN/leaky ReLU -> pool over j.

    Parameters
    ----------
    in_channels, out_channels : int
    negative_slope : float
    pooling : {"mean", "max"}
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        negative_slope: float = 0.2,
        pooling: Literal["mean", "max"] = "mean",
    ):
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.conv = VNLinearLeakyReLU(2 * in_channels, out_channels, negative_slope=negative_slope)
        self.pool = VNMaxPool(out_channels) if pooling == "max" else None

    def split_weights(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-point weights for neighbour and centre, feature and direction maps stacked.

        Returns
        -------
        neighbour : (2 C_out, C_in) float
            ``W_1`` of ``W [x_j - x_i; x_i] = W_1 x_j + (W_2 - W_1) x_i``.
        centre : (2 C_out, C_in) float
            ``W_2 - W_1``.
        """
        c = self.in_channels
        weight = torch.cat([self.conv.map_to_feat.weight, self.conv.map_to_dir.weight], dim=0)
        return weight[:, :c], weight[:, c:] - weight[:, :c]

    def forward(self, x: torch.Tensor, neighbours: torch.Tensor) -> torch.Tensor:
        """Apply the edge convolution.

        Parameters
        ----------
        x : (B, N, 3, C_in) float
        neighbours : (B, N, k) int64
            From :func:`knn_indices`.

        Returns
        -------
        (B, N, 3, C_out) float
        """
        batch, n_points, _, _ = x.shape
        weight_neighbour, weight_centre = self.split_weights()
        width = weight_neighbour.shape[0]
        # Both linear maps per point, one GEMM each, before any gather (N rows, not N k).
        table = F.linear(x, weight_neighbour).reshape(batch * n_points, 3 * width)
        centre = F.linear(x, weight_centre)  # (B, N, 3, W)
        offsets = torch.arange(batch, device=x.device).view(batch, 1, 1) * n_points
        rows = (neighbours + offsets).reshape(-1)
        bn = self.conv.batchnorm.bn
        # Under torch.compile the plain formulation below is traced and fused by the
        # compiler instead; eagerly, the hand-fused function is several times faster.
        if self.pool is None and not torch.compiler.is_compiling():
            use_batch_stats = bn.training or bn.running_mean is None
            momentum = 0.0
            if bn.training and bn.track_running_stats:
                tracked = bn.num_batches_tracked
                assert tracked is not None  # registered with track_running_stats
                tracked.add_(1)
                momentum = 1.0 / float(tracked) if bn.momentum is None else bn.momentum
            out = _EdgeConvMean.apply(
                table,
                centre.reshape(batch * n_points, 3, width),
                rows,
                bn.weight,
                bn.bias,
                bn.running_mean,
                bn.running_var,
                use_batch_stats,
                momentum,
                bn.eps,
                self.conv.negative_slope,
            )
            return out.view(batch, n_points, 3, self.out_channels)
        c_out = self.out_channels
        edges = table.index_select(0, rows).view(batch, n_points, -1, 3, width)
        edges = edges + centre.unsqueeze(2)  # (B, N, k, 3, W): the per-edge linear outputs
        features, direction = edges[..., :c_out], edges[..., c_out:]
        norms = vector_norm(features)
        features = features * (batch_norm_norms(bn, norms) / norms).unsqueeze(-2)
        out = leaky_relu_with_direction(features, direction, self.conv.negative_slope)
        if self.pool is None:
            return out.mean(dim=2)
        return self.pool(out, dim=2)
