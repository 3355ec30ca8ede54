"""The d_ICP separation check of the synthetic generator."""

from __future__ import annotations

import numpy as np
import pytest

from partsym.datasets.meshes import box, rotation
from partsym.datasets.separation import (
    SeparationLimits,
    SeparationReport,
    check_separation,
    cross_section_scaling,
    elongation,
    normalized_moments,
    sample_surface,
    spanned_pairs,
    violations,
)


def test_cross_section_scaling_keeps_the_length_of_a_rod():
    rod = box((0.04, 0.6, 0.04), (0.1, 0.3, -0.2), edge=0.01).transformed(rotation("z", 0.4))
    ratio, _, _ = elongation(rod)
    thinner = rod.transformed(cross_section_scaling(rod, 0.5))
    new_ratio, centroid, axes = elongation(thinner)
    # Not exactly half: the end faces shrink too, which shifts the surface moments.
    assert new_ratio == pytest.approx(0.5 * ratio, rel=0.05)
    # The long axis and the centroid stay put: the rod still meets what it met.
    extent = lambda mesh: np.ptp(mesh.vertices @ axes[:, 0])  # noqa: E731
    assert extent(thinner) == pytest.approx(extent(rod), rel=1e-9)
    assert np.allclose(centroid, elongation(rod)[1], atol=1e-12)


def test_samples_and_moments_are_scale_free():
    rng = np.random.default_rng(0)
    plank = box((1.0, 0.2, 0.05), edge=0.01)
    points = sample_surface(plank, 2000, rng)
    assert points.shape == (2000, 3)
    assert np.all(np.abs(points) <= np.array([0.5, 0.1, 0.025]) + 1e-12)
    assert np.allclose(normalized_moments(points), normalized_moments(7.0 * points + 3.0))


def test_violations_use_the_near_miss_bound():
    limits = SeparationLimits(within=0.004, between=0.006, near_miss=0.005)
    between = np.array([[0.0, 0.0055, 0.02], [0.0055, 0.0, 0.003], [0.02, 0.003, 0.0]])
    spanned = spanned_pairs(3, [[0, 1]])
    assert spanned[0, 1] and spanned[1, 0] and not spanned[0, 2]
    assert violations(between, spanned, limits) == [(1, 2)]
    assert violations(between, np.zeros((3, 3), bool), limits) == [(1, 2), (0, 1)]
    report = SeparationReport(np.array([0.001]), between, spanned)
    assert "representatives 1 and 2" in check_separation(report, limits)
    report = SeparationReport(np.array([0.0045]), between, spanned)
    assert "copies of group 0" in check_separation(report, limits)
