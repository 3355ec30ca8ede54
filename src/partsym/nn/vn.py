"""Vector-Neuron layers (Deng et al. 2021), O(3)-equivariant, in a channels-last layout.

A Vector-Neuron feature is a list of C vectors in R^3 per point. This module stores
it **channels-last**: ``x : (*, 3, C)``, any leading axes (batch, points,
neighbours), axis -2 the three spatial components, axis -1 the channels. The VN
paper's layout is ``(B, C, 3, N, ...)``; :mod:`partsym.nn.literal` keeps that one
as the reference. Channels-last makes every VN linear map one contiguous GEMM
(``x @ W.T`` with ``M = prod(leading) * 3`` rows) and lets a neighbour gather move
whole ``3 * C`` rows.

Points are row vectors and a transform acts as ``X -> X @ Q`` for an orthogonal
``Q`` (rotation or reflection). In a channels-last feature each column is one
vector, so the same transform acts as ``x -> Q.T @ x`` on axis -2
(:func:`transform_features`). Every layer here satisfies ``f(Q.T @ x) = Q.T @ f(x)``
for all orthogonal ``Q`` (det +1 *and* -1), because it only ever

* mixes channels linearly (commutes with a map acting on axis -2),
* rescales a vector by a function of norms and inner products (both invariant).

No layer uses cross products, which flip sign under a reflection.
:class:`VNInvariant` turns an equivariant feature into an O(3)-invariant one by
projecting it onto three *learned equivariant* vectors, not onto a Gram-Schmidt +
cross-product frame (that frame would be only SO(3)-equivariant).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

#: Guards divisions by a norm or a squared norm (same value as the VN reference code).
EPS = 1e-6


def transform_features(x: torch.Tensor, transform: torch.Tensor) -> torch.Tensor:
    """Apply the point transform ``X -> X @ transform`` to every vector of a feature.

    Parameters
    ----------
    x : (*, 3, C) float
        Channels-last vector features.
    transform : (3, 3) float
        Usually orthogonal.

    Returns
    -------
    (*, 3, C) float
        ``transform.T @ x`` on axis -2.
    """
    return torch.einsum("ji,...jc->...ic", transform.to(x), x)


def component_dot(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Inner product of corresponding vectors: ``(*, 3, C), (*, 3, C) -> (*, C)``.

    ``y`` may also be ``(*, 3, 1)`` (one vector for all channels). Written as three
    strided products accumulated with ``addcmul_``: PyTorch's generic reduction over a
    size-3 inner axis (``(x * y).sum(-2)``, ``linalg.vector_norm``) is several times
    slower on CPU, and no full-size product is ever written. ``unbind`` keeps
    autograd's backward to one stack instead of three zero-filled full-size tensors.
    """
    x0, x1, x2 = x.unbind(dim=-2)
    y0, y1, y2 = y.unbind(dim=-2)
    return (x0 * y0).addcmul_(x1, y1).addcmul_(x2, y2)


def vector_norm(x: torch.Tensor) -> torch.Tensor:
    """Length of every vector, smoothed at zero so that its gradient stays finite.

    Parameters
    ----------
    x : (*, 3, C) float

    Returns
    -------
    (*, C) float
        ``sqrt(|x|^2 + EPS^2)``.
    """
    # torch.linalg.vector_norm over a size-3 axis is an order of magnitude slower on CPU.
    return torch.sqrt(component_dot(x, x) + EPS * EPS)


def leaky_relu_with_direction(
    x: torch.Tensor, direction: torch.Tensor, negative_slope: float
) -> torch.Tensor:
    """VN leaky ReLU of ``x`` against given (equivariant) directions.

    Where ``<x, d> >= 0`` the vector passes; otherwise a fraction
    ``1 - negative_slope`` of its component along ``d`` is removed. The VN paper's
    ``s x + (1 - s) (m x + (1 - m) (x - <x, d> / |d|^2 d))`` with ``m = [<x, d> >= 0]``
    equals ``x - (1 - s) min(<x, d>, 0) / (|d|^2 + EPS) d``, which this computes.

    Parameters
    ----------
    x : (*, 3, C) float
    direction : (*, 3, C) or (*, 3, 1) float
        One direction per channel, or one shared by all channels.
    negative_slope : float

    Returns
    -------
    (*, 3, C) float
    """
    dot = component_dot(x, direction).unsqueeze(-2)
    dir_sq = component_dot(direction, direction).unsqueeze(-2)
    coefficient = torch.clamp(dot, max=0.0) / (dir_sq + EPS)
    return x - (1.0 - negative_slope) * coefficient * direction


class VNLinear(nn.Module):
    """Channel-mixing linear map, no bias (a bias would break equivariance).

    Parameters
    ----------
    in_channels, out_channels : int
    """

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.map_to_feat = nn.Linear(in_channels, out_channels, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x : (*, 3, C_in) float -> (*, 3, C_out) float``."""
        return F.linear(x, self.map_to_feat.weight)


class VNLeakyReLU(nn.Module):
    """VN leaky ReLU with a learned direction per channel (or one shared direction).

    Parameters
    ----------
    channels : int
    share_nonlinearity : bool
        One direction for all channels instead of one per channel.
    negative_slope : float
    """

    def __init__(
        self, channels: int, share_nonlinearity: bool = False, negative_slope: float = 0.2
    ):
        super().__init__()
        self.map_to_dir = nn.Linear(channels, 1 if share_nonlinearity else channels, bias=False)
        self.negative_slope = negative_slope

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x : (*, 3, C) float -> (*, 3, C) float``."""
        direction = F.linear(x, self.map_to_dir.weight)
        return leaky_relu_with_direction(x, direction, self.negative_slope)


def batch_norm_norms(bn: nn.BatchNorm1d, norms: torch.Tensor) -> torch.Tensor:
    """Batch-normalise vector lengths, one statistic per channel over all leading axes.

    Parameters
    ----------
    bn : nn.BatchNorm1d
        Its ``num_features`` is the channel count.
    norms : (*, C) float

    Returns
    -------
    (*, C) float
    """
    return bn(norms.reshape(-1, norms.shape[-1])).view(norms.shape)


class VNBatchNorm(nn.Module):
    """Batch norm of the vector lengths; directions are kept: ``x * BN(|x|) / |x|``.

    Statistics run over every leading axis (batch, points, neighbours), per channel,
    like the VN paper's BatchNorm1d/2d over ``(B, N[, k])``.

    Parameters
    ----------
    channels : int
    """

    def __init__(self, channels: int):
        super().__init__()
        self.bn = nn.BatchNorm1d(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x : (*, 3, C) float -> (*, 3, C) float``."""
        norms = vector_norm(x)
        return x * (batch_norm_norms(self.bn, norms) / norms).unsqueeze(-2)


class VNLinearLeakyReLU(nn.Module):
    """VN linear -> VN batch norm -> VN leaky ReLU (the VN paper's basic block).

    As in the VN reference code, the leaky-ReLU direction is a second linear map of
    the block's *input*, not of the normalised output.

    Parameters
    ----------
    in_channels, out_channels : int
    share_nonlinearity : bool
        One learned direction for all output channels.
    negative_slope : float
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        share_nonlinearity: bool = False,
        negative_slope: float = 0.2,
    ):
        super().__init__()
        self.in_channels = in_channels
        self.out_channels = out_channels
        self.negative_slope = negative_slope
        self.map_to_feat = nn.Linear(in_channels, out_channels, bias=False)
        self.batchnorm = VNBatchNorm(out_channels)
        self.map_to_dir = nn.Linear(
            in_channels, 1 if share_nonlinearity else out_channels, bias=False
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x : (*, 3, C_in) float -> (*, 3, C_out) float``."""
        features = self.batchnorm(F.linear(x, self.map_to_feat.weight))
        direction = F.linear(x, self.map_to_dir.weight)
        return leaky_relu_with_direction(features, direction, self.negative_slope)

    def forward_with_shared(self, x: torch.Tensor, shared: torch.Tensor) -> torch.Tensor:
        """The block applied to ``[x, shared]`` (channels concatenated), without the concat.

        ``W @ [x; s] = W_x @ x + W_s @ s``; when ``shared`` is one feature broadcast to
        every point (e.g. the mean over points), ``W_s @ s`` is computed once per patch
        instead of once per point, which halves the block's cost.

        Parameters
        ----------
        x : (B, N, 3, C_x) float
        shared : (B, 1, 3, C_in - C_x) float
            Broadcast over the points.

        Returns
        -------
        (B, N, 3, C_out) float
            Equal to ``self(torch.cat([x, shared.expand_as(...)], -1))``.
        """
        c_x = x.shape[-1]
        weight_feat, weight_dir = self.map_to_feat.weight, self.map_to_dir.weight
        features = F.linear(x, weight_feat[:, :c_x]) + F.linear(shared, weight_feat[:, c_x:])
        direction = F.linear(x, weight_dir[:, :c_x]) + F.linear(shared, weight_dir[:, c_x:])
        features = self.batchnorm(features)
        return leaky_relu_with_direction(features, direction, self.negative_slope)


class VNMaxPool(nn.Module):
    """Per channel, keep the element whose vector has the largest projection on a learned direction.

    Parameters
    ----------
    channels : int
    """

    def __init__(self, channels: int):
        super().__init__()
        self.map_to_dir = nn.Linear(channels, channels, bias=False)

    def forward(self, x: torch.Tensor, dim: int) -> torch.Tensor:
        """Pool over axis ``dim`` (a leading axis, not -2 or -1).

        Parameters
        ----------
        x : (*, P, *, 3, C) float
        dim : int
            The axis of size ``P`` to pool over.

        Returns
        -------
        (*, *, 3, C) float
            Axis ``dim`` removed.
        """
        dim = dim % x.dim()
        if dim >= x.dim() - 2:
            raise ValueError("VNMaxPool pools over a leading axis, not the vector or channel axis")
        direction = F.linear(x, self.map_to_dir.weight)
        dot = component_dot(x, direction).unsqueeze(-2)  # (*, P, *, 1, C), O(3)-invariant
        best = dot.argmax(dim=dim, keepdim=True)
        index_shape = list(x.shape)
        index_shape[dim] = 1
        return x.gather(dim, best.expand(index_shape)).squeeze(dim)


def vn_mean_pool(x: torch.Tensor, dim: int) -> torch.Tensor:
    """Mean over a leading axis: ``x : (*, P, *, 3, C) -> (*, *, 3, C)`` (equivariant)."""
    return x.mean(dim=dim)


class VNInvariant(nn.Module):
    """VN-Inv: an O(3)-invariant feature from an equivariant one.

    Two VN blocks and a linear map predict, per point, three equivariant vectors
    ``V = [v_1 v_2 v_3] : (*, 3, 3)``; the output is ``V.T @ x``, the inner products
    ``<v_k, x_c>``. Under ``x -> Q.T x`` (so ``V -> Q.T V``) it becomes
    ``V.T Q Q.T x = V.T x`` for every orthogonal ``Q``, reflections included: the
    frame is *not* orthonormalised and no cross product completes it (the VN paper's
    ``normalize_frame=False``).

    Parameters
    ----------
    in_channels : int
        The frame network narrows to ``in_channels // 2`` then ``in_channels // 4``
        channels, as in the VN paper's ``VNStdFeature``.
    negative_slope : float
    """

    def __init__(self, in_channels: int, negative_slope: float = 0.2):
        super().__init__()
        if in_channels < 4:
            raise ValueError(f"VNInvariant needs at least 4 input channels, got {in_channels}")
        self.vn1 = VNLinearLeakyReLU(in_channels, in_channels // 2, negative_slope=negative_slope)
        self.vn2 = VNLinearLeakyReLU(
            in_channels // 2, in_channels // 4, negative_slope=negative_slope
        )
        self.vn_lin = nn.Linear(in_channels // 4, 3, bias=False)

    def frame(self, x: torch.Tensor) -> torch.Tensor:
        """The three learned equivariant vectors, ``x : (*, 3, C) -> (*, 3, 3)`` (columns)."""
        return F.linear(self.vn2(self.vn1(x)), self.vn_lin.weight)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x : (*, 3, C) float -> (*, 3, C) float``: entry ``[k, c]`` is ``<v_k, x_c>``."""
        return self.frame(x).transpose(-1, -2) @ x

    def forward_with_shared(self, x: torch.Tensor, shared: torch.Tensor) -> torch.Tensor:
        """The layer applied to ``[x, shared]`` without materialising the concatenation.

        Parameters
        ----------
        x : (B, N, 3, C_x) float
        shared : (B, 1, 3, C_s) float
            One feature per patch (e.g. the mean over points), broadcast to every point.

        Returns
        -------
        (B, N, 3, C_x + C_s) float
            Equal to ``self(torch.cat([x, shared.expand(...)], -1))``.
        """
        frame = F.linear(self.vn2(self.vn1.forward_with_shared(x, shared)), self.vn_lin.weight)
        frame_t = frame.transpose(-1, -2)
        return torch.cat([frame_t @ x, frame_t @ shared], dim=-1)
