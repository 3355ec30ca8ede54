"""VN-DGCNN patch encoder: a 512-point patch -> an O(3), translation and scale invariant z.

Architecture (see docs/encoder.md for the diagram and the measured speed)::

    points (B, N, 3) -> normalise (mean 0, max norm 1)
      -> kNN graph (k neighbours, self included)
      -> L edge convolutions: per edge [x_j - x_i ; x_i] -> VN linear -> VN batch norm
         -> VN leaky ReLU -> mean (or VN max) over the k neighbours
      -> concat of the L outputs -> VN linear/BN/leaky ReLU ("fuse", shared direction)
      -> [fused ; mean over points] -> VN-Inv (3 learned equivariant vectors, inner products)
      -> max and mean over points -> MLP -> z (B, out_dim), L2-normalised by default

Every layer up to VN-Inv is O(3)-equivariant and VN-Inv is O(3)-invariant
(:mod:`partsym.nn.vn`); the kNN graph depends on distances only; the normalisation
removes translation and uniform scale. So ``z`` is invariant to all four by
construction, not by training.

The *fast* formulation here never builds the ``(B, 2C, 3, N, k)`` edge tensor the
VN paper does. The edge map is linear in the edge feature,
``W [x_j - x_i; x_i] = W_1 x_j + (W_2 - W_1) x_i``, so both maps are applied per
point (N rows instead of N k) and only the already projected neighbour rows are
gathered; the batch norm and leaky ReLU, which are not linear, still run per edge
on those gathered values, in cache-sized runs of points, with a hand-written
backward (:class:`_EdgeConvMean`). VN-Inv's input ``[x; mean(x)]`` is never
concatenated either: the mean's share of each linear map is computed once per
patch. Under ``torch.compile`` the edge convolution switches to a plain autograd
formulation that the compiler fuses. :mod:`partsym.nn.literal` is the paper's
formulation of the same function with the same parameters.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

import partsym
from partsym.errors import InputError
from partsym.nn.vn import (
    EPS,
    VNInvariant,
    VNLinearLeakyReLU,
    VNMaxPool,
    batch_norm_norms,
    component_dot,
    leaky_relu_with_direction,
    vector_norm,
)


@dataclass(frozen=True)
class EncoderConfig:
    """Sizes and choices of a :class:`PatchEncoder`.

    Attributes
    ----------
    edge_widths : tuple of int
        Output channels (3-vectors each) of the edge convolutions, in order.
    k : int
        Neighbours per point, the point itself included (as in DGCNN). Clamped to
        the number of points.
    dynamic_knn : bool
        Recompute the kNN graph from each edge convolution's input features
        (DGCNN/VN-DGCNN); ``False`` reuses the graph of the input coordinates in
        every layer, which saves one N x N distance matrix and top-k per layer.
    fuse_width : int
        Channels of the VN block after concatenating the edge outputs.
    head_widths : tuple of int
        Hidden widths of the MLP after pooling (Linear -> BatchNorm1d -> LeakyReLU).
    out_dim : int
        Size of ``z``.
    negative_slope : float
        Of every (VN) leaky ReLU.
    neighbour_pooling : {"mean", "max"}
        Mean (VN-DGCNN default) or VN max pooling over the k neighbours.
    l2_normalize : bool
        Return ``z / |z|``. Downstream only uses cosine similarity, which this
        leaves unchanged, and unit vectors make cosine a plain dot product.
    dropout : float
        Dropout after every hidden head layer (0 disables it).
    inference_chunk : int
        In eval mode the batch is processed this many patches at a time. Eval-mode
        batch norm treats patches independently, so the result is identical; it
        bounds the memory of the per-point tensors (``embed`` passes 256 patches)
        and keeps them in cache.
    """

    edge_widths: tuple[int, ...] = (16, 16, 32)
    k: int = 20
    dynamic_knn: bool = False
    fuse_width: int = 64
    head_widths: tuple[int, ...] = (128,)
    out_dim: int = 32
    negative_slope: float = 0.2
    neighbour_pooling: Literal["mean", "max"] = "mean"
    l2_normalize: bool = True
    dropout: float = 0.0
    inference_chunk: int = 8

    def __post_init__(self) -> None:
        if not self.edge_widths or min(self.edge_widths) < 1:
            raise ValueError(f"edge_widths must be positive, got {self.edge_widths}")
        if self.k < 1:
            raise ValueError(f"k must be >= 1, got {self.k}")
        if self.fuse_width < 2:
            raise ValueError(f"fuse_width must be >= 2, got {self.fuse_width}")
        if self.neighbour_pooling not in ("mean", "max"):
            raise ValueError(
                f"neighbour_pooling must be 'mean' or 'max', got {self.neighbour_pooling!r}"
            )
        if self.inference_chunk < 1:
            raise ValueError(f"inference_chunk must be >= 1, got {self.inference_chunk}")
        # A config read back from a .pt file carries lists; keep it hashable and comparable.
        object.__setattr__(self, "edge_widths", tuple(int(w) for w in self.edge_widths))
        object.__setattr__(self, "head_widths", tuple(int(w) for w in self.head_widths))

    @classmethod
    def paper(cls) -> EncoderConfig:
        """The VN-DGCNN of Deng et al. (2021) with a 32-d output, as SymCL uses it.

        Edge widths 64//3, 64//3, 128//3, 256//3, dynamic kNN (k = 20), fuse
        width 1024//3, head 512 -> 256 -> 32. The cross-product edge channel of the
        VN code's first layer is left out (it would break reflection invariance).
        """
        return cls(
            edge_widths=(21, 21, 42, 85),
            k=20,
            dynamic_knn=True,
            fuse_width=341,
            head_widths=(512, 256),
        )

    def to_dict(self) -> dict:
        """Plain types only (lists, numbers, strings): what an encoder file stores."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in dataclasses.asdict(self).items()
        }

    @classmethod
    def from_dict(cls, values: dict) -> EncoderConfig:
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown encoder config keys: {sorted(unknown)}")
        return cls(**values)


def normalize_patches(points: torch.Tensor) -> torch.Tensor:
    """Centre each patch at its mean and scale it into the unit ball (DESIGN §3).

    Parameters
    ----------
    points : (B, N, 3) float

    Returns
    -------
    (B, N, 3) float
        ``(points - mean) / max_norm``; a patch whose points all coincide is only
        centred (its scale is taken as 1), like :func:`partsym.sampling.normalize`.
    """
    centred = points - points.mean(dim=1, keepdim=True)
    scale = (centred * centred).sum(dim=-1).amax(dim=1).sqrt()
    scale = torch.where(scale > 0, scale, torch.ones_like(scale))
    return centred / scale[:, None, None]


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
    def backward(ctx, grad_out: torch.Tensor):  # type: ignore[override]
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
                bn.num_batches_tracked.add_(1)
                momentum = (
                    1.0 / float(bn.num_batches_tracked) if bn.momentum is None else bn.momentum
                )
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


class PatchEncoder(nn.Module):
    """VN-DGCNN patch encoder (fast formulation).

    Parameters
    ----------
    config : EncoderConfig, optional
        Defaults to ``EncoderConfig()`` (the fast default; ``EncoderConfig.paper()``
        is the paper's network).

    Notes
    -----
    Construction is deterministic under ``torch.manual_seed``. The module is
    device-agnostic: ``.to("cuda")`` moves it, and every index tensor is created on
    the input's device. :class:`partsym.nn.literal.LiteralPatchEncoder` has the
    same parameters (``state_dict`` keys and shapes) and computes the same function.
    """

    def __init__(self, config: EncoderConfig | None = None):
        super().__init__()
        self.config = config = config or EncoderConfig()
        slope = config.negative_slope
        widths_in = (1, *config.edge_widths[:-1])  # the first layer sees the coordinates
        self.edge_convs = nn.ModuleList(
            VNEdgeConv(c_in, c_out, slope, config.neighbour_pooling)
            for c_in, c_out in zip(widths_in, config.edge_widths, strict=True)
        )
        self.fuse = VNLinearLeakyReLU(
            sum(config.edge_widths),
            config.fuse_width,
            share_nonlinearity=True,
            negative_slope=slope,
        )
        # VN-Inv sees [fused, mean of fused over points].
        self.invariant = VNInvariant(2 * config.fuse_width, negative_slope=slope)
        head: list[nn.Module] = []
        width = 2 * 3 * (2 * config.fuse_width)  # max and mean of (3 x 2F) invariants
        for hidden in config.head_widths:
            head += [nn.Linear(width, hidden), nn.BatchNorm1d(hidden), nn.LeakyReLU(slope)]
            if config.dropout > 0:
                head.append(nn.Dropout(config.dropout))
            width = hidden
        head.append(nn.Linear(width, config.out_dim))
        self.head = nn.Sequential(*head)
        #: Provenance read from an encoder file (see :func:`partsym.nn.load_encoder`).
        self.provenance: dict = {}

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Embed patches.

        Parameters
        ----------
        points : (B, N, 3) float
            Raw patch coordinates; normalised here (mean 0, max norm 1).

        Returns
        -------
        (B, out_dim) float
            Unit vectors when ``config.l2_normalize``.
        """
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"expected points of shape (B, N, 3), got {tuple(points.shape)}")
        x = normalize_patches(points)
        chunk = self.config.inference_chunk
        if self.training or x.shape[0] <= chunk:
            return self._finish(self.embed_normalized(x))
        return self._finish(torch.cat([self.embed_normalized(part) for part in x.split(chunk)]))

    def _finish(self, pooled: torch.Tensor) -> torch.Tensor:
        z = self.head(pooled)
        return F.normalize(z, dim=-1) if self.config.l2_normalize else z

    def embed_normalized(self, x: torch.Tensor) -> torch.Tensor:
        """Everything up to the MLP: the pooled O(3)-invariant features.

        Parameters
        ----------
        x : (B, N, 3) float
            Normalised patches.

        Returns
        -------
        (B, 12 * fuse_width) float
            Max then mean over points of the VN-Inv features, flattened channel-major
            (index ``c * 3 + k``) like the VN reference code.
        """
        batch = x.shape[0]
        k = self.config.k
        feature = x.unsqueeze(-1)  # (B, N, 3, 1): the coordinates are one vector channel
        neighbours = knn_indices(x, k)
        outputs = []
        for layer, conv in enumerate(self.edge_convs):
            if layer > 0 and self.config.dynamic_knn:
                neighbours = knn_indices(feature.reshape(batch, feature.shape[1], -1), k)
            feature = conv(feature, neighbours)
            outputs.append(feature)
        fused = self.fuse(torch.cat(outputs, dim=-1))  # (B, N, 3, F)
        invariant = self.invariant.forward_with_shared(fused, fused.mean(dim=1, keepdim=True))
        pooled = torch.cat([invariant.amax(dim=1), invariant.mean(dim=1)], dim=-1)  # (B, 3, 4F)
        # Channel-major flattening of each pooled half, to match (B, C, 3) of the VN code.
        halves = pooled.split(invariant.shape[-1], dim=-1)
        return torch.cat([half.transpose(1, 2).reshape(batch, -1) for half in halves], dim=-1)


# ---------------------------------------------------------------------------------------
# Using an encoder: batched embedding, files, shipped weights.
# ---------------------------------------------------------------------------------------

#: ``format`` field of an encoder file; bump FILE_VERSION when the layout changes.
FILE_FORMAT = "partsym.encoder"
FILE_VERSION = 1


def _model_device_dtype(model: nn.Module) -> tuple[torch.device, torch.dtype]:
    parameter = next(model.parameters())
    return parameter.device, parameter.dtype


def embed(
    patches: np.ndarray | torch.Tensor,
    model: PatchEncoder,
    *,
    batch_size: int = 256,
    device: str | torch.device | None = None,
) -> np.ndarray:
    """Embed many patches, batched, without gradients, in eval mode.

    Parameters
    ----------
    patches : (n, N, 3) float array or tensor
        Raw patch coordinates (N = 512 for the paper's patches); each is normalised
        inside the model.
    model : PatchEncoder
        Put in eval mode for the call; its previous mode is restored afterwards.
    batch_size : int
        Patches per forward pass (the model further splits a batch into
        ``config.inference_chunk`` chunks).
    device : str or torch.device, optional
        Where to run; the model is moved there (in place). Default: the model's device.

    Returns
    -------
    (n, out_dim) float32 ndarray

    Raises
    ------
    partsym.errors.InputError
        On a wrong shape or non-finite coordinates.
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if isinstance(patches, torch.Tensor):
        patches = patches.detach().cpu().numpy()
    patches = np.asarray(patches)
    if patches.ndim != 3 or patches.shape[-1] != 3 or patches.shape[1] == 0:
        raise InputError(None, f"patches must have shape (n, N, 3) with N > 0, got {patches.shape}")
    if not np.issubdtype(patches.dtype, np.number) or not np.isfinite(patches).all():
        raise InputError(None, "patches contain non-finite or non-numeric coordinates")
    if device is not None:
        model.to(device)
    run_device, dtype = _model_device_dtype(model)
    was_training = model.training
    model.eval()
    outputs = []
    try:
        with torch.no_grad():
            for start in range(0, len(patches), batch_size):
                batch = torch.as_tensor(patches[start : start + batch_size]).to(run_device, dtype)
                outputs.append(model(batch).float().cpu().numpy())
    finally:
        model.train(was_training)
    if not outputs:
        return np.zeros((0, model.config.out_dim), dtype=np.float32)
    return np.concatenate(outputs)


def save_encoder(model: PatchEncoder, path: str | os.PathLike, *, extra: dict) -> Path:
    """Write an encoder file: config, ``state_dict`` and provenance, atomically.

    Parameters
    ----------
    model : PatchEncoder
        Fast or literal formulation (their ``state_dict`` is the same), or a
        ``torch.compile`` wrapper of one.
    path : str or os.PathLike
        Destination, conventionally ``*.pt``; parent folders are created.
    extra : dict
        Provenance: the training config, the data fingerprint, anything JSON-like
        (str, numbers, bool, None, lists, dicts). Stored as given.

    Returns
    -------
    Path
        ``path``.
    """
    try:
        json.dumps(extra)
    except (TypeError, ValueError) as error:
        raise ValueError(f"extra must be JSON-serialisable: {error}") from None
    # A torch.compile wrapper prefixes every state_dict key with "_orig_mod.".
    model = getattr(model, "_orig_mod", model)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FILE_FORMAT,
        "format_version": FILE_VERSION,
        "config": model.config.to_dict(),
        "state_dict": {key: value.detach().cpu() for key, value in model.state_dict().items()},
        "extra": extra,
        "partsym_version": partsym.__version__,
        "torch_version": str(torch.__version__),
    }
    # Write beside the target, then rename: a reader never sees a half-written file.
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        torch.save(payload, temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path


def shipped_weights_path(name: str) -> Path:
    """Where the shipped weights called ``name`` live: ``partsym/weights/{name}.pt``."""
    return Path(str(importlib.resources.files("partsym"))) / "weights" / f"{name}.pt"


def _resolve_encoder_path(path_or_name: str | os.PathLike) -> Path:
    path = Path(path_or_name)
    if path.is_file():
        return path
    text = os.fspath(path_or_name)
    is_name = path.suffix == "" and "/" not in text and os.sep not in text
    if is_name:
        shipped = shipped_weights_path(text)
        if shipped.is_file():
            return shipped
        raise InputError(
            shipped,
            f"no shipped encoder weights named {text!r} (this file is missing; train an "
            "encoder and save it with partsym.nn.save_encoder, or pass the path of a .pt file)",
        )
    raise InputError(path, "encoder file not found")


def load_encoder(
    path_or_name: str | os.PathLike, *, device: str | torch.device | None = None
) -> PatchEncoder:
    """Read an encoder file written by :func:`save_encoder`, or shipped weights by name.

    Parameters
    ----------
    path_or_name : str or os.PathLike
        A ``.pt`` path, or the name of shipped weights (e.g. ``"pretrained-symcl"``,
        looked up as ``partsym/weights/pretrained-symcl.pt``).
    device : str or torch.device, optional
        Default CPU.

    Returns
    -------
    PatchEncoder
        The fast formulation, in eval mode, with ``provenance`` set to
        ``{"extra": ..., "partsym_version": ..., "torch_version": ..., "source": path}``.

    Raises
    ------
    partsym.errors.InputError
        The file (or named weights) is missing or is not an encoder file.
    """
    path = _resolve_encoder_path(path_or_name)
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several unrelated types for a bad file
        raise InputError(
            path, f"not a readable encoder file ({error.__class__.__name__}: {error})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT:
        raise InputError(path, f"not a partsym encoder file (no format {FILE_FORMAT!r})")
    if payload.get("format_version") != FILE_VERSION:
        raise InputError(
            path, f"encoder file version {payload.get('format_version')} is not {FILE_VERSION}"
        )
    try:
        model = PatchEncoder(EncoderConfig.from_dict(payload["config"]))
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        raise InputError(path, f"encoder file does not match its config: {error}") from None
    model.provenance = {
        "extra": payload.get("extra", {}),
        "partsym_version": payload.get("partsym_version"),
        "torch_version": payload.get("torch_version"),
        "source": str(path),
    }
    return model.to(device or "cpu").eval()
