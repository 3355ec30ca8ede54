"""Detection: regions from clusters, refinement, ICP verification, transforms, end to end.

The scene: an L-shaped bracket (three bars of different lengths, so it has no
self-symmetry) placed three times -- as is, rotated 90° about z, reflected in x
-- plus a fourth L with other bar lengths (a near miss), all apart from each other.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from partsym.detect.cluster import cluster_embeddings, cosine_distance_matrix
from partsym.detect.detector import detect, detection_params, find_symmetries
from partsym.detect.embedding import gather_patches, patch_rows
from partsym.detect.recall import group_recall, gt_part_groups
from partsym.detect.records import detection_record
from partsym.detect.regions import (
    Hypothesis,
    Refiner,
    centre_neighbourhood,
    hypotheses_from_labels,
    merge_duplicates,
)
from partsym.detect.verify import split_regions, verify_regions
from partsym.geometry.cloud import sample_shape
from partsym.geometry.geodesic import GeodesicSolver
from partsym.geometry.patches import compute_patches
from partsym.geometry.pieces import PieceSampler
from partsym.icp.align import chamfer_distance, icp_distance
from partsym.io.mesh import shape_from_arrays

ROTATE_Z = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
REFLECT_X = np.diag([-1.0, 1.0, 1.0])
PLACEMENTS = [
    (np.eye(3), (0.0, 0.0, 0.0)),
    (ROTATE_Z, (2.0, 0.0, 0.0)),
    (REFLECT_X, (0.0, 2.0, 0.0)),
]


def scene_shape(l_bracket):
    """The scene of the module docstring (``l_bracket``: the conftest fixture)."""
    parts = []
    template = l_bracket(0.6, 0.4, 0.3)
    for matrix, shift in PLACEMENTS:
        transform = np.eye(4)
        transform[:3, :3], transform[:3, 3] = matrix, shift
        copy = template.copy()
        copy.apply_transform(transform)
        parts.append(copy)
    near_miss = l_bracket(0.9, 0.2, 0.5)
    near_miss.apply_translation((2.0, 2.0, 0.0))
    parts.append(near_miss)
    mesh = trimesh.util.concatenate(parts)
    face_part = np.repeat(np.arange(len(parts)), [len(p.faces) for p in parts])
    return shape_from_arrays(
        mesh.vertices,
        mesh.faces,
        face_part=face_part,
        part_names=["a", "b", "c", "near_miss"],
        part_ids=[10, 11, 12, 13],
        source="scene",
    )


def invariant_descriptor(patches: np.ndarray) -> np.ndarray:
    """Rotation/reflection/translation/scale invariant features (a test stand-in for an encoder)."""
    centred = patches - patches.mean(axis=1, keepdims=True)
    radius = np.linalg.norm(centred, axis=2)
    radius = radius / radius.max(axis=1, keepdims=True)
    histogram = np.stack([np.histogram(r, bins=16, range=(0, 1))[0] for r in radius])
    unit = centred / np.linalg.norm(centred, axis=2).max(axis=1)[:, None, None]
    moments = np.einsum("bni,bnj->bij", unit, unit) / patches.shape[1]
    return np.concatenate(
        [histogram / patches.shape[1], 4 * np.sort(np.linalg.eigvalsh(moments), axis=1)], axis=1
    )


@pytest.fixture(scope="module")
def scene(l_bracket):
    cloud = sample_shape(scene_shape(l_bracket), 3000, 48, seed=3)
    solver = GeodesicSolver(cloud.points)
    patches = compute_patches(cloud.points, cloud.centres, (128, 256), solver=solver)
    return cloud, solver, patches


@pytest.fixture(scope="module")
def detection(l_bracket):
    params = {"grow_steps": 20, "hdbscan": {"min_cluster_size": 3, "min_samples": 2}}
    return detect(
        scene_shape(l_bracket),
        model=invariant_descriptor,
        params=params,
        n_points=4096,
        n_centres=48,
        sizes=(384, 768),
        seed=1,
    )


def part_points(cloud, index):
    return np.flatnonzero(cloud.part == index)


# ------------------------------------------------------------------ clustering
def test_cosine_distance_matches_definition(rng):
    features = rng.normal(size=(7, 5))
    features[3] *= 10.0  # cosine distance ignores length
    distance = cosine_distance_matrix(features)
    unit = features / np.linalg.norm(features, axis=1, keepdims=True)
    for i in range(7):
        for j in range(7):
            expected = 0.0 if i == j else 1.0 - float(unit[i] @ unit[j])
            assert distance[i, j] == pytest.approx(expected, abs=1e-12)


def test_hdbscan_separates_directions_and_labels_canonically(rng):
    directions = np.eye(4)[[2, 0, 1]]
    features = np.concatenate([d + 0.01 * rng.normal(size=(10, 4)) for d in directions])
    labels = cluster_embeddings(features, min_cluster_size=4, min_samples=2)
    assert [len(set(labels[k * 10 : (k + 1) * 10])) for k in range(3)] == [1, 1, 1]
    assert labels[0] == 0 and labels[10] == 1 and labels[20] == 2


def test_hdbscan_sizes_scale_with_the_patch_count(rng):
    from partsym.detect.cluster import REFERENCE_PATCHES, scaled_sizes

    assert scaled_sizes(4, 2, REFERENCE_PATCHES) == (4, 2)
    assert scaled_sizes(4, 2, 64) == (4, 2)  # never below the values given
    assert scaled_sizes(4, 2, 4 * REFERENCE_PATCHES) == (8, 4)
    assert scaled_sizes(4, 2, 2048 * 5) == (15, 7)  # the paper's patches
    # 3 groups of 10 near-equal rows, padded to 4 x 768 rows of scattered noise:
    # unscaled, (4, 2) keeps them; scaled to (8, 4) a group of 10 still is one
    directions = np.eye(8)[[2, 0, 1]]
    groups = np.concatenate([d + 0.01 * rng.normal(size=(10, 8)) for d in directions])
    noise = rng.normal(size=(4 * REFERENCE_PATCHES - 30, 8))
    features = np.concatenate([groups, noise])
    plain = cluster_embeddings(features, min_cluster_size=4, min_samples=2)
    scaled = cluster_embeddings(features, min_cluster_size=4, min_samples=2, scale_with_patches=True)
    for labels in (plain, scaled):
        assert [len(set(labels[k * 10 : (k + 1) * 10])) for k in range(3)] == [1, 1, 1]
    # the noise's small clusters (4-7 rows) no longer form: fewer clusters
    assert scaled.max() < plain.max()


# ------------------------------------------------------------------ regions
def test_regions_from_hand_made_labels_follow_components(scene):
    cloud, solver, patches = scene
    sizes, positions = patch_rows(patches)
    centre_part = cloud.part[patches.centres[positions]]
    # one cluster: every patch centred on copy 0 or copy 1; a second: copy 2 only
    labels = np.where(np.isin(centre_part, [0, 1]), 0, np.where(centre_part == 2, 1, -1))
    neighbourhood = centre_neighbourhood(solver, patches.centres, 1.5)
    refiner = Refiner(solver, 2.0, patches.n_fps)
    hypotheses = hypotheses_from_labels(labels, patches, neighbourhood, refiner)
    assert [len(h.regions) for h in hypotheses] == [2, 1]
    for region, expected_part in zip(hypotheses[0].regions, (0, 1), strict=True):
        part = cloud.part[region]
        assert np.all(part == expected_part)
        # the patches tile the whole copy
        assert len(region) >= 0.9 * len(part_points(cloud, expected_part))


def test_neighbourhood_splits_far_patches_on_one_component(scene):
    cloud, solver, patches = scene
    on_copy = np.flatnonzero(cloud.part[patches.centres] == 0)
    points = cloud.points[patches.centres[on_copy]]
    far_pair = np.unravel_index(
        np.argmax(np.linalg.norm(points[:, None] - points[None], axis=2)), (len(on_copy),) * 2
    )
    labels = np.full(len(patch_rows(patches)[0]), -1)
    labels[list(on_copy[list(far_pair)])] = 0  # the two farthest centres of copy 0, smallest size
    neighbourhood = centre_neighbourhood(solver, patches.centres, 1.5)
    hypotheses = hypotheses_from_labels(labels, patches, neighbourhood, Refiner(solver, 2.0))
    assert len(hypotheses[0].regions) == 2
    assert neighbourhood.spacing > 0 and neighbourhood.threshold == pytest.approx(
        1.5 * neighbourhood.spacing
    )


def test_refinement_fills_in_the_fps_sample(scene):
    cloud, solver, patches = scene
    size = 256
    refiner = Refiner(solver, 2.0, n_fps=64)  # pretend 64 stored points per patch
    centre = int(patches.centres[0])
    full = solver.nearest(np.array([centre]), size).index[0]
    stored = full[np.linspace(0, size - 1, 64).astype(int)]
    refined = refiner.refine({size: stored})
    assert set(stored) <= set(refined)
    covered = np.isin(full, refined).mean()
    assert covered >= 0.95
    assert len(refined) <= 1.6 * size
    assert np.array_equal(Refiner(solver, 0.0).refine({size: stored}), np.unique(stored))


def test_duplicates_are_merged():
    a = [np.array([0, 1, 2]), np.array([5, 6, 7])]
    b = [np.array([0, 1, 3]), np.array([5, 6, 7])]
    merged = merge_duplicates(
        [
            Hypothesis([0], a, [np.array([0]), np.array([1])]),
            Hypothesis([1], b, [np.array([2]), np.array([3])]),
            Hypothesis([2], [r.copy() for r in a], [np.array([4]), np.array([5])]),
        ]
    )
    assert [h.clusters for h in merged] == [[0, 2], [1]]
    assert [r.tolist() for r in merged[0].patch_rows] == [[0, 4], [1, 5]]


def test_find_symmetries_merges_duplicate_clusters(scene):
    cloud, solver, patches = scene
    sizes, positions = patch_rows(patches)
    centre_part = cloud.part[patches.centres[positions]]
    # the same regions from two clusters: copies 0/1 at size 128, and at size 256
    labels = np.where(np.isin(centre_part, [0, 1]), np.where(sizes == 128, 0, 1), -1)
    # the copies are separate pieces: component hypotheses off, the clusters alone
    params = {"refine_epsilon": 3.0, "component_hypotheses": False}
    symmetries, counts = find_symmetries(cloud.points, patches, labels, params, solver=solver)
    assert counts["hypotheses"] == 2
    # regions of the two sizes cover each copy completely, so they coincide exactly
    assert counts["duplicates_merged"] == 1
    assert len(symmetries) == 1 and symmetries[0].clusters == [0, 1]


# ------------------------------------------------------------------ verification
def test_verification_accepts_copies_and_transforms_map_regions(scene):
    cloud, _, _ = scene
    regions = [part_points(cloud, k) for k in range(3)]
    outcome = verify_regions(cloud.points, regions, delta_sim=0.005)
    assert outcome.accepted and outcome.reason == "accepted"
    assert np.isfinite(outcome.pairwise).all() and outcome.pairwise.max() <= 0.005
    assert np.allclose(outcome.pairwise, outcome.pairwise.T)
    points = cloud.to_input_units()
    for j, alignment in enumerate(outcome.alignments, start=1):
        assert alignment.distance == pytest.approx(outcome.pairwise[0, j])
        mapped = alignment.apply(cloud.points[regions[0]])
        target = cloud.points[regions[j]]
        # chamfer in cloud units: a sample spacing is ~0.02, its square ~4e-4
        assert chamfer_distance(mapped, target) < 2e-3
        nearest, _ = cKDTree(target).query(mapped)
        assert np.median(nearest) < 0.03
    # the reflected copy is reported as a reflection (the L has no mirror symmetry)
    assert outcome.alignments[1].reflection and not outcome.alignments[0].reflection
    assert np.allclose(
        outcome.alignments[0].matrix @ outcome.alignments[0].matrix.T, np.eye(3), atol=1e-9
    )
    assert points.shape == cloud.points.shape


def test_composed_pairs_pass_without_icp_and_bound_the_icp_distance(scene, monkeypatch):
    """Pairs between copies 1 and 2 follow from region 0's two maps: no ICP, an upper bound."""
    import partsym.detect.verify as verify_module

    cloud, _, _ = scene
    regions = [part_points(cloud, k) for k in range(3)]
    exact = verify_regions(cloud.points, regions, delta_sim=0.005)
    runs = []
    real_align = verify_module.icp_align
    monkeypatch.setattr(verify_module, "icp_align", lambda *a, **k: runs.append(1) or real_align(*a, **k))
    composed = verify_regions(cloud.points, regions, delta_sim=0.005, compose_pairs=True)
    assert composed.accepted and len(runs) == 2  # the first row only
    np.testing.assert_array_equal(composed.pairwise[0], exact.pairwise[0])
    # a bound of the d_ICP ICP finds (its search may miss the best map by a little)
    assert exact.pairwise[1, 2] * 0.98 <= composed.pairwise[1, 2] <= 0.005
    assert composed.pairwise[1, 2] == composed.pairwise[2, 1]


def test_rejected_hypothesis_splits_into_groups_within_delta_sim(scene):
    """[near miss, copy 0, copy 1, copy 2] fails as a whole; the three copies pass."""
    cloud, _, _ = scene
    copies = [part_points(cloud, k) for k in range(3)]
    regions = [part_points(cloud, 3), *copies]
    outcome = verify_regions(cloud.points, regions, delta_sim=0.005)
    assert not outcome.accepted and outcome.reason == "d_icp above delta_sim"
    groups = split_regions(cloud.points, regions, delta_sim=0.005, known=outcome)
    assert [members for members, _ in groups] == [[1, 2, 3]]
    members, group = groups[0]
    # every pair of the group is within the bound, and equals an independent check
    whole = verify_regions(cloud.points, copies, delta_sim=0.005)
    assert whole.accepted
    np.testing.assert_allclose(group.pairwise, whole.pairwise)
    assert [a.distance for a in group.alignments] == [a.distance for a in whole.alignments]
    # the near miss in the middle: its copies on either side still group, anchor first
    mixed = [copies[0], part_points(cloud, 3), copies[1]]
    assert [m for m, _ in split_regions(cloud.points, mixed, delta_sim=0.005)] == [[0, 2]]
    # nothing within the bound: no group
    assert split_regions(cloud.points, [copies[0], part_points(cloud, 3)], delta_sim=0.005) == []


def test_groups_obey_the_bound_for_every_pair():
    """A chain a~b~c with a, c apart: the greedy group never holds both a and c."""
    rng = np.random.default_rng(0)
    base = rng.normal(size=(400, 3)) * [1.0, 0.5, 0.25]
    stretch = [np.diag([1.0 + e, 1.0, 1.0]) for e in (0.0, 0.25, 0.5)]
    parts = [base @ m + [3.0 * k, 0, 0] for k, m in enumerate(stretch)]
    points = np.concatenate(parts)
    regions = [np.arange(400 * k, 400 * (k + 1)) for k in range(3)]
    pairwise = np.array([[icp_distance(points[a], points[b]) if i < j else 0.0
                          for j, b in enumerate(regions)] for i, a in enumerate(regions)])  # fmt: skip
    pairwise = np.maximum(pairwise, pairwise.T)
    bound = (max(pairwise[0, 1], pairwise[1, 2]) + pairwise[0, 2]) / 2
    assert pairwise[0, 2] > bound >= max(pairwise[0, 1], pairwise[1, 2])  # a chain
    groups = split_regions(points, regions, delta_sim=bound)
    for members, group in groups:
        assert group.pairwise.max() <= bound
        assert not {0, 2} <= set(members)
    assert [m for m, _ in groups] == [[0, 1]]


#: The copies are separate pieces: component hypotheses off, the clusters alone.
MIXED_PARAMS = {"refine_epsilon": 3.0, "component_hypotheses": False}


@pytest.fixture(scope="module")
def mixed_cluster(scene):
    """One cluster over the three copies and the near miss, at the smaller size: its
    labels, the patch rows' sizes and centre parts, and split_rejected's result."""
    cloud, solver, patches = scene
    sizes, positions = patch_rows(patches)
    centre_part = cloud.part[patches.centres[positions]]
    labels = np.where((sizes == 128) & (centre_part >= 0), 0, -1)
    split = find_symmetries(cloud.points, patches, labels,
                            dict(MIXED_PARAMS, split_rejected=True), solver=solver)  # fmt: skip
    return labels, sizes, centre_part, split


def test_find_symmetries_splits_or_rejects_a_mixed_cluster(scene, mixed_cluster):
    cloud, solver, patches = scene
    labels, _, _, (split, counts) = mixed_cluster
    whole, whole_counts = find_symmetries(cloud.points, patches, labels, MIXED_PARAMS, solver=solver)
    assert whole == [] and whole_counts["rejected"]["d_icp above delta_sim"] == 1
    assert counts["split"] == {
        "hypotheses": 1, "groups": len(split), "covered": 0, "fallback": False,
    } and split  # fmt: skip
    for symmetry in split:
        assert symmetry.split_from == 4 and np.nanmax(symmetry.pairwise) <= 0.005
    # the accepted group is the three copies: each region lies in one copy
    parts = [set(np.unique(cloud.part[r])) for r in split[0].regions]
    assert len(split[0].regions) == 3 and all(len(p) == 1 for p in parts)
    assert set().union(*parts) == {0, 1, 2}


def test_the_fallback_splits_only_where_nothing_passes(scene, mixed_cluster):
    cloud, solver, patches = scene
    mixed, sizes, centre_part, (split, _) = mixed_cluster
    params = MIXED_PARAMS
    # nothing passes the paper's rule: the fallback gives split_rejected's groups
    fallback, counts = find_symmetries(
        cloud.points, patches, mixed, params, solver=solver, split_fallback=True
    )
    assert counts["split"]["fallback"] is True and counts["split"]["groups"] == len(split)
    assert counts["rejected"]["d_icp above delta_sim"] == 0
    assert [[r.tolist() for r in s.regions] for s in fallback] == [
        [r.tolist() for r in s.regions] for s in split
    ]
    # a second cluster, of the three copies alone at the larger size, passes whole:
    # then the mixed one stays rejected, as the paper's rule has it
    copies = np.where((sizes == 256) & (centre_part >= 0) & (centre_part <= 2), 1, mixed)
    kept, counts = find_symmetries(
        cloud.points, patches, copies, params, solver=solver, split_fallback=True
    )
    assert counts["split"] == {"hypotheses": 0, "groups": 0, "covered": 0, "fallback": False}
    assert counts["rejected"]["d_icp above delta_sim"] == 1
    assert [s.clusters for s in kept] == [[1]] and len(kept[0].regions) == 3


def test_find_symmetries_finds_separate_copies_without_clusters(scene):
    # no cluster at all: the three copies are separate pieces, and the near miss
    # (another bracket's proportions) is not one of them
    cloud, solver, patches = scene
    labels = np.full(len(patch_rows(patches)[0]), -1)
    symmetries, counts = find_symmetries(cloud.points, patches, labels, solver=solver)
    assert counts["hypotheses"] == 0 and counts["component_hypotheses"] == 1
    (symmetry,) = symmetries
    parts = [np.unique(cloud.part[r]).tolist() for r in symmetry.regions]
    assert sorted(parts) == [[0], [1], [2]]
    for region, part in zip(symmetry.regions, parts, strict=True):
        assert len(region) == np.count_nonzero(cloud.part == part[0])  # the piece whole
    assert np.nanmax(symmetry.pairwise) <= 0.005


def test_split_groups_that_repeat_a_symmetry_are_dropped():
    from partsym.detect.detector import Symmetry, drop_covered_groups

    def symmetry(regions, split_from=None, d=0.001):
        regions = [np.arange(a, b) for a, b in regions]
        pairwise = np.full((len(regions), len(regions)), d)
        np.fill_diagonal(pairwise, 0.0)
        return Symmetry(regions, pairwise, [], [0], split_from=split_from)

    whole = symmetry([(0, 100), (200, 300)])
    repeat = symmetry([(10, 100), (200, 290)], split_from=4)  # IoU 0.9 with both regions
    shifted = symmetry([(60, 160), (200, 300)], split_from=4)  # first region IoU 0.25
    three = symmetry([(0, 100), (200, 300), (400, 500)], split_from=5)
    pair_of_three = symmetry([(400, 500), (0, 100)], split_from=3, d=0.0001)
    kept, dropped = drop_covered_groups([whole, repeat, shifted, three, pair_of_three], 0.5)
    # the repeat goes (covered by the whole one); the pair goes (covered by the larger
    # group, whatever its own d_ICP); the shifted group and the larger group stay
    assert kept == [whole, shifted, three] and dropped == 2
    # a group never removes a hypothesis accepted whole
    kept, dropped = drop_covered_groups([symmetry([(0, 100), (200, 300)]), three], 0.5)
    assert len(kept) == 2 and dropped == 0


def test_verification_rejections(scene):
    cloud, _, _ = scene
    regions = [part_points(cloud, k) for k in range(4)]
    assert verify_regions(cloud.points, regions[:1]).reason == "single region"
    assert verify_regions(cloud.points, regions[:3], max_regions=2).reason == "too many regions"
    outcome = verify_regions(cloud.points, [regions[0], regions[3]], delta_sim=0.005)
    assert outcome.reason == "d_icp above delta_sim" and not outcome.accepted
    # independent reference: the near miss really is farther than the bound
    assert icp_distance(cloud.points[regions[0]], cloud.points[regions[3]]) > 0.005
    line = np.flatnonzero(cloud.part >= 0)[:2]
    assert verify_regions(cloud.points, [line, regions[0]]).reason == "degenerate region"


# ------------------------------------------------------------------ end to end
def test_detected_symmetries_pass_their_own_icp_check(detection):
    assert detection.symmetries, "the invariant descriptor should find the copies"
    points = detection.cloud.points
    delta = detection.params["delta_sim"]
    # the scene's copies are separate pieces: d_ICP compares their subdivision samples
    pieces = PieceSampler.from_cloud(detection.shape, detection.cloud)
    for symmetry in detection.symmetries:
        regions = symmetry.regions
        assert 2 <= len(regions) <= detection.params["max_regions"]
        clouds = [points[r] if (found := pieces.samples(r)) is None else found for r in regions]
        for i in range(len(regions)):
            for j in range(i + 1, len(regions)):
                value = icp_distance(clouds[i], clouds[j], seed=detection.params["seed"])
                if i == 0:  # region 0 onto each copy: ICP's d_ICP itself
                    assert value == pytest.approx(symmetry.pairwise[i, j], abs=1e-12)
                else:  # the others may be the bound under composed maps (compose_pairs)
                    assert value <= symmetry.pairwise[i, j] + 1e-12
                assert value <= delta
        growth = symmetry.growth
        assert growth is not None and np.nanmax(growth.pairwise) <= detection.params["grow_delta"]
        # consistent growth: the copies are images of grown region 0 (seeds need not be
        # kept whole) and disjoint; each still holds most of its seed
        union = np.concatenate(growth.regions)
        assert len(union) == len(np.unique(union))
        for grown, region in zip(growth.regions, regions, strict=True):
            assert len(np.intersect1d(region, grown)) >= 0.5 * len(region)


def test_detection_record_is_deterministic_json(detection, l_bracket):
    again = detect(
        scene_shape(l_bracket),
        model=invariant_descriptor,
        params=detection.params,
        n_points=4096,
        n_centres=48,
        sizes=(384, 768),
        seed=1,
    )
    first = json.dumps(detection_record(detection), sort_keys=True, allow_nan=False)
    assert first == json.dumps(detection_record(again), sort_keys=True, allow_nan=False)
    record = json.loads(first)
    # accepted hypotheses, less those merged into whole symmetries, plus the merged groups
    merged = record["counts"]["merge"]
    assert record["counts"]["accepted"] - merged["merged"] + merged["groups"] == len(record["symmetries"]) >= 1
    for symmetry in record["symmetries"]:
        assert len(symmetry["transforms"]) == len(symmetry["regions"]) - 1
        assert all(max(r) < record["input"]["n_points"] for r in symmetry["regions"])


def test_group_recall_of_constructed_groups(detection):
    cloud = detection.cloud
    gt = {"groups": [{"parts": [10, 11, 12]}, {"parts": [13, 99]}]}
    groups = gt_part_groups(gt, cloud.meta["part_ids"])
    assert groups == [[0, 1, 2], [3]]
    copies = [[part_points(cloud, 0)[:50], part_points(cloud, 2)[:50]]]
    recall, recovered = group_recall(copies, cloud.part, groups)
    assert recovered == [True, False] and recall == 0.5
    mixed = [
        [
            part_points(cloud, 0)[:50],
            np.concatenate([part_points(cloud, 1)[:10], part_points(cloud, 3)[:40]]),
        ]
    ]
    assert group_recall(mixed, cloud.part, groups)[1] == [False, False]
    # the end-to-end run finds the copies (the integrator's recall test does this with trained weights)
    assert group_recall([s.regions for s in detection.symmetries], cloud.part, groups)[1][0]


def _messy_shape():
    box = trimesh.creation.box((1.0, 0.6, 0.4))
    open_box = trimesh.Trimesh(
        box.vertices + (2.0, 0, 0), box.faces[2:], process=False
    )  # two faces missing
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    sphere.apply_translation((0.0, 2.0, 0.0))
    # a non-manifold fan: three triangles sharing one edge
    fan_vertices = np.array(
        [[0, 0, 0], [0, 0, 1], [1, 0, 0.5], [-1, 0, 0.5], [0, 1, 0.5]], float
    ) + (2.0, 2.0, 0)
    fan_faces = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4]])
    vertices = np.concatenate([box.vertices, open_box.vertices, sphere.vertices, fan_vertices])
    offsets = np.cumsum([0, len(box.vertices), len(open_box.vertices), len(sphere.vertices)])
    faces = np.concatenate(
        [box.faces, open_box.faces + offsets[1], sphere.faces + offsets[2], fan_faces + offsets[3]]
    )
    return shape_from_arrays(vertices, faces, source="messy")


def test_messy_mesh_runs():
    result = detect(
        _messy_shape(),
        model=invariant_descriptor,
        params={"grow_steps": 10},
        n_points=2000,
        n_centres=32,
        sizes=(128, 256),
    )
    record = detection_record(result)
    assert record["input"]["n_points"] == 2000
    assert len(result.labels) == 64


def test_unknown_parameter_is_an_input_error():
    from partsym.errors import InputError

    with pytest.raises(InputError, match="unknown detect parameter"):
        detection_params({"delta": 1})


def test_gathered_patches_are_size_major(scene):
    cloud, _, patches = scene
    coordinates = gather_patches(cloud.points, patches)
    sizes, positions = patch_rows(patches)
    assert coordinates.shape == (2 * len(patches.centres), patches.n_fps, 3)
    row = len(patches.centres) + 5
    assert sizes[row] == 256 and positions[row] == 5
    assert np.array_equal(coordinates[row], cloud.points[patches.index[256][5]])


def test_a_cluster_of_most_patches_is_clustered_again(tmp_path):
    # an 8-vertex cube at sampling seed 0: excess-of-mass keeps one cluster of
    # 719 of the 768 patches (the flat discs of all faces and more), whose regions
    # run into one; clustered again on its own rows it falls apart into the faces'
    from partsym.detect.detector import detect

    vertices = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1"
    triangles = [(1, 3, 2), (1, 4, 3), (5, 6, 7), (5, 7, 8), (1, 2, 6), (1, 6, 5),
                 (2, 3, 7), (2, 7, 6), (3, 4, 8), (3, 8, 7), (4, 1, 5), (4, 5, 8)]  # fmt: skip
    lines = [vertices] + [f"f {a} {b} {c}" for a, b, c in triangles]
    path = tmp_path / "cube.obj"
    path.write_text("\n".join(lines) + "\n")
    whole = detect(path, seed=0, n_jobs=2, grow=False, params={"hdbscan": {"max_cluster_share": 1.0}})
    split = detect(path, seed=0, n_jobs=2)
    for detection, limit in ((whole, None), (split, 0.5)):
        sizes = np.bincount(detection.labels[detection.labels >= 0])
        if limit is None:
            assert sizes.max() > 0.5 * len(detection.labels)
        else:
            assert sizes.max() <= limit * len(detection.labels) and len(sizes) > 2
    # noise stays noise: a split only relabels rows of the cluster it splits
    assert np.all(split.labels[whole.labels < 0] < 0)
    # and the detection is the six faces, each grown over at least 90 % of its face
    cube_face = split.cloud.face // 2
    points_per_face = np.bincount(cube_face, minlength=6)
    (found,) = [s for s in split.symmetries if len(s.regions) == 6]
    best_face = [np.bincount(cube_face[r], minlength=6) for r in found.growth.regions]
    assert sorted(int(np.argmax(b)) for b in best_face) == list(range(6))
    assert min(b.max() / points_per_face[np.argmax(b)] for b in best_face) >= 0.9


def test_small_separate_copies_are_found_through_the_mesh(l_bracket):
    # four brackets (two mirrored) beside a large slab: ~120 cloud points each,
    # below the smallest patch size and too sparse for d_ICP on their cloud
    # points; given the mesh, detect compares their pieces' subdivision samples
    parts = []
    for i, matrix in enumerate([np.eye(3), ROTATE_Z, REFLECT_X, REFLECT_X @ ROTATE_Z]):
        transform = np.eye(4)
        transform[:3, :3], transform[:3, 3] = matrix, (1.5 * i, 3.0, 0.0)
        parts.append(l_bracket(0.6, 0.4, 0.3).apply_transform(transform))
    parts.append(trimesh.creation.box((3.0, 3.0, 0.2)))
    mesh = trimesh.util.concatenate(parts)
    face_part = np.repeat(np.arange(len(parts)), [len(p.faces) for p in parts])
    shape = shape_from_arrays(mesh.vertices, mesh.faces, face_part=face_part,
                              part_names=list("abcds"), part_ids=[0, 1, 2, 3, 4], source="small")  # fmt: skip
    options = {"model": invariant_descriptor, "n_points": 4096, "n_centres": 48,
               "sizes": (256, 512), "grow": False}  # fmt: skip
    found = detect(shape, **options)
    assert found.counts["piece_sampled"] >= 1
    copies = [
        s for s in found.symmetries
        if sorted(np.unique(found.cloud.part[np.concatenate(s.regions)])) == [0, 1, 2, 3]
    ]  # fmt: skip
    assert len(copies) == 1 and len(copies[0].regions) == 4
    for region in copies[0].regions:
        (part,) = np.unique(found.cloud.part[region])
        assert len(region) == np.count_nonzero(found.cloud.part == part) < 256  # whole, small
    assert np.nanmax(copies[0].pairwise) <= 0.005
    assert copies[0].whole_pieces == [True] * 4
    record = detection_record(found)["symmetries"][found.symmetries.index(copies[0])]
    assert record["whole_pieces"] == [True] * 4
    # the same cloud without its mesh: the copies' cloud points are too sparse
    alone = detect(found.cloud, **options)
    assert alone.counts["piece_sampled"] == 0
    assert all(s.whole_pieces is None for s in alone.symmetries)
    assert not any(set(np.unique(alone.cloud.part[np.concatenate(s.regions)])) <= {0, 1, 2, 3}
                   for s in alone.symmetries)  # fmt: skip


def test_more_separate_copies_than_max_regions_are_one_symmetry(l_bracket):
    # 36 equal brackets on a grid: more copies than max_regions (30), which bounds
    # the hypotheses of patch clusters, not those of a mesh's pieces
    parts = [l_bracket(0.6, 0.4, 0.3).apply_translation((1.2 * (i % 6), 1.2 * (i // 6), 0.0))
             for i in range(36)]  # fmt: skip
    mesh = trimesh.util.concatenate(parts)
    face_part = np.repeat(np.arange(36), [len(p.faces) for p in parts])
    shape = shape_from_arrays(mesh.vertices, mesh.faces, face_part=face_part,
                              part_names=[f"b{i}" for i in range(36)], part_ids=list(range(36)),
                              source="grid")  # fmt: skip
    found = detect(shape, model=invariant_descriptor, n_points=8192, n_centres=48,
                   sizes=(256, 512), grow=False)  # fmt: skip
    assert found.params["max_regions"] == 30
    largest = max(found.symmetries, key=lambda s: len(s.regions))
    assert len(largest.regions) == 36
    assert sorted(int(np.unique(found.cloud.part[r])[0]) for r in largest.regions) == list(range(36))
    assert np.nanmax(largest.pairwise) <= 0.005


def test_claimed_groups_by_hand():
    from partsym.detect.recall import claimed_groups

    # Five parts of 10 points each (points 10 p .. 10 p + 9), and 10 points of none.
    part = np.concatenate([np.repeat(np.arange(5), 10), np.full(10, -1)])
    points = [np.arange(10 * p, 10 * p + 10) for p in range(5)]
    groups = [[0, 1, 2, 3], [3, 4]]
    # Three of four legs, each whole: 3 >= 0.75 * 4. The pair is not claimed.
    assert claimed_groups([[points[0], points[1], points[2]]], part, groups) == [True, False]
    # Two legs only: 2 < 3.
    assert claimed_groups([[points[0], points[1]]], part, groups) == [False, False]
    # A region holding half a part (5 of 10 points) does not hold most of it.
    half = points[2][:5]
    assert claimed_groups([[points[0], points[1], half]], part, groups) == [False, False]
    assert claimed_groups([[points[0], points[1], points[2][:6]]], part, groups) == [True, False]
    # One region over three legs claims one of them: each part by a distinct region.
    over = np.concatenate(points[:3])
    assert claimed_groups([[over, points[3]]], part, groups) == [False, False]
    # Claims of two symmetries do not add up: one symmetry must claim them.
    assert claimed_groups([[points[0], points[1]], [points[2], points[3]]], part, groups) == [False, False]
    # Regions spilling over the unlabelled points still claim; the pair needs both.
    spill = np.concatenate([points[4], np.arange(50, 60)])
    assert claimed_groups([[points[3], spill]], part, groups) == [False, True]
    assert claimed_groups([], part, groups) == [False, False]
    assert claimed_groups([[points[0]]], part, []) == []
    # A part of a group without any point in the cloud is never claimed.
    assert claimed_groups([[points[0], points[1]]], part, [[0, 1, 7]]) == [False]
    assert claimed_groups([[points[0], points[1]]], part, [[0, 1], [6, 7]]) == [True, False]
