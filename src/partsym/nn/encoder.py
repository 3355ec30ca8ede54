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

The *fast* formulation never builds the ``(B, 2C, 3, N, k)`` edge tensor the VN
paper does. The edge map is linear in the edge feature,
``W [x_j - x_i; x_i] = W_1 x_j + (W_2 - W_1) x_i``, so both maps are applied per
point (N rows instead of N k) and only the already projected neighbour rows are
gathered; the batch norm and leaky ReLU, which are not linear, still run per edge
on those gathered values, in cache-sized runs of points, with a hand-written
backward (the edge convolution, :mod:`partsym.nn.edgeconv`). VN-Inv's input
``[x; mean(x)]`` is never concatenated either: the mean's share of each linear map
is computed once per patch. Under ``torch.compile`` the edge convolution switches
to a plain autograd formulation that the compiler fuses. :mod:`partsym.nn.literal`
is the paper's formulation of the same function with the same parameters.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from partsym.errors import InputError
from partsym.nn.edgeconv import VNEdgeConv, knn_indices
from partsym.nn.vn import (
    VNInvariant,
    VNLinearLeakyReLU,
)


class PlainConfig:
    """``to_dict`` / ``from_dict`` of a frozen config dataclass, as encoder files store
    it: plain types only (tuples as lists); unknown keys are an error on reading."""

    def to_dict(self) -> dict:
        """Plain types only (lists, numbers, strings): what an encoder file stores."""
        return {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in dataclasses.asdict(self).items()  # type: ignore[call-overload]
        }

    @classmethod
    def from_dict(cls, values: dict):
        """Inverse of :meth:`to_dict`; unknown keys are an error."""
        known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown {cls.__name__} keys: {sorted(unknown)}")
        return cls(**values)


@dataclass(frozen=True)
class EncoderConfig(PlainConfig):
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


def normalize_patches(points: torch.Tensor) -> torch.Tensor:
    """Centre each patch at its mean and scale it into the unit ball (docs/design.md §3).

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


def _model_device_dtype(model: nn.Module) -> tuple[torch.device, torch.dtype]:
    parameter = next(model.parameters())
    return parameter.device, parameter.dtype


def embed(
    patches: np.ndarray | torch.Tensor,
    model: nn.Module,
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
    model : PatchEncoder or DescriptorHead
        Any module mapping ``(B, N, 3)`` tensors to ``(B, d)`` with a
        ``config.out_dim``. Put in eval mode for the call; its previous mode is
        restored afterwards.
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
        # any encoder module has a config with out_dim (nn.Module does not say so)
        return np.zeros((0, cast(Any, model).config.out_dim), dtype=np.float32)
    return np.concatenate(outputs)
