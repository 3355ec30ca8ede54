"""Vector-Neuron layers: O(3) equivariance (rotations and reflections) and invariance.

Everything runs in float64 so that equivariance holds to ~1e-12; the tolerance
ATOL = 1e-9 leaves room for accumulation over a few hundred terms.
"""

from __future__ import annotations

import pytest
import torch

from partsym.nn.edgeconv import VNEdgeConv, knn_indices
from partsym.nn.vn import (
    VNBatchNorm,
    VNInvariant,
    VNLeakyReLU,
    VNLinear,
    VNLinearLeakyReLU,
    VNMaxPool,
    component_dot,
    leaky_relu_with_direction,
    transform_features,
    vector_norm,
    vn_mean_pool,
)

ATOL = 1e-9

# Small tensors: torch on one thread for the whole module (the conftest fixture).
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def random_orthogonal(generator: torch.Generator, determinant: int) -> torch.Tensor:
    """A random (3, 3) orthogonal matrix with the given determinant (+1 or -1), float64."""
    q, r = torch.linalg.qr(torch.randn(3, 3, generator=generator, dtype=torch.float64))
    q = q * torch.sign(torch.diagonal(r))  # Haar-distributed
    if torch.det(q) * determinant < 0:
        q[:, 0] = -q[:, 0]
    return q


@pytest.fixture
def generator() -> torch.Generator:
    return torch.Generator().manual_seed(7)


@pytest.fixture(params=[1, -1], ids=["rotation", "reflection"])
def transform(request, generator) -> torch.Tensor:
    return random_orthogonal(generator, request.param)


def features(generator: torch.Generator, *shape: int) -> torch.Tensor:
    return torch.randn(*shape, generator=generator, dtype=torch.float64)


def with_random_running_stats(
    module: torch.nn.Module, generator: torch.Generator
) -> torch.nn.Module:
    """Eval mode with non-trivial batch-norm running statistics and affine parameters."""
    for bn in module.modules():
        if isinstance(bn, torch.nn.BatchNorm1d):
            channels = bn.num_features
            bn.running_mean.copy_(torch.rand(channels, generator=generator, dtype=torch.float64))
            bn.running_var.copy_(
                0.5 + torch.rand(channels, generator=generator, dtype=torch.float64)
            )
            with torch.no_grad():
                bn.weight.copy_(
                    0.5 + torch.rand(channels, generator=generator, dtype=torch.float64)
                )
                bn.bias.copy_(torch.randn(channels, generator=generator, dtype=torch.float64))
    return module.eval()


def assert_equivariant(layer, x: torch.Tensor, transform: torch.Tensor) -> None:
    expected = transform_features(layer(x), transform)
    actual = layer(transform_features(x, transform))
    torch.testing.assert_close(actual, expected, atol=ATOL, rtol=0)


def test_transform_features_matches_point_transform(generator, transform):
    points = features(generator, 10, 3)
    as_feature = points.T.unsqueeze(0)  # (1, 3, 10): ten channels of one "point"
    moved = transform_features(as_feature, transform)[0].T
    torch.testing.assert_close(moved, points @ transform)


def test_component_dot_and_norm(generator):
    x, y = features(generator, 4, 5, 3, 6), features(generator, 4, 5, 3, 6)
    torch.testing.assert_close(component_dot(x, y), (x * y).sum(dim=-2))
    torch.testing.assert_close(component_dot(x, y[..., :1]), (x * y[..., :1]).sum(dim=-2))
    torch.testing.assert_close(
        vector_norm(x), torch.linalg.vector_norm(x, dim=-2), atol=1e-9, rtol=0
    )
    zero = torch.zeros(1, 3, 2, dtype=torch.float64, requires_grad=True)
    vector_norm(zero).sum().backward()
    assert torch.isfinite(zero.grad).all()  # smoothed at zero: no 0/0 in the gradient


def test_leaky_relu_matches_vn_paper_formula(generator):
    x, d = features(generator, 50, 3, 8), features(generator, 50, 3, 8)
    slope = 0.2
    dot = (x * d).sum(-2, keepdim=True)
    mask = (dot >= 0).to(x.dtype)
    d_sq = (d * d).sum(-2, keepdim=True)
    paper = slope * x + (1 - slope) * (mask * x + (1 - mask) * (x - dot / (d_sq + 1e-6) * d))
    torch.testing.assert_close(leaky_relu_with_direction(x, d, slope), paper, atol=1e-12, rtol=0)


def test_vn_linear_equivariant(generator, transform):
    torch.manual_seed(0)
    assert_equivariant(VNLinear(6, 4).double(), features(generator, 2, 9, 3, 6), transform)


@pytest.mark.parametrize("shared", [False, True])
def test_vn_leaky_relu_equivariant(generator, transform, shared):
    torch.manual_seed(0)
    layer = VNLeakyReLU(5, share_nonlinearity=shared).double()
    assert_equivariant(layer, features(generator, 2, 9, 3, 5), transform)


@pytest.mark.parametrize("training", [True, False], ids=["batch-stats", "eval"])
def test_vn_batch_norm_equivariant(generator, transform, training):
    torch.manual_seed(0)
    layer = with_random_running_stats(VNBatchNorm(5).double(), generator).train(training)
    assert_equivariant(layer, features(generator, 3, 9, 3, 5), transform)


@pytest.mark.parametrize("training", [True, False], ids=["batch-stats", "eval"])
@pytest.mark.parametrize("shared", [False, True])
def test_vn_linear_leaky_relu_equivariant(generator, transform, training, shared):
    torch.manual_seed(0)
    block = VNLinearLeakyReLU(6, 4, share_nonlinearity=shared).double()
    block = with_random_running_stats(block, generator).train(training)
    assert_equivariant(block, features(generator, 3, 9, 3, 6), transform)


def test_forward_with_shared_equals_concatenation(generator):
    torch.manual_seed(0)
    block = with_random_running_stats(VNLinearLeakyReLU(10, 4).double(), generator)
    invariant = with_random_running_stats(VNInvariant(10).double(), generator)
    x, shared = features(generator, 2, 9, 3, 6), features(generator, 2, 1, 3, 4)
    concatenated = torch.cat([x, shared.expand(2, 9, 3, 4)], dim=-1)
    torch.testing.assert_close(block.forward_with_shared(x, shared), block(concatenated))
    torch.testing.assert_close(invariant.forward_with_shared(x, shared), invariant(concatenated))


def test_vn_max_pool_equivariant_and_selects_inputs(generator, transform):
    torch.manual_seed(0)
    pool = VNMaxPool(4).double()
    x = features(generator, 2, 7, 5, 3, 4)
    for dim in (1, 2):
        assert_equivariant(lambda t, dim=dim: pool(t, dim=dim), x, transform)
    pooled = pool(x, dim=2)  # (2, 7, 3, 4): each vector is one of the 5 candidates
    distances = (x - pooled.unsqueeze(2)).abs().amax(dim=-2).amin(dim=2)
    assert distances.max() == 0
    with pytest.raises(ValueError, match="leading axis"):
        pool(x, dim=-2)


def test_vn_mean_pool_equivariant(generator, transform):
    assert_equivariant(lambda t: vn_mean_pool(t, dim=1), features(generator, 2, 7, 3, 4), transform)


@pytest.mark.parametrize("training", [True, False], ids=["batch-stats", "eval"])
def test_vn_invariant_is_o3_invariant(generator, transform, training):
    torch.manual_seed(0)
    layer = with_random_running_stats(VNInvariant(8).double(), generator).train(training)
    x = features(generator, 3, 9, 3, 8)
    torch.testing.assert_close(layer(transform_features(x, transform)), layer(x), atol=ATOL, rtol=0)
    # The frame itself is equivariant, and not orthonormalised (no cross product).
    assert_equivariant(layer.frame, x, transform)


def test_cross_product_frame_would_not_be_reflection_invariant(generator):
    """Why VNInvariant avoids Gram-Schmidt + cross product: that frame flips under a reflection."""
    u, v = features(generator, 3), features(generator, 3)
    reflection = random_orthogonal(generator, -1)
    cross = torch.linalg.cross(u, v)
    cross_of_reflected = torch.linalg.cross(u @ reflection, v @ reflection)
    torch.testing.assert_close(cross_of_reflected, -(cross @ reflection))


@pytest.mark.parametrize("pooling", ["mean", "max"])
@pytest.mark.parametrize("training", [True, False], ids=["batch-stats", "eval"])
def test_edge_conv_equivariant(generator, transform, pooling, training):
    torch.manual_seed(0)
    conv = with_random_running_stats(VNEdgeConv(3, 5, pooling=pooling).double(), generator)
    conv.train(training)
    points = features(generator, 2, 40, 3)
    x = features(generator, 2, 40, 3, 3)
    neighbours = knn_indices(points, 8)
    # The graph comes from distances, so it is the same for the transformed points.
    assert torch.equal(
        knn_indices(points @ transform, 8).sort(dim=-1).values, neighbours.sort(dim=-1).values
    )
    expected = transform_features(conv(x, neighbours), transform)
    actual = conv(transform_features(x, transform), neighbours)
    torch.testing.assert_close(actual, expected, atol=ATOL, rtol=0)
