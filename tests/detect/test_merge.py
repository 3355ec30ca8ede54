"""partsym.detect.merge: merging hypotheses into whole symmetries, and describing a map.

References are analytic: copies of one asymmetric blob placed by known rotations,
reflections and translations; the merged transforms must be those maps and the
group the one that made the copies.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from partsym.detect.detector import Symmetry, cloud_spacing
from partsym.detect.groups import identify_group
from partsym.detect.merge import (
    composed_alignment,
    describe_transform,
    merge_symmetries,
    region_transforms,
)
from partsym.detect.verify import verify_regions


def _rotation(axis, degrees) -> np.ndarray:
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = np.deg2rad(degrees)
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _affine(linear, translation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = linear, translation
    return m


def _blob(rng, n=400) -> np.ndarray:
    """An asymmetric surface-like blob: a bent, tapered strip (no self-symmetry)."""
    u, v = rng.uniform(0, 1, n), rng.uniform(-1, 1, n)
    return np.stack([0.3 + 0.25 * u, 0.05 * v * (1 + u), 0.04 * u**2 + 0.02 * v], axis=1)


def _copies(maps, seed=0):
    """Copies of one blob under the 4x4 ``maps``: the cloud and the region index arrays."""
    blob = _blob(np.random.default_rng(seed))
    parts = [blob @ m[:3, :3].T + m[:3, 3] for m in maps]
    points = np.concatenate(parts)
    starts = np.cumsum([0] + [len(p) for p in parts])
    return points, [np.arange(starts[i], starts[i + 1]) for i in range(len(parts))]


def _verified(points, regions, members) -> Symmetry:
    chosen = [regions[k] for k in members]
    outcome = verify_regions(points, chosen, restarts=30, seed=0, n_jobs=1)
    assert outcome.accepted, outcome.reason
    return Symmetry(chosen, outcome.pairwise, outcome.alignments, clusters=[members[0]])


# ------------------------------------------------------------- describing a map
def test_describe_rotation_about_an_offset_axis():
    point = np.array([0.2, -0.1, 0.0])
    rotation = _rotation([0, 0, 1], 72)
    translation = point - rotation @ point  # x -> R (x - p) + p
    m = _affine(rotation, translation + [0, 0, 0])
    points, regions = _copies([np.eye(4), m])
    described = describe_transform(composed_alignment(points, regions[0], regions[1], m))
    assert described["kind"] == "rotation"
    assert described["angle_deg"] == pytest.approx(72, abs=1e-6)
    np.testing.assert_allclose(described["axis"], [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(described["point"], point, atol=1e-9)
    assert abs(described["slide"]) < 1e-9 and described["scale"] == pytest.approx(1)


def test_describe_reflection_translation_and_scale():
    normal = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    mirror = _affine(np.eye(3) - 2 * np.outer(normal, normal), 2 * 0.15 * normal)
    shift = _affine(np.eye(3), [0.0, 0.4, 0.0])
    grown = _affine(1.5 * np.eye(3), [0.0, 0.0, 0.3])
    points, regions = _copies([np.eye(4), mirror, shift, grown])
    pieces = [describe_transform(composed_alignment(points, regions[0], regions[k], m))
              for k, m in ((1, mirror), (2, shift), (3, grown))]  # fmt: skip
    assert pieces[0]["kind"] == "reflection"
    np.testing.assert_allclose(pieces[0]["normal"], normal, atol=1e-9)
    assert pieces[0]["offset"] == pytest.approx(0.15) and pieces[0]["slide"] < 1e-9
    assert pieces[1]["kind"] == "translation"
    np.testing.assert_allclose(pieces[1]["translation"], [0, 0.4, 0], atol=1e-9)
    assert pieces[2]["scale"] == pytest.approx(1.5)


def _group(points, regions, alignments):
    """The group named from the merged copies."""
    return identify_group(points, regions, region_transforms(alignments), cloud_spacing(points))


# --------------------------------------------------------------------- merging
@pytest.mark.parametrize("n_jobs", [1, 2])
def test_hypotheses_sharing_copies_merge_into_the_whole_group(n_jobs):
    # with two jobs the links and the candidate merges are found in forked workers:
    # the first merge that holds, in order, is taken, as one process takes it
    maps = [_affine(_rotation([0, 0, 1], 60 * k), np.zeros(3)) for k in range(6)]
    # Six rotated copies, and far away two mirrored copies of another blob.
    points, regions = _copies(maps, seed=1)
    mirror = _affine(np.diag([-1.0, 1, 1]), [3.0, 0, 0])
    far_points, far = _copies(
        [_affine(np.eye(3), [3.0, 1.0, 0]), mirror @ _affine(np.eye(3), [3.0, 1.0, 0])], seed=5
    )
    points = np.concatenate([points, far_points])
    far = [r + len(points) - len(far_points) for r in far]
    first = _verified(points, regions, [0, 1, 2])
    second = _verified(points, regions, [2, 3, 4, 5])
    other = _verified(points, [regions[1], regions[4]], [0, 1])  # shares copies 1 and 4
    inner = _verified(points, [regions[0][:150], regions[3][:150]], [0, 1])  # inside copies 0, 3
    separate = _verified(points, far, [0, 1])
    other.clusters, inner.clusters, separate.clusters = [7], [8], [9]
    merged, counts = merge_symmetries(
        points, [first, separate, second, other, inner], n_jobs=n_jobs
    )
    assert counts == {"merged": 4, "groups": 1, "refused": 0}
    assert len(merged) == 2 and merged[1] is separate  # the merged one takes the first's place
    whole = merged[0]
    assert whole.merged_from == [[0], [2], [7], [8]] and whole.clusters == [0, 2, 7, 8]
    assert [r.tolist() for r in whole.regions] == [r.tolist() for r in regions]
    # Copy k is reached through the composition of the hypotheses' transforms.
    for k, alignment in enumerate(whole.alignments, start=1):
        np.testing.assert_allclose(alignment.matrix, maps[k][:3, :3], atol=0.05)
        assert alignment.distance < 1e-3
    assert np.isfinite(whole.pairwise).all() and whole.pairwise.max() < 5e-3
    np.testing.assert_array_equal(whole.pairwise, whole.pairwise.T)
    group = _group(points, whole.regions, whole.alignments)
    assert group.name == "cyclic C6" and group.order == 6


def _tips_and_bases():
    """Five rotated blobs; one hypothesis over their tips, one over three of their bases."""
    maps = [_affine(_rotation([0, 0, 1], 72 * k), np.zeros(3)) for k in range(5)]
    points, regions = _copies(maps, seed=3)
    radial = np.linalg.norm(points[:, :2], axis=1)
    tips = [r[radial[r] > 0.43] for r in regions]
    bases = [r[radial[r] <= 0.43] for r in regions]
    tip_symmetry = _verified(points, tips, [0, 1, 2, 3, 4])
    base_symmetry = _verified(points, [bases[k] for k in (0, 2, 3)], [0, 1, 2])
    return points, regions, bases, tip_symmetry, base_symmetry


def test_disjoint_parts_moved_by_the_same_transforms_merge_copy_by_copy():
    """Tips of five rotated blobs in one hypothesis, their bases in another."""
    points, regions, bases, tip_symmetry, base_symmetry = _tips_and_bases()
    base_symmetry.clusters = [1]
    merged, counts = merge_symmetries(points, [tip_symmetry, base_symmetry])
    assert counts["groups"] == 1 and len(merged) == 1
    whole = merged[0]
    # Tip and base together: the whole copy; the bases of copies 1 and 4, which no
    # hypothesis found, carried there by the composed transforms.
    assert [r.tolist() for r in whole.regions] == [r.tolist() for r in regions]
    assert whole.pairwise.max() < 1e-6
    group = _group(points, whole.regions, whole.alignments)
    assert group.name == "cyclic C5" and group.order == 5


def test_a_part_that_is_not_there_in_another_copy_refuses_the_merge():
    points, regions, bases, tip_symmetry, base_symmetry = _tips_and_bases()
    keep = np.setdiff1d(np.arange(len(points)), bases[1])  # copy 1 has no base
    renumber = np.full(len(points), -1)
    renumber[keep] = np.arange(len(keep))
    for symmetry in (tip_symmetry, base_symmetry):
        symmetry.regions = [renumber[r] for r in symmetry.regions]
    merged, counts = merge_symmetries(points[keep], [tip_symmetry, base_symmetry])
    assert counts == {"merged": 0, "groups": 0, "refused": 1} and len(merged) == 2


def test_transforms_that_do_not_compose_are_not_merged():
    maps = [_affine(_rotation([0, 0, 1], 90 * k), np.zeros(3)) for k in range(4)]
    points, regions = _copies(maps, seed=2)
    first = _verified(points, regions, [0, 1])
    second = _verified(points, regions, [1, 2, 3])
    wrong = replace(second.alignments[0], matrix=_rotation([1, 0, 0], 90))
    broken = replace(second, alignments=[wrong, *second.alignments[1:]])
    merged, counts = merge_symmetries(points, [first, broken])
    assert counts == {"merged": 0, "groups": 0, "refused": 1}
    assert merged == [first, broken]
    # refusals are counted as one process counts them, whatever the workers
    assert merge_symmetries(points, [first, broken], n_jobs=2)[1] == counts
    merged, counts = merge_symmetries(points, [first, second], min_overlap=1.01)
    assert counts["groups"] == 0 and len(merged) == 2  # no region lies in another


@pytest.mark.parametrize("reflection", [False, True])
@pytest.mark.parametrize("scale", [None, 1.0])
def test_fit_similarity_recovers_a_known_map_far_from_the_origin(reflection, scale):
    from partsym.detect.merge import fit_similarity

    rng = np.random.default_rng(6)
    linear = _rotation([1, 2, 3], 50) @ (np.diag([-1.0, 1, 1]) if reflection else np.eye(3))
    factor = 1.0 if scale == 1.0 else 1.7
    truth = _affine(factor * linear, [40.0, -25.0, 10.0])
    source = rng.normal(size=(500, 3)) + [30.0, 30.0, -30.0]  # one-pass moments: offset data
    target = source @ truth[:3, :3].T + truth[:3, 3]
    fitted = fit_similarity(source, target, reflection, scale)
    np.testing.assert_allclose(fitted, truth, atol=1e-9)
    # the sign asked for wins over the data's: the best proper map for mirrored pairs
    other = fit_similarity(source, target, not reflection, scale)
    assert (np.linalg.det(other[:3, :3]) < 0) != reflection
