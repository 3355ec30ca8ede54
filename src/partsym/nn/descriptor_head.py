"""A learned metric on the hand-crafted descriptor: the ``descriptor-mlp`` encoder.

:class:`DescriptorHead` maps a patch to ``u + MLP(u)``, where ``u`` is the unit
descriptor of :func:`partsym.geometry.descriptors.describe` (radial, D2, principal-axis
and spectrum distributions; exactly invariant to rotation, reflection, translation,
uniform scale and point order) and the MLP's last layer starts at zero, so the
untrained model *is* the descriptor and training (SymCL or SymML, as for the
VN-DGCNN) learns a correction of its metric. The invariance is the descriptor's,
so it holds whatever the weights.

Why it exists: on the real-mesh set the fast VN-DGCNN, trained on CPU budgets,
stays below the descriptor (docs/training.md); the descriptor's global
distributions (all pairwise distances, distances to the centroid) are what a
small kNN network with mean/max pooling does not learn from ~50 synthetic shapes.
Learning on top of them keeps that information and adds what d_ICP teaches.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from partsym.nn.encoder import PlainConfig

#: ``architecture`` field of an encoder file holding a :class:`DescriptorHead`.
ARCHITECTURE = "descriptor-mlp"


@dataclass(frozen=True)
class DescriptorHeadConfig(PlainConfig):
    """Sizes of a :class:`DescriptorHead`.

    Attributes
    ----------
    hidden_widths : tuple of int
        Hidden widths of the residual MLP (Linear -> LeakyReLU).
    negative_slope : float
        Of every leaky ReLU.
    l2_normalize : bool
        Return unit vectors (cosine distance, which everything downstream uses,
        does not change).
    """

    hidden_widths: tuple[int, ...] = (128, 128)
    negative_slope: float = 0.2
    l2_normalize: bool = True

    def __post_init__(self) -> None:
        if not self.hidden_widths or min(self.hidden_widths) < 1:
            raise ValueError(f"hidden_widths must be positive, got {self.hidden_widths}")
        object.__setattr__(self, "hidden_widths", tuple(int(w) for w in self.hidden_widths))

    @property
    def out_dim(self) -> int:
        """The descriptor's size: the model outputs a corrected descriptor."""
        from partsym.geometry.descriptors import DESCRIPTOR_DIM

        return DESCRIPTOR_DIM


class DescriptorHead(nn.Module):
    """``u + MLP(u)`` on the unit descriptor ``u`` of each patch.

    Parameters
    ----------
    config : DescriptorHeadConfig, optional

    Notes
    -----
    The descriptor is computed in NumPy (no gradient flows to the points: it has
    no parameters); the MLP runs on the input's device. Construction is
    deterministic under ``torch.manual_seed``.
    """

    architecture = ARCHITECTURE

    def __init__(self, config: DescriptorHeadConfig | None = None):
        super().__init__()
        self.config = config = config or DescriptorHeadConfig()
        layers: list[nn.Module] = []
        width = config.out_dim
        for hidden in config.hidden_widths:
            layers += [nn.Linear(width, hidden), nn.LeakyReLU(config.negative_slope)]
            width = hidden
        last = nn.Linear(width, config.out_dim)
        # zero start: the untrained model is the descriptor itself
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.mlp = nn.Sequential(*layers, last)
        #: Provenance read from an encoder file (see :func:`partsym.nn.load_encoder`).
        self.provenance: dict = {}

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Embed patches.

        Parameters
        ----------
        points : (B, N, 3) float
            Raw patch coordinates.

        Returns
        -------
        (B, DESCRIPTOR_DIM) float
        """
        from partsym.geometry.descriptors import describe

        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"expected points of shape (B, N, 3), got {tuple(points.shape)}")
        parameter = next(self.mlp.parameters())
        described = describe(points.detach().cpu().numpy())
        unit = F.normalize(
            torch.from_numpy(described).to(parameter.device, parameter.dtype), dim=-1
        )
        z = unit + self.mlp(unit)
        return F.normalize(z, dim=-1) if self.config.l2_normalize else z
