"""Known answers: the cases' ground truth, the scoring, two real runs.

The builders of :mod:`partsym.datasets.known` are checked against their own
claims -- pieces disjoint and carried onto each other by the recorded transforms,
vertex for vertex -- and :mod:`partsym.bench.known` on hand-made detections whose
answer is known. Two real detections run at a small scale (8192 points, 128
centres, sizes 512 and 1024, the descriptor; about 15 s each on two loaded cores):
the bracket and the cube (one symmetry of six regions, each covering at least 90 %
of its face: the acceptance criterion), which must keep passing.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from partsym.bench.known import match_pieces, piece_overlap, score_detection
from partsym.datasets.known import (
    CASES,
    Criterion,
    ExpectedSymmetry,
    blob,
    gear,
    known_case,
    known_cases,
    row,
)
from partsym.errors import InputError

#: The real runs' scale: small enough for CI, large enough that the cube gives regions
#: (at 4096 points / 64 centres every hypothesis of the cube is rejected).
SMALL = {"n_points": 8192, "n_centres": 128, "sizes": (512, 1024)}


@pytest.fixture(scope="module")
def cases():
    return {case.name: case for case in known_cases()}


def _triangles(case, faces: np.ndarray) -> np.ndarray:
    """``(k, 3, 3)`` corners of the given faces."""
    return case.shape.vertices[case.faces[faces]]


def _move(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    return points @ matrix[:3, :3].T + matrix[:3, 3]


#: The cases with an expected symmetry (the blob has none).
SYMMETRIC = [name for name in CASES if name != "blob"]


# ------------------------------------------------------------------ ground truth
@pytest.mark.parametrize("name", SYMMETRIC)
def test_pieces_are_disjoint_and_map_onto_each_other(cases, name):
    case = cases[name]
    assert case.shape.face_part.shape == (len(case.faces),)
    for expected in case.symmetries:
        check_pieces(case, expected)
    if len(case.symmetries) > 1:
        # the symmetries' pieces share no face either (scene018: one kind of object each)
        claimed = np.sum([e.labels >= 0 for e in case.symmetries], axis=0)
        assert claimed.max() == 1


def check_pieces(case, expected):
    """One expected symmetry's pieces: disjoint, congruent, mapped by the transforms."""
    assert expected.labels.shape == (len(case.faces),)
    pieces = expected.pieces
    assert len(pieces) == expected.n_pieces >= 2
    # Disjoint as faces (one label per face) and as geometry: no triangle of one
    # piece lies where a triangle of another does.
    labelled = np.flatnonzero(expected.labels >= 0)
    centroids = _triangles(case, labelled).mean(axis=1)
    for a, b in cKDTree(centroids).query_pairs(1e-9):
        assert expected.labels[labelled[a]] == expected.labels[labelled[b]]
    areas = case.face_areas
    reference = _triangles(case, pieces[0])
    for j, (piece, matrix) in enumerate(zip(pieces, expected.transforms, strict=True)):
        assert len(piece) > 50, (
            f"{expected.name}: piece {j} has only {len(piece)} faces: labels too coarse"
        )
        # Congruent: the area scales with the transform's scale squared (1 but for
        # the scaled pair)...
        scale2 = abs(np.linalg.det(matrix[:3, :3])) ** (2 / 3)
        np.testing.assert_allclose(areas[piece].sum(), scale2 * areas[pieces[0]].sum(), rtol=1e-9)
        # ... and the transform carries piece 0's triangles onto piece j's, one to one
        # (centroids) and corner for corner (vertices, both ways).
        assert len(piece) == len(pieces[0])
        moved = _move(reference.reshape(-1, 3), matrix).reshape(-1, 3, 3)
        target = _triangles(case, piece)
        distance, index = cKDTree(target.mean(axis=1)).query(moved.mean(axis=1))
        assert distance.max() < 1e-9 and len(np.unique(index)) == len(piece)
        assert cKDTree(target.reshape(-1, 3)).query(moved.reshape(-1, 3))[0].max() < 1e-9
        assert cKDTree(moved.reshape(-1, 3)).query(target.reshape(-1, 3))[0].max() < 1e-9
    np.testing.assert_allclose(expected.transforms[0], np.eye(4))


@pytest.mark.parametrize("name", list(CASES))
def test_meshes_are_outward_and_deterministic(cases, name):
    case = cases[name]
    mesh = case.mesh
    assert mesh.volume > 0, "faces must point out (the cloud's normals are face normals)"
    if name != "table":  # the legs stand open against the top
        assert mesh.is_watertight
    again = known_case(name)
    np.testing.assert_array_equal(again.shape.vertices, case.shape.vertices)
    np.testing.assert_array_equal(again.shape.faces, case.faces)
    for ours, theirs in zip(again.symmetries, case.symmetries, strict=True):
        np.testing.assert_array_equal(ours.labels, theirs.labels)


def test_the_blob_has_no_principal_mirror_or_half_turn(cases):
    """No reflection in a principal plane and no half turn about a principal axis
    carries the blob onto itself (its bumps break the ellipsoid's symmetries)."""
    blob = cases["blob"]
    assert blob.symmetries == []
    points, _ = trimesh.sample.sample_surface(blob.mesh, 4000, seed=0)
    centred = points - points.mean(axis=0)
    _, axes = np.linalg.eigh(centred.T @ centred)
    extent = np.linalg.norm(centred, axis=1).max()
    tree = cKDTree(centred)
    for k in range(3):
        mirror = np.eye(3) - 2 * np.outer(axes[:, k], axes[:, k])
        half_turn = 2 * np.outer(axes[:, k], axes[:, k]) - np.eye(3)
        for matrix in (mirror, half_turn):
            gap = tree.query(centred @ matrix.T)[0]
            assert np.quantile(gap, 0.9) > 0.05 * extent


def largest_bare_share(case) -> float:
    """Area share of the largest connected stretch of the bare ellipsoid (radius
    within 2 % of it) on a blob: there its local mirror and point symmetries are
    partial symmetries of the blob."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    mesh = case.mesh
    radius = np.linalg.norm(mesh.vertices / np.array([1.0, 0.8, 1.3]), axis=1)
    bare = (np.abs(radius - 1.0) < 0.02)[mesh.faces].all(axis=1)
    pairs = mesh.face_adjacency[bare[mesh.face_adjacency].all(axis=1)]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(bare),) * 2)
    _, label = connected_components(graph, directed=False)
    return float(np.bincount(label[bare], weights=mesh.area_faces[bare]).max() / mesh.area)


def test_the_blob_leaves_no_bare_stretch_as_large_as_a_patch(cases):
    # the smallest patch of the default sampling: 512 of 16384 points
    patch_share = 512 / 16384
    assert largest_bare_share(cases["blob"]) < 0.5 * patch_share
    # the earlier default left the ellipsoid's caps bare (docs/detect.md, "The fallback")
    earlier = blob(bumps=60, heights=(0.1, 0.3), widths=(0.1, 0.35))
    assert largest_bare_share(earlier) > patch_share


def test_volumes_and_areas_of_the_cube_and_the_bracket(cases):
    cube = cases["cube"]
    assert cube.mesh.volume == pytest.approx(8.0)
    np.testing.assert_allclose([cube.face_areas[p].sum() for p in cube.symmetries[0].pieces], 4.0)
    # Base 1.2 x 1.0 x 0.1, arms 0.1 thick with mean height 0.75 above the base.
    assert cases["bracket"].mesh.volume == pytest.approx(0.12 + 2 * 0.1 * 0.75)


def test_gear_sectors_follow_the_tooth_count():
    case = gear(teeth=5)
    expected = case.symmetries[0]
    assert expected.n_pieces == 5
    rotation = expected.transforms[1][:3, :3]
    assert np.degrees(np.arccos((np.trace(rotation) - 1) / 2)) == pytest.approx(72.0)
    with pytest.raises(ValueError, match="3 teeth"):
        gear(teeth=2)


def test_the_row_is_translations_by_the_step(cases):
    case = cases["row"]
    (expected,) = case.symmetries
    assert expected.n_pieces == 5 and expected.kind == "translation"
    assert (expected.labels >= 0).all()  # the brackets are the whole row
    for j, matrix in enumerate(expected.transforms):
        np.testing.assert_allclose(matrix[:3, :3], np.eye(3))
        np.testing.assert_allclose(matrix[:3, 3], [0.5 * j, 0.0, 0.0])
    # a bracket has no mirror plane x = const: reflecting copy 0 in its own centre
    # plane does not give it back (nor, then, any other copy)
    bracket = case.shape.vertices[np.unique(case.faces[expected.pieces[0]])]
    centre = (bracket.min(axis=0) + bracket.max(axis=0)) / 2
    for axis in range(3):
        mirrored = bracket.copy()
        mirrored[:, axis] = 2 * centre[axis] - mirrored[:, axis]
        assert cKDTree(bracket).query(mirrored)[0].max() > 0.05
    with pytest.raises(ValueError, match="2 copies"):
        row(copies=1)


def test_scene018_holds_four_copies_of_each_object_in_shifted_rows(cases):
    from partsym.datasets.known import SCENE018_GROUPS, SCENE018_OBJECTS

    case = cases["scene018"]
    assert [e.name for e in case.symmetries] == ["spheres", "cubes", "cylinders", "stars"]
    assert len(SCENE018_OBJECTS) == 4 and len(case.faces) < 5000
    # every face belongs to one object's copy
    claimed = np.sum([e.labels >= 0 for e in case.symmetries], axis=0)
    assert (claimed == 1).all()
    step = 2.5 * 0.25
    centres = {}
    for k, expected in enumerate(case.symmetries):
        assert expected.n_pieces == 4
        assert expected.kind == SCENE018_GROUPS[SCENE018_OBJECTS[k]]
        for i, (piece, matrix) in enumerate(zip(expected.pieces, expected.transforms, strict=True)):
            np.testing.assert_allclose(matrix[:3, :3], np.eye(3))
            corners = case.shape.vertices[np.unique(case.faces[piece])]
            centre = (corners.min(axis=0) + corners.max(axis=0)) / 2
            row_, column = np.round(centre[:2] / step + 1.5).astype(int)[::-1]
            assert row_ == i and (column + row_) % 4 == k  # row i, object (j + i) % 4
            centres[(row_, column)] = k
    assert len(centres) == 16  # one object per grid point


def test_invalid_requests_raise():
    with pytest.raises(KeyError, match="known: cube"):
        known_case("teapot")
    with pytest.raises(ValueError, match="numbered"):
        ExpectedSymmetry("x", "mixed", np.array([0, 0, 2]), np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(ValueError, match=r"\(2, 4, 4\)"):
        ExpectedSymmetry("x", "mixed", np.array([0, 1, -1]), np.eye(4)[None])


# ----------------------------------------------------------------------- scoring
def fake_detection(case, regions_per_symmetry, *, n_points=6000, seed=0, grown=None,
                   names=None):  # fmt: skip
    """A Detection-like object: a cloud sampled from the case's mesh and given regions.

    ``regions_per_symmetry``: a function of the (n,) piece label of every point
    returning a list of symmetries, each a list of point-index arrays. ``names``:
    each symmetry's group name (default: the first expected symmetry's).
    """
    _, face = trimesh.sample.sample_surface(case.mesh, n_points, seed=seed)
    piece = case.symmetries[0].labels[face]
    symmetries = []
    for k, regions in enumerate(regions_per_symmetry(piece)):
        growth = None if grown is None else SimpleNamespace(regions=grown(piece)[k])
        name = case.symmetries[0].kind if names is None else names[k]
        symmetries.append(SimpleNamespace(regions=regions, growth=growth, alignments=[],
                                          group=SimpleNamespace(name=name)))  # fmt: skip
    return SimpleNamespace(cloud=SimpleNamespace(face=np.asarray(face)), symmetries=symmetries)


def exact(piece, pieces=None):
    """One region per piece: exactly its points."""
    return [np.flatnonzero(piece == j) for j in pieces or range(int(piece.max()) + 1)]


@pytest.mark.parametrize("name", ["cube", "table"])
def test_perfect_regions_score_one_and_pass(cases, name):
    case = cases[name]
    score = score_detection(fake_detection(case, lambda piece: [exact(piece)]), case)
    result = score.symmetries[0]
    np.testing.assert_allclose(result.iou, 1.0)
    np.testing.assert_allclose(result.coverage, 1.0)
    assert result.found == result.expected == case.symmetries[0].n_pieces
    assert score.passed and result.passed


def test_a_wrong_group_name_a_late_rank_or_extra_symmetries_fail_and_say_why(cases):
    table, cube = cases["table"], cases["cube"]
    misnamed = score_detection(fake_detection(table, lambda p: [exact(p)], names=["mixed"]), table)
    assert not misnamed.passed and not misnamed.symmetries[0].name_ok
    assert misnamed.problems == ["legs: named mixed, not dihedral D2"]
    # the legs second, after a symmetry of two legs
    late = fake_detection(table, lambda p: [exact(p, [0, 1]), exact(p)],
                          names=["translation", "dihedral D2"])  # fmt: skip
    score = score_detection(late, table)
    assert score.symmetries[0].symmetry == 1 and score.symmetries[0].passed
    assert not score.passed and score.problems == ["legs: ranked 2nd"]
    # a cube reports its faces and nothing else
    extra = fake_detection(cube, lambda p: [exact(p), exact(p, [0, 1])],
                           names=["octahedral", "reflection"])  # fmt: skip
    score = score_detection(extra, cube)
    assert score.problems == ["2 symmetries reported, at most 1"]


def test_scale_names_match_within_five_percent():
    from partsym.bench.known import names_match

    assert names_match("scale 1.6", "scale 1.58") and not names_match("scale 1.6", "scale 1.4")
    assert not names_match("scale 1.6", "scale 1.6, 2.1") and not names_match("scale 1.6", None)
    assert names_match("dihedral D8", "dihedral D8") and not names_match("dihedral D8", "cyclic C8")


def test_half_the_pieces_fail(cases):
    cube = cases["cube"]
    score = score_detection(fake_detection(cube, lambda piece: [exact(piece, [0, 1, 2])]), cube)
    result = score.symmetries[0]
    assert result.found == 3 and not score.passed
    np.testing.assert_allclose(np.sort(result.iou), [0, 0, 0, 1, 1, 1])
    assert sorted(result.region.tolist()) == [-1, -1, -1, 0, 1, 2]


def test_half_of_every_piece_fails_coverage_and_iou(cases):
    def halves(piece):
        return [region[: len(region) // 2] for region in exact(piece)]

    cube, table = cases["cube"], cases["table"]
    result = score_detection(fake_detection(cube, lambda piece: [halves(piece)]), cube).symmetries[
        0
    ]
    np.testing.assert_allclose(result.coverage, 0.5, atol=0.01)
    assert not result.passed  # coverage 0.5 < 0.9

    # 40 % of every leg: IoU 0.4 < 0.5.
    def most(piece):
        return [region[: int(0.4 * len(region))] for region in exact(piece)]

    result = score_detection(fake_detection(table, lambda piece: [most(piece)]), table).symmetries[
        0
    ]
    np.testing.assert_allclose(result.iou, 0.4, atol=0.01)
    assert not result.passed


def test_region_count_must_match(cases):
    cube = cases["cube"]

    def extra(piece):
        regions = exact(piece)
        # A seventh region, made of points of face 0 that region 0 gives up.
        return [[regions[0][:10], *regions[1:], regions[0][10:]]]

    result = score_detection(fake_detection(cube, extra), cube).symmetries[0]
    assert result.found == 7 and not result.passed
    assert result.coverage.min() > 0.99  # coverage alone would pass: the count fails it


def test_best_symmetry_is_chosen_and_regions_matched_in_any_order(cases):
    table = cases["table"]
    rng = np.random.default_rng(0)

    def symmetries(piece):
        junk = [rng.choice(len(piece), 300, replace=False) for _ in range(4)]
        return [junk, exact(piece)[::-1]]

    score = score_detection(fake_detection(table, symmetries), table)
    result = score.symmetries[0]
    assert score.detected == 2 and score.regions == [4, 4]
    assert result.symmetry == 1 and result.passed
    assert result.region.tolist() == [3, 2, 1, 0]


def test_grown_regions_are_scored_unless_asked_otherwise(cases):
    cube = cases["cube"]

    def seeds(piece):
        return [[region[:20] for region in exact(piece)]]

    detection = fake_detection(cube, seeds, grown=lambda piece: [exact(piece)])
    assert score_detection(detection, cube).passed
    seeded = score_detection(detection, cube, grown=False)
    assert not seeded.passed and seeded.symmetries[0].coverage.max() < 0.05


def test_no_symmetry_and_a_foreign_cloud(cases):
    cube = cases["cube"]
    score = score_detection(fake_detection(cube, lambda piece: []), cube)
    assert (
        not score.passed and score.symmetries[0].found == 0 and score.symmetries[0].symmetry is None
    )
    np.testing.assert_array_equal(score.symmetries[0].iou, 0.0)
    foreign = SimpleNamespace(cloud=SimpleNamespace(face=np.full(10, -1)), symmetries=[])
    with pytest.raises(InputError, match="faces"):
        score_detection(foreign, cube)


def test_matching_is_optimal_not_greedy():
    # Greedy takes region 0 -> piece 0 (IoU 0.6) and leaves region 1 nothing useful;
    # the optimum pairs them crosswise (0.33 + 0.52).
    shared = np.array([[60, 50], [55, 0]])
    iou, coverage, region = match_pieces(shared, np.array([100, 100]), np.array([60, 100]))
    assert region.tolist() == [1, 0]
    np.testing.assert_allclose(iou, [55 / 105, 50 / 150])
    np.testing.assert_allclose(coverage, [55 / 60, 0.5])


def test_overlap_counts_points_per_piece():
    piece_of_point = np.array([0, 0, 1, 1, 1, -1])
    shared, sizes, pieces = piece_overlap(
        [np.array([0, 2, 5]), np.array([3, 4])], piece_of_point, 2
    )
    np.testing.assert_array_equal(shared, [[1, 1], [0, 2]])
    np.testing.assert_array_equal(sizes, [3, 2])
    np.testing.assert_array_equal(pieces, [2, 3])
    with pytest.raises(InputError, match="outside"):
        piece_overlap([np.array([6])], piece_of_point, 2)


def test_criterion():
    cube = Criterion(min_coverage=0.9)
    assert cube.check(2, np.array([0.8, 0.9]), np.array([0.9, 0.95]))
    assert not cube.check(3, np.array([0.8, 0.9]), np.array([0.9, 0.95]))
    assert not cube.check(2, np.array([0.8, 0.9]), np.array([0.89, 0.95]))
    mean = Criterion(min_mean_iou=0.5)
    assert mean.check(2, np.array([0.3, 0.7]), np.array([0.3, 0.7]))
    assert not mean.check(2, np.array([0.3, 0.6]), np.array([0.3, 0.7]))
    assert cube.describe(6) == "6 regions, each coverage >= 0.90"


# ---------------------------------------------------------------- real detection
@pytest.fixture(scope="module")
def small_detection(cases):
    from partsym.detect.detector import detect

    found = {}

    def run(name):
        if name not in found:
            found[name] = detect(cases[name].shape, model="descriptor", seed=0, n_jobs=2, **SMALL)
        return found[name]

    return run


def test_bracket_detection_passes(cases, small_detection):
    score = score_detection(small_detection("bracket"), cases["bracket"])
    result = score.symmetries[0]
    assert score.passed, result.as_dict()
    assert result.found == 2 and result.iou.mean() >= 0.5


def test_scaled_pair_detection_passes(cases, small_detection):
    # the large leg's patches never match the small one's (area ratio 2.56 between
    # the patch sizes); the legs are separate pieces, found as such (detect.components)
    detection = small_detection("scaled_pair")
    score = score_detection(detection, cases["scaled_pair"])
    assert score.passed, score.symmetries[0].as_dict()
    assert detection.counts["component_hypotheses"] == 1


def test_detection_does_not_depend_on_the_number_of_jobs(cases, small_detection):
    # verification and growth run one hypothesis per forked worker; their results
    # come back in order, so one process gives the same record, byte for byte
    from partsym.detect.detector import detect
    from partsym.detect.records import detection_record

    alone = detect(cases["scaled_pair"].shape, model="descriptor", seed=0, n_jobs=1, **SMALL)
    parallel = small_detection("scaled_pair")
    assert json.dumps(detection_record(alone)) == json.dumps(detection_record(parallel))


def test_a_case_without_symmetry_passes_only_when_nothing_is_detected(cases):
    blob = cases["blob"]
    _, face = trimesh.sample.sample_surface(blob.mesh, 2000, seed=0)
    cloud = SimpleNamespace(face=np.asarray(face))
    empty = score_detection(SimpleNamespace(cloud=cloud, symmetries=[]), blob)
    assert empty.passed and empty.detected == 0 and empty.criterion == "no symmetry detected"
    halves = [np.arange(0, 1000), np.arange(1000, 2000)]
    found = SimpleNamespace(regions=halves, growth=None, alignments=[])
    assert not score_detection(SimpleNamespace(cloud=cloud, symmetries=[found]), blob).passed


def test_blob_detection_finds_no_symmetry(cases, small_detection):
    detection = small_detection("blob")
    assert detection.symmetries == []
    assert score_detection(detection, cases["blob"]).passed


def test_cube_detection_is_scored(cases, small_detection):
    detection = small_detection("cube")
    score = score_detection(detection, cases["cube"])
    result = score.symmetries[0]
    assert score.detected == len(detection.symmetries)
    if result.symmetry is not None:
        assert result.found == len(detection.symmetries[result.symmetry].growth.regions)
    # Coverage counts the piece's points in its region; the union is at least the piece.
    assert np.all(result.iou <= result.coverage + 1e-12)
    assert np.all((0 <= result.iou) & (result.coverage <= 1))


def test_cube_detection_meets_the_issue_criterion(cases, small_detection):
    score = score_detection(small_detection("cube"), cases["cube"])
    assert score.passed, score.symmetries[0].as_dict()
