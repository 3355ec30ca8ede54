"""partsym.detect.components: separate pieces that are copies, at any scale, as hypotheses.

References are constructed: surface samples of meshes placed by known maps, so the
components and which of them are copies are known exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from partsym.detect.components import COMPONENT_CLUSTER, component_hypotheses, point_components
from partsym.geometry.geodesic import GeodesicSolver


def _piece(mesh: trimesh.Trimesh, n: int, *, scale: float = 1.0, shift=(0.0, 0.0, 0.0),
           seed: int = 0) -> np.ndarray:  # fmt: skip
    points, _ = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    return np.asarray(points) * scale + np.asarray(shift)


def _solver(*pieces: np.ndarray) -> tuple[GeodesicSolver, list[np.ndarray]]:
    """A solver on the pieces side by side, and each piece's cloud indices."""
    points = np.concatenate(pieces).astype(np.float32)
    starts = np.cumsum([0] + [len(p) for p in pieces])
    return GeodesicSolver(points), [
        np.arange(a, b) for a, b in zip(starts[:-1], starts[1:], strict=True)
    ]


# An asymmetric part (an L of two boxes) and a different one (a cylinder).
ELL = trimesh.util.concatenate(
    [
        trimesh.creation.box((1.0, 0.3, 0.2)),
        trimesh.creation.box((0.3, 0.8, 0.2)).apply_translation((0.35, 0.55, 0)),
    ]
)
ROD = trimesh.creation.cylinder(radius=0.15, height=1.4, sections=32)


def test_components_of_the_cloud_are_the_pieces():
    solver, pieces = _solver(_piece(ELL, 1500), _piece(ROD, 1500, shift=(3, 0, 0)))
    labels = point_components(solver)
    assert len(np.unique(labels)) == 2
    for piece in pieces:
        assert len(np.unique(labels[piece])) == 1


@pytest.mark.parametrize("scale", [1.6, 2.0])
def test_copies_at_another_scale_are_one_hypothesis(scale):
    # a copy 1.6 or 2 times larger (2.56 or 4 times the area, so its patches never
    # match the small one's at fixed point counts), and a rod that is no copy
    small = _piece(ELL, 1200, seed=1)
    large = _piece(ELL, int(1200 * scale**2), scale=scale, shift=(3, 0, 0), seed=2)
    rod = _piece(ROD, 1500, shift=(0, 4, 0), seed=3)
    solver, pieces = _solver(small, large, rod)
    (hypothesis,) = component_hypotheses(solver, min_points=512, delta_sim=0.005, seed=0)
    assert hypothesis.clusters == [COMPONENT_CLUSTER]
    assert len(hypothesis.regions) == 2
    for region, piece in zip(hypothesis.regions, pieces[:2], strict=True):
        np.testing.assert_array_equal(region, piece)


def test_pieces_that_differ_give_no_hypothesis():
    solver, _ = _solver(_piece(ELL, 1500), _piece(ROD, 1500, shift=(3, 0, 0)))
    assert component_hypotheses(solver, min_points=512, delta_sim=0.005) == []


def test_one_piece_and_small_pieces_give_none():
    solver, _ = _solver(_piece(ELL, 3000))
    assert component_hypotheses(solver, min_points=512, delta_sim=0.005) == []
    # two copies, but each below the smallest patch size: their patches find them whole
    solver, _ = _solver(_piece(ELL, 400), _piece(ELL, 400, shift=(3, 0, 0)))
    assert component_hypotheses(solver, min_points=512, delta_sim=0.005) == []


def test_deterministic_for_a_seed():
    solver, _ = _solver(_piece(ELL, 1200), _piece(ELL, 1200, scale=1.3, shift=(3, 0, 0), seed=4),
                        _piece(ELL, 1200, shift=(0, 3, 0), seed=5))  # fmt: skip
    first = component_hypotheses(solver, min_points=512, delta_sim=0.005, seed=7)
    again = component_hypotheses(solver, min_points=512, delta_sim=0.005, seed=7)
    assert len(first) == 1 and len(first[0].regions) == 3
    for a, b in zip(first[0].regions, again[0].regions, strict=True):
        np.testing.assert_array_equal(a, b)


def test_small_copies_are_found_by_their_mesh_pieces():
    # four copies of the L (rotated, reflected, scaled) and a rod, 300-400 cloud
    # points each: below the smallest patch size, and too sparse for their cloud
    # points to pass d_ICP; their pieces' subdivision samples do
    from scipy.spatial.transform import Rotation

    from partsym.geometry.pieces import PieceSampler

    meshes = []
    for i, (scale, flip) in enumerate([(1.0, 1), (1.0, -1), (0.7, 1), (1.3, 1)]):
        matrix = np.eye(4)
        matrix[:3, :3] = scale * Rotation.random(random_state=i).as_matrix() @ np.diag([1, 1, flip])
        matrix[:3, 3] = (3.0 * i, 0.0, 0.0)
        meshes.append(ELL.copy().apply_transform(matrix))
    meshes.append(ROD.copy().apply_translation((0, 4, 0)))
    mesh = trimesh.util.concatenate(meshes)
    points, face = trimesh.sample.sample_surface(mesh, 1800, seed=0)
    solver = GeodesicSolver(np.asarray(points, dtype=np.float32))
    assert component_hypotheses(solver, min_points=512, delta_sim=0.005) == []
    sampler = PieceSampler(mesh.vertices, mesh.faces, face)
    (hypothesis,) = component_hypotheses(solver, min_points=512, delta_sim=0.005, sampler=sampler)
    # the four Ls (each two pieces of the mesh: two overlapping boxes), not the rod
    copies = {frozenset(np.flatnonzero(sampler.point_piece // 2 == i).tolist()) for i in range(4)}
    assert {frozenset(region.tolist()) for region in hypothesis.regions} == copies
