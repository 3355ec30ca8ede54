"""Consistent growth (``grow_method: consistent``), joined regions and selection on a
cube whose true answer is known: the six faces under the cube's rotations."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from partsym.detect.grow import consistent_points, grow_regions
from partsym.detect.merge import apply_affine
from partsym.detect.regions import Hypothesis, join_overlapping_regions
from partsym.detect.select import select_symmetries
from partsym.geometry.cloud import sample_shape
from partsym.geometry.geodesic import GeodesicSolver
from partsym.io.mesh import shape_from_arrays

#: Face axes of the cube: +x, -x, +y, -y, +z, -z.
AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


def _rotation_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A cube rotation taking axis ``a`` onto axis ``b`` (both in AXES)."""
    if np.allclose(a, b):
        return np.eye(3)
    if np.allclose(a, -b):  # half turn about an axis perpendicular to a
        other = AXES[np.argmin(np.abs(AXES @ a))]
        return 2.0 * np.outer(other, other) - np.eye(3)
    axis = np.cross(a, b)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + k + k @ k  # quarter turn (|axis| = 1, a . b = 0)


@pytest.fixture(scope="module")
def cube():
    mesh = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).subdivide().subdivide()
    cloud = sample_shape(shape_from_arrays(mesh.vertices, mesh.faces), 6000, 1, seed=0)
    points = cloud.points.astype(np.float64)
    # which face each point lies on, from its input-unit coordinates
    face = np.argmax(cloud.to_input_units() @ AXES.T, axis=1)
    solver = GeodesicSolver(cloud.points)
    return cloud, points, face, solver


def _seeds(points, solver, directions, size=120):
    centre = points.mean(axis=0)
    radius = np.abs(points - centre).max()
    regions = []
    for direction in directions:
        target = centre + radius * direction
        nearest = int(np.argmin(np.linalg.norm(points - target, axis=1)))
        regions.append(np.sort(solver.nearest(np.array([nearest]), size).index[0]))
    return regions


def _transforms(points, directions):
    """Cube rotations about the cloud's centre taking direction 0 onto each direction."""
    centre = points.mean(axis=0)
    out = []
    for direction in directions:
        rotation = _rotation_onto(directions[0], direction)
        m = np.eye(4)
        m[:3, :3] = rotation
        m[:3, 3] = centre - rotation @ centre
        out.append(m)
    return np.stack(out)


def test_face_seeds_grow_to_the_whole_faces(cube):
    cloud, points, face, solver = cube
    regions = _seeds(points, solver, AXES)
    transforms = _transforms(points, AXES)
    # slightly wrong transforms (0.5 degrees, as the seeds' ICP gives): refined back
    tilt = np.eye(4)
    angle = np.deg2rad(0.5)
    tilt[:3, :3] = [
        [np.cos(angle), -np.sin(angle), 0],
        [np.sin(angle), np.cos(angle), 0],
        [0, 0, 1],
    ]
    noisy = transforms.copy()
    noisy[1:] = noisy[1:] @ tilt
    growth = grow_regions(solver, regions, steps=20, method="consistent", transforms=noisy)
    assert growth.method == "consistent" and growth.step == 19
    assert list(growth.evaluated) == [19]  # the last step passed: nothing else evaluated
    assert np.nanmax(growth.pairwise) <= 0.01
    for index, region in enumerate(growth.regions):
        on_face = face[region] == index
        # inside its face, but for a rim of up to 3 spacings (the fill's tolerance)
        assert on_face.mean() >= 0.9, index
        assert on_face.sum() >= 0.9 * np.sum(face == index), index  # covers it
    union = np.concatenate(growth.regions)
    assert len(union) == len(np.unique(union))  # disjoint
    # the refined maps are the cube's rotations again, to within a sample spacing
    # over face 0: a face's turn about its normal shows only at its rim, so its
    # samples fix the maps no better than that (symmetric ICP of two exact faces of
    # 2700 points each stops 0.9 degrees off)
    spacing = float(np.median(cKDTree(points).query(points, k=2)[0][:, 1]))
    face_0 = points[face == 0]
    for refined, exact in zip(growth.transforms[1:], transforms[1:], strict=True):
        apart = np.linalg.norm(apply_affine(refined, face_0) - apply_affine(exact, face_0), axis=1)
        assert apart.max() < spacing


def test_growth_stops_where_an_image_falls_off_the_shape(short_and_long_boxes):
    # seeds at one end of two boxes of one cross-section: the translation maps the
    # short box into the long one, not the rest of the long one
    cloud, solver, regions = short_and_long_boxes(4000, 200)
    points = cloud.to_input_units()
    shift = np.eye(4)
    shift[:3, 3] = np.array([0.0, 1.0, 0.0]) / cloud.scale  # in the normalised frame
    label, _ = consistent_points(solver, regions, np.stack([np.eye(4), shift]))
    grown = [np.flatnonzero(label == k) for k in (0, 1)]
    x = points[:, 0]
    assert np.all(cloud.part[grown[0]] == 0) and np.all(cloud.part[grown[1]] == 1)
    assert len(grown[0]) >= 0.9 * np.sum(cloud.part == 0)  # the whole short box
    # the long box's region ends where the short box does (x = 0.6), within a spacing or two
    assert x[grown[1]].max() < 0.7
    assert 0.8 < len(grown[1]) / len(grown[0]) < 1.25


def test_overlapping_regions_of_a_hypothesis_join():
    a, b, c = np.arange(0, 100), np.arange(60, 90), np.arange(200, 300)
    joined = join_overlapping_regions(
        Hypothesis([3], [a, c, b], [np.array([0]), np.array([1]), np.array([2])]), 0.5
    )
    assert [r.tolist() for r in joined.regions] == [a.tolist(), c.tolist()]
    assert joined.patch_rows[0].tolist() == [0, 2] and joined.clusters == [3]
    untouched = Hypothesis([1], [a, c])
    assert join_overlapping_regions(untouched, 0.5) is untouched


def test_region_overlap_and_iou_count_the_common_points():
    from partsym.detect.regions import region_iou, region_overlap

    rng = np.random.default_rng(4)
    for _ in range(300):
        a = np.unique(rng.integers(0, rng.integers(1, 400), rng.integers(0, 120)))
        b = np.unique(rng.integers(0, 400, rng.integers(0, 120)))
        common = np.intersect1d(a, b).size
        assert region_overlap(a, b) == common / max(1, min(a.size, b.size))
        assert region_iou(a, b) == common / max(1, a.size + b.size - common)


class _Grown:
    """What select_symmetries reads of a Symmetry."""

    def __init__(self, regions, growth):
        self.regions, self.growth, self.alignments = regions, growth, []


def test_selection_keeps_the_faces_and_leaves_out_the_edge_cells(cube):
    cloud, points, face, solver = cube
    faces = grow_regions(
        solver, _seeds(points, solver, AXES), steps=20, method="consistent",
        transforms=_transforms(points, AXES),
    )  # fmt: skip
    # the twelve edge midpoints and the rotations of the cube between them
    edges = np.array([a + b for i, a in enumerate(AXES) for b in AXES[i + 1 :] if abs(a @ b) < 0.5])
    edges /= np.linalg.norm(edges, axis=1, keepdims=True)
    rotations = []
    for target in edges:
        found = None
        for r in _all_cube_rotations():
            if np.allclose(r @ edges[0], target):
                found = r
                break
        rotations.append(found)
    centre = points.mean(axis=0)
    edge_transforms = np.stack([_affine(r, centre) for r in rotations])
    edge_seeds = _seeds(points, solver, edges * np.sqrt(2), size=80)  # at the edge midpoints
    cells = grow_regions(
        solver, edge_seeds, steps=20, method="consistent", transforms=edge_transforms
    )
    # the edge cells tile the cube, each across the two faces of its edge
    assert len(np.concatenate(cells.regions)) >= 0.9 * len(points)
    for cell in cells.regions:
        shares = np.sort(np.bincount(face[cell], minlength=6))[::-1] / len(cell)
        assert shares[0] < 0.7 and shares[:2].sum() > 0.9
    kept, explained = select_symmetries(
        cloud.points,
        cloud.normals,
        [_Grown(edge_seeds, cells), _Grown(_seeds(points, solver, AXES), faces)],
    )
    assert explained == 1 and len(kept) == 1 and len(kept[0].regions) == 6
    # two separate objects' symmetries are both kept
    left = _Grown([faces.regions[0], faces.regions[1]], None)
    right = _Grown([faces.regions[2], faces.regions[3]], None)
    kept, explained = select_symmetries(cloud.points, cloud.normals, [left, right])
    assert explained == 0 and len(kept) == 2


def test_touching_copies_short_of_the_shape_are_one_parts_pieces_and_rank_last(cube):
    from scipy.spatial import cKDTree

    from partsym.detect.select import BOUNDARY_NEIGHBOURS, part_halves

    cloud, points, face, _ = cube
    _, neighbours = cKDTree(points).query(points, BOUNDARY_NEIGHBOURS + 1)
    spacing = float(np.median(np.linalg.norm(points[neighbours[:, 1]] - points, axis=1)))

    def label(faces):
        out = np.full(len(points), -1)
        for k, f in enumerate(faces):
            out[face == f] = k
        return out

    # +x and +y meet along an edge; +z and -z are apart; all six faces are the cube
    assert part_halves(label([0, 2]), neighbours, points, spacing)
    assert not part_halves(label([4, 5]), neighbours, points, spacing)
    assert not part_halves(label(range(6)), neighbours, points, spacing)
    adjacent = _Grown([np.flatnonzero(face == 0), np.flatnonzero(face == 2)], None)
    opposite = _Grown([np.flatnonzero(face == 4), np.flatnonzero(face == 5)], None)
    kept, explained = select_symmetries(cloud.points, cloud.normals, [adjacent, opposite])
    assert explained == 0 and kept == [opposite, adjacent]


@pytest.mark.parametrize("cells_first", [False, True])
def test_edge_cells_whose_maps_include_the_faces_do_not_replace_them(cube, cells_first):
    """The twelve edge cells (each half of two faces) under the cube's rotations: finer
    copies whose maps include the faces' maps. They cut across the faces, so they are
    another tiling, not the faces' parts: the faces are reported, whatever the order
    (``partsym detect`` on an 8-vertex cube OBJ at sampling seed 1 reported the cells)."""
    from types import SimpleNamespace

    cloud, points, face, solver = cube
    coordinates = cloud.to_input_units()
    edges = np.array([a + b for i, a in enumerate(AXES) for b in AXES[i + 1 :] if abs(a @ b) < 0.5])
    cell = np.argmax(coordinates @ edges.T, axis=1)  # the nearest edge's cell
    rotations = [next(r for r in _all_cube_rotations() if np.allclose(r @ edges[0], e)) for e in edges]
    # two rotations carry cell 0 onto a cell (one after the half-turn about edge 0,
    # the cell's own symmetry), and a detection gets either: here the map between the
    # two cells with most points on face 0 does not keep that face, as detected
    half_turn = np.outer(edges[0], edges[0]) / (edges[0] @ edges[0]) * 2.0 - np.eye(3)
    second = np.argsort(-np.bincount(cell[face == 0], minlength=12), kind="stable")[1]
    maps = [r @ half_turn if k == second else r for k, r in enumerate(rotations)]
    centre = points.mean(axis=0)
    descriptions = [
        (face, _transforms(points, AXES)),
        (cell, np.stack([_affine(m, centre) for m in maps])),
    ]
    if cells_first:
        descriptions.reverse()
    symmetries = []
    for label, maps in descriptions:
        regions = [np.flatnonzero(label == k) for k in range(len(maps))]
        symmetries.append(SimpleNamespace(
            regions=regions, alignments=[], growth=SimpleNamespace(regions=regions, transforms=maps)
        ))  # fmt: skip
    kept, explained = select_symmetries(cloud.points, cloud.normals, symmetries)
    assert explained == 1 and len(kept) == 1 and len(kept[0].regions) == 6


def _affine(rotation, centre):
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = centre - rotation @ centre
    return m


def _all_cube_rotations():
    from itertools import permutations, product

    for perm in permutations(range(3)):
        for signs in product((1, -1), repeat=3):
            r = np.zeros((3, 3))
            for row, (column, sign) in enumerate(zip(perm, signs, strict=True)):
                r[row, column] = sign
            if np.linalg.det(r) > 0:
                yield r


# ------------------------------------------------------------------------- orbits
@pytest.fixture(scope="module")
def gear_cloud():
    from partsym.datasets.known import gear

    case = gear(teeth=8, cell=0.08)
    cloud = sample_shape(case.shape, 8000, 1, seed=0)
    expected = case.symmetries[0]
    piece = expected.labels[cloud.face]
    # the transforms in the cloud's normalised frame: x_n = (x - centre) / scale
    to_cloud = np.eye(4)
    to_cloud[:3, :3] /= cloud.scale
    to_cloud[:3, 3] = -cloud.centre / cloud.scale
    transforms = [to_cloud @ m @ np.linalg.inv(to_cloud) for m in expected.transforms]
    return cloud, piece, transforms


def test_a_missing_tooth_is_completed_from_the_composed_rotations(gear_cloud):
    from partsym.detect.detector import Symmetry
    from partsym.detect.merge import complete_orbits, composed_alignment
    from partsym.detect.regions import region_iou

    cloud, piece, transforms = gear_cloud
    points = cloud.points.astype(np.float64)
    teeth = [np.flatnonzero(piece == j) for j in range(8)]
    found = [0, 1, 2, 3, 4, 6, 7]  # tooth 5 was not clustered
    regions = [teeth[j] for j in found]
    alignments = [
        composed_alignment(points, regions[0], regions[k], transforms[j])
        for k, j in enumerate(found[1:], start=1)
    ]
    pairwise = np.zeros((7, 7))
    symmetry = Symmetry(regions=regions, pairwise=pairwise, alignments=alignments, clusters=[0])
    (completed,), added = complete_orbits(points, [symmetry], delta_sim=0.005)
    assert added == 1 and len(completed.regions) == 8
    assert region_iou(completed.regions[7], teeth[5]) >= 0.8
    # its transform is the rotation onto tooth 5, and its d_ICP to region 0 is recorded
    carried = completed.alignments[6].apply(points[teeth[0]])
    exact = points[teeth[0]] @ transforms[5][:3, :3].T + transforms[5][:3, 3]
    assert np.abs(carried - exact).max() < 0.02
    assert completed.pairwise[0, 7] == pytest.approx(completed.alignments[6].distance)
    assert np.isnan(completed.pairwise[1, 7])
    # a complete symmetry gains nothing (every composition lands on an existing tooth)
    (same,), none = complete_orbits(points, [completed], delta_sim=0.005)
    assert none == 0 and same is completed
    # symmetries complete in forked workers alike, in order
    both, added_both = complete_orbits(points, [symmetry, completed], delta_sim=0.005, n_jobs=2)
    assert added_both == 1 and len(both[0].regions) == 8 and len(both[1].regions) == 8
    for parallel in both:
        for region, alone in zip(parallel.regions, completed.regions, strict=True):
            np.testing.assert_array_equal(region, alone)


def _turn(degrees: float) -> np.ndarray:
    m = np.eye(4)
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    m[:2, :2] = [[c, -s], [s, c]]
    return m


@pytest.mark.parametrize("order", [(0, 1, 2), (2, 1, 0), (1, 2, 0), (2, 0, 1)])
def test_selection_reports_a_gears_teeth_not_half_teeth_or_quarters(order):
    """One surface, three descriptions: 16 half-teeth (its mirror planes), 8 teeth,
    4 quarters cut through a tooth. The teeth are reported, whatever the order, and
    although the quarters cover the most (they rank first: the others leave the bore
    and the inner body out) and cut across the teeth."""
    from types import SimpleNamespace

    from partsym.datasets.known import gear

    mesh = gear().mesh
    points, face = trimesh.sample.sample_surface(mesh, 8000, seed=0)
    normals = np.asarray(mesh.face_normals[face])
    angle = np.degrees(np.arctan2(points[:, 1], points[:, 0]))  # tooth k centred at 45 k
    tooth = np.round(angle / 45.0).astype(int) % 8
    offset = angle - 45.0 * np.round(angle / 45.0)  # from the tooth's centre line
    half = 2 * tooth + (offset > 0)
    quarter = np.floor(np.mod(angle, 360.0) / 90.0).astype(int)  # cuts teeth 0, 2, 4, 6
    mirror = np.diag([1.0, -1.0, 1.0, 1.0])  # swaps the halves of tooth 0
    # half 0 is (-22.5, 0) of tooth 0: onto 2k by a turn, onto 2k + 1 by mirror and turn
    half_maps = np.stack([_turn(45 * (k // 2)) @ (mirror if k % 2 else np.eye(4)) for k in range(16)])
    descriptions = [
        (half, half_maps),
        (tooth, np.stack([_turn(45 * k) for k in range(8)])),
        (quarter, np.stack([_turn(90 * k) for k in range(4)])),
    ]
    bore = np.linalg.norm(points[:, :2], axis=1) < 0.6
    symmetries = []
    for index in order:
        label, maps = descriptions[index]
        label = np.where(bore & (index < 2), -1, label)
        regions = [np.flatnonzero(label == k) for k in range(len(maps))]
        symmetries.append(SimpleNamespace(
            regions=regions, alignments=[], growth=SimpleNamespace(regions=regions, transforms=maps)
        ))  # fmt: skip
    kept, explained = select_symmetries(points, normals, symmetries)
    assert explained == 2 and len(kept) == 1 and len(kept[0].regions) == 8


def test_nearest_within_matches_a_kdtree():
    from scipy.spatial import cKDTree

    from partsym.geometry.nearest import NearestWithin

    rng = np.random.default_rng(3)
    # a surface-like cloud (a sphere) with an elongated bounding box: many empty cells
    points = rng.normal(size=(3000, 3))
    points /= np.linalg.norm(points, axis=1, keepdims=True)
    points *= (4.0, 1.0, 0.5)
    radius = 0.08
    grid = NearestWithin(points, radius)
    queries = points + rng.normal(scale=0.05, size=points.shape)
    queries = np.concatenate([queries, rng.uniform(-6, 6, size=(500, 3))])  # mostly far off
    for r in (radius, 0.03):
        distance, index = cKDTree(points).query(queries, distance_upper_bound=r)
        expected = np.where(np.isfinite(distance), index, -1)
        np.testing.assert_array_equal(grid.query(queries, r), expected)
    with pytest.raises(ValueError, match="exceeds"):
        grid.query(queries, 2 * radius)


def test_images_looked_up_when_needed_match_the_grid_queries():
    """The lazy images of consistent growth equal a grid query of every node's image."""
    from partsym.detect.grow import _UNKNOWN, _Images
    from partsym.geometry.nearest import NearestWithin

    rng = np.random.default_rng(3)
    nodes = rng.uniform(-1.0, 1.0, size=(2000, 3))
    turn = trimesh.transformations.rotation_matrix(0.3, [0.2, 0.5, 1.0])
    shift = trimesh.transformations.translation_matrix([0.05, -0.02, 0.01])
    transforms = np.stack([np.eye(4), turn, shift @ turn])
    tolerance = 0.08
    grid = NearestWithin(nodes, 0.1)
    images = _Images(nodes, grid, transforms, tolerance)
    some = rng.choice(len(nodes), 300, replace=False)
    looked_up = images.of(some)
    for k in (1, 2):
        expected = grid.query(apply_affine(transforms[k], nodes[some]), tolerance)
        assert np.array_equal(looked_up[k - 1], expected)
    assert (looked_up >= 0).any() and (looked_up == -1).any()  # both kinds of answer
    untouched = np.setdiff1d(np.arange(len(nodes)), some)
    assert np.all(images.values[:, untouched] == _UNKNOWN)  # nothing else looked up


def test_a_step_that_leaves_a_region_without_points_is_not_a_copy(cube, monkeypatch):
    """Growth where one region loses every point to the others' claims (seen on an
    artist-made desk): that step has no d_ICP and is not chosen, instead of failing
    the whole detection with an InputError."""
    import partsym.detect.grow as grow

    cloud, points, face, solver = cube
    regions = _seeds(points, solver, AXES)
    transforms = _transforms(points, AXES)
    regions_at = grow._regions_at

    def claimed(field, seeds, threshold, label=None):
        grown = regions_at(field, seeds, threshold, label)
        if threshold > 0:  # every step past the seeds: face 5's region claimed away
            grown[5] = grown[5][:2]
        return grown

    monkeypatch.setattr(grow, "_regions_at", claimed)
    growth = grow_regions(solver, regions, steps=20, method="consistent", transforms=transforms)
    assert growth.step == 0
    assert all(len(region) >= 3 for region in growth.regions)
