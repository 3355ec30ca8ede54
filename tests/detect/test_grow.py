"""Region growing: a small seed region on each of two identical objects grows over them."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.sparse.csgraph import dijkstra

from partsym.detect.grow import grow_regions, growth_field
from partsym.geometry.cloud import sample_shape
from partsym.geometry.geodesic import GeodesicSolver
from partsym.icp.align import icp_distance
from partsym.io.mesh import shape_from_arrays

SHIFT = np.array([2.5, 0.0, 0.0])


@pytest.fixture(scope="module")
def twins(l_bracket):
    first = l_bracket(0.8, 0.5, 0.3, width=0.15)
    second = first.copy()
    second.apply_translation(SHIFT)
    mesh = trimesh.util.concatenate([first, second])
    face_part = np.repeat([0, 1], [len(first.faces), len(second.faces)])
    cloud = sample_shape(
        shape_from_arrays(mesh.vertices, mesh.faces, face_part=face_part), 3000, 1, seed=0
    )
    solver = GeodesicSolver(cloud.points)
    # seed regions: the 300 nearest points of the tip of the long bar, on each copy
    tip = cloud.to_input_units()
    regions = []
    for offset in (np.zeros(3), SHIFT):
        target = np.array([0.8, 0.0, 0.0]) + offset
        centre = int(np.argmin(np.linalg.norm(tip - target, axis=1)))
        regions.append(np.sort(solver.nearest(np.array([centre]), 300).index[0]))
    return cloud, solver, regions


def test_growth_field_matches_dijkstra_reference(twins):
    cloud, solver, regions = twins
    field = growth_field(solver, regions)
    # independent reference: one Dijkstra per region, then the minimum
    per_region = np.stack(
        [
            dijkstra(solver.graph, indices=np.unique(solver.inverse[r]), min_only=True)[
                solver.inverse
            ]
            for r in regions
        ]
    )
    assert np.allclose(field.distance, per_region.min(axis=0))
    assert np.all(field.distance[np.concatenate(regions)] == 0)
    reachable = np.isfinite(field.distance)
    nearer = np.argmin(per_region, axis=0)
    ties = np.isclose(per_region[0], per_region[1])
    assert np.all((field.owner == nearer)[reachable & ~ties])
    # the two copies are separate components: each copy's points go to its own seed
    assert np.array_equal(field.owner, cloud.part)
    assert field.d_geo_max == pytest.approx(field.distance[reachable].max())


def test_seed_regions_grow_over_the_copies_within_the_bound(twins):
    cloud, solver, regions = twins
    growth = grow_regions(solver, regions, steps=40, grow_delta=0.01)
    assert np.nanmax(growth.pairwise) <= 0.01
    for index, (seed, grown) in enumerate(zip(regions, growth.regions, strict=True)):
        assert set(seed) <= set(grown)
        assert np.all(cloud.part[grown] == index)
        assert len(grown) >= 0.8 * np.sum(cloud.part == index)
    # the curve is what it claims: recompute the chosen step's d_ICP independently
    value = icp_distance(cloud.points[growth.regions[0]], cloud.points[growth.regions[1]])
    assert value == pytest.approx(growth.pairwise[0, 1], abs=1e-12)
    assert growth.delta_d == pytest.approx(growth.step / 39 * growth.d_geo_max)
    assert growth.evaluated[0] == 0 and len(growth.evaluated) < 40


def test_growth_stops_where_the_symmetry_breaks(short_and_long_boxes):
    # two boxes of equal cross-section and different lengths: seeds at one end grow
    # until the shorter box ends, then the d_ICP between the regions rises
    cloud, solver, regions = short_and_long_boxes(3000, 400)
    coarse = grow_regions(solver, regions, steps=30, grow_delta=0.01)
    full = grow_regions(solver, regions, steps=30, grow_delta=0.01, search="full")
    assert np.nanmax(coarse.pairwise) <= 0.01 and np.nanmax(full.pairwise) <= 0.01
    # the long box is not covered: growing stopped
    assert len(coarse.regions[1]) < 0.8 * np.sum(cloud.part == 1)
    assert full.curve.max() > 0.01 and len(full.evaluated) == 30
    # coarse-to-fine agrees with the full scan here (the curve rises once)
    assert abs(coarse.step - full.step) <= 1
    common = np.isin(full.evaluated, coarse.evaluated[coarse.complete])
    assert np.allclose(full.curve[common], coarse.curve[coarse.complete], atol=1e-12)
