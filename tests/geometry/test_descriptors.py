"""partsym.descriptors: invariances, the Hellinger meaning of cosine, discrimination."""

from __future__ import annotations

import numpy as np
import pytest

from partsym.errors import InputError
from partsym.geometry.descriptors import BLOCK_WEIGHTS, DESCRIPTOR_DIM, describe


def _orthogonal(rng: np.random.Generator, reflect: bool) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if (np.linalg.det(q) < 0) != reflect:
        q[:, 0] = -q[:, 0]
    return q


def _patches(rng: np.random.Generator, n: int = 5, points: int = 256) -> np.ndarray:
    """Anisotropic random clouds (distinct covariance eigenvalues: stable principal axes)."""
    clouds = rng.normal(size=(n, points, 3)) * np.array([1.0, 0.6, 0.3])
    clouds[..., 0] += 0.3 * clouds[..., 1] ** 2  # bent, so not centrally symmetric
    return clouds


def test_shape_dtype_unit_norm():
    out = describe(_patches(np.random.default_rng(0)))
    assert out.shape == (5, DESCRIPTOR_DIM) and out.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-6)
    assert (out >= 0).all()
    assert describe(np.zeros((0, 8, 3))).shape == (0, DESCRIPTOR_DIM)


@pytest.mark.parametrize("reflect", [False, True])
def test_invariant_to_similarity_transforms_and_point_order(reflect):
    rng = np.random.default_rng(1 + reflect)
    patches = _patches(rng)
    reference = describe(patches)
    for _ in range(3):
        q = _orthogonal(rng, reflect)
        scale = rng.uniform(0.01, 100.0)
        shift = rng.normal(size=3) * 10
        order = rng.permutation(patches.shape[1])
        moved = (patches[:, order] @ q.T) * scale + shift
        # float64 arithmetic throughout; the output is float32 (eps 6e-8 at 1).
        np.testing.assert_allclose(describe(moved), reference, atol=2e-6)


def test_cosine_is_the_weighted_mean_squared_hellinger_distance():
    rng = np.random.default_rng(3)
    a, b = describe(_patches(rng, n=2))
    sizes = {"radial": 16, "d2": 24, "axes": 24, "spectrum": 3}
    norm = np.sqrt(sum(w**2 for w in BLOCK_WEIGHTS.values()))
    start, expected, total = 0, 0.0, 0.0
    for name, size in sizes.items():
        weight = BLOCK_WEIGHTS[name]
        block_a = a[start : start + size] * norm / weight
        block_b = b[start : start + size] * norm / weight
        # Recover the probabilities and compute the Bhattacharyya coefficient directly.
        if name == "axes":
            p, q = (block_a * np.sqrt(3)) ** 2, (block_b * np.sqrt(3)) ** 2
            np.testing.assert_allclose(p.reshape(3, 8).sum(axis=1), 1.0, atol=1e-5)
            bc = np.mean(np.sqrt(p * q).reshape(3, 8).sum(axis=1))
        else:
            p, q = block_a**2, block_b**2
            np.testing.assert_allclose(p.sum(), 1.0, atol=1e-5)
            bc = np.sqrt(p * q).sum()
        expected += weight**2 * (1 - bc)
        total += weight**2
        start += size
    assert start == DESCRIPTOR_DIM
    assert 1 - float(a @ b) == pytest.approx(expected / total, abs=1e-5)


def test_discriminates_shapes_better_than_noise():
    rng = np.random.default_rng(4)
    sphere = rng.normal(size=(512, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    plane = np.c_[rng.uniform(-1, 1, size=(512, 2)), np.zeros(512)]
    line = np.c_[rng.uniform(-1, 1, size=(512, 1)), 0.01 * rng.normal(size=(512, 2))]
    jitter = 0.01 * rng.normal(size=(3, 512, 3))
    base = np.stack([sphere, plane, line])
    out = describe(np.concatenate([base, base + jitter]))
    distance = 1 - out @ out.T
    same = np.diag(distance[:3, 3:])
    different = distance[:3, :3][~np.eye(3, dtype=bool)]
    assert same.max() < 0.01 and different.min() > 5 * same.max()


def test_bad_input():
    with pytest.raises(InputError):
        describe(np.zeros((3, 10)))
    with pytest.raises(InputError):
        describe(np.full((1, 10, 3), np.nan))
    with pytest.raises(InputError):
        describe(np.zeros((1, 1, 3)))
