"""The compiled Procrustes step and the scheduling pieces of partsym.icp.kernels."""

from __future__ import annotations

import numpy as np
import pytest

from partsym.icp import kernels


def _svd_factor(matrix: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(matrix)
    return u @ vt


@pytest.mark.parametrize("seed", range(20))
def test_orthogonal_factor_matches_the_svd(seed):
    rng = np.random.default_rng(seed)
    matrix = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-3, 1)
    if seed % 2:
        matrix[:, 0] *= -1  # a reflection's cross-covariance: det < 0
    factor = kernels.orthogonal_factor(matrix)
    np.testing.assert_allclose(factor, _svd_factor(matrix), atol=1e-12)
    np.testing.assert_allclose(factor @ factor.T, np.eye(3), atol=1e-13)
    assert np.sign(np.linalg.det(factor)) == np.sign(np.linalg.det(matrix))


@pytest.mark.parametrize("condition", [1e2, 1e5, 1e9, np.inf])
def test_orthogonal_factor_of_ill_conditioned_matrices(condition):
    """Near-singular (a flat patch) and singular cross-covariances stay orthogonal."""
    rng = np.random.default_rng(3)
    q1, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q2, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    smallest = 0.0 if np.isinf(condition) else 1.0 / condition
    matrix = q1 @ np.diag([1.0, 0.5, smallest]) @ q2.T
    factor = kernels.orthogonal_factor(matrix)
    np.testing.assert_allclose(factor @ factor.T, np.eye(3), atol=1e-12)
    # the factor is unique up to the last singular direction's sign once that
    # direction's singular value is 0; it always maximises trace(factor.T @ matrix)
    best = np.trace(_svd_factor(matrix).T @ matrix)
    assert np.trace(factor.T @ matrix) == pytest.approx(best, abs=1e-12)
    if condition <= 1e5:
        np.testing.assert_allclose(factor, _svd_factor(matrix), atol=1e-9)


def test_orthogonal_factor_breaks_rank_two_ties_towards_the_rotation():
    """Two flat patches: rotation and reflection through the plane fit equally."""
    rng = np.random.default_rng(5)
    q1, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q2, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    for flip in (1.0, -1.0):
        # the same rank-2 matrix, with bases whose SVD factor has det +1 or -1
        left = q1 @ np.diag([1.0, 1.0, flip])
        matrix = left @ np.diag([1.0, 0.3, 0.0]) @ q2.T
        factor = kernels.orthogonal_factor(matrix)
        assert np.linalg.det(factor) == pytest.approx(1.0)
        np.testing.assert_allclose(factor @ factor.T, np.eye(3), atol=1e-12)
        best = np.trace(_svd_factor(matrix).T @ matrix)
        assert np.trace(factor.T @ matrix) == pytest.approx(best, abs=1e-12)
