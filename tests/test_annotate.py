"""Part-level ground truth: grouping by threshold, pairwise scores, calibration."""

from __future__ import annotations

import numpy as np
import pytest

from partsym.annotate import (
    PairScores,
    calibrate_threshold,
    constructed_groups,
    pair_scores,
    sample_part_clouds,
    threshold_groups,
)

# Parts 0-1-2 chained below 0.004 (0 and 2 only through 1), 3-4 at 0.003, 5 alone.
D = np.full((6, 6), 0.1)
np.fill_diagonal(D, 0.0)
for a, b, value in [(0, 1, 0.002), (1, 2, 0.004), (3, 4, 0.003), (0, 2, 0.02)]:
    D[a, b] = D[b, a] = value


def test_threshold_groups_are_components():
    assert threshold_groups(D, 0.005) == [[0, 1, 2], [3, 4]]
    assert threshold_groups(D, 0.0035) == [[0, 1], [3, 4]]
    assert threshold_groups(D, 0.001) == []
    assert threshold_groups(D, 1.0) == [[0, 1, 2, 3, 4, 5]]


def test_pair_scores_cases():
    truth = [[0, 1, 2], [3, 4]]
    perfect = pair_scores(truth, truth)
    assert perfect == PairScores(4, 0, 0) and perfect.f1 == 1.0
    empty = pair_scores([], truth)
    assert empty.precision == 1.0 and empty.recall == 0.0 and empty.f1 == 0.0
    merged = pair_scores([[0, 1, 2, 3, 4]], truth)  # under-segmentation: 10 pairs, 4 true
    assert (merged.true_positive, merged.false_positive, merged.false_negative) == (4, 6, 0)
    split = pair_scores([[0, 1], [3, 4]], truth)  # over-segmentation loses (0,2), (1,2)
    assert split.precision == 1.0 and split.recall == pytest.approx(0.5)
    assert pair_scores([], []).f1 == 1.0


def test_calibration_prefers_the_separating_threshold():
    truth = [[0, 1, 2], [3, 4]]
    threshold, sweep = calibrate_threshold(
        [D], [truth], np.array([0.001, 0.003, 0.0045, 0.05, 0.5])
    )
    assert threshold == 0.0045
    assert [row["threshold"] for row in sweep] == sorted(row["threshold"] for row in sweep)


def test_synthetic_chair_parts_against_constructed_groups(tmp_path):
    from partsym.datasets import synthetic
    from partsym.icp import icp_distance_matrix
    from partsym.io import load_partnet_shape

    spec = synthetic.plan(categories=("Chair",), per_category=1, seed=0)[0]
    directory = synthetic.write_shape(synthetic.generate_shape(spec), tmp_path)
    shape = load_partnet_shape(directory)
    truth = constructed_groups(directory, shape.part_ids)
    assert truth and all(len(g) >= 2 for g in truth)
    clouds = sample_part_clouds(shape, 1024, seed=0)
    assert len(clouds) == len(shape.part_names) and all(c.shape == (1024, 3) for c in clouds)
    matrix = icp_distance_matrix(clouds, n_jobs=2)
    scores = pair_scores(threshold_groups(matrix, 0.005), truth)
    # Copies are found; near-misses may merge (d_ICP is scale invariant), so only recall is firm.
    assert scores.recall >= 0.9
