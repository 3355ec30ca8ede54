"""Agreement of the d_ICP part ground truth with the generator's constructed groups.

Run: .venv/bin/python scripts/annotation_agreement.py [--per-category 2] [--seed 0] [--delta 0.005]

For each synthetic shape: sample every leaf part (1024 points), compute the part
d_ICP matrix, group parts at ``--delta`` (connected components, DESIGN §5) and
print pairwise precision/recall against ``gt_groups.json``; then the threshold of
a sweep that maximises the pooled F1 over all shapes printed.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

from partsym.annotate.groups import calibrate_threshold, pair_scores, threshold_groups
from partsym.annotate.parts import constructed_groups, sample_part_clouds
from partsym.datasets import synthetic
from partsym.icp.align import icp_distance_matrix
from partsym.io import load_partnet_shape


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-category", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--delta", type=float, default=0.005)
    args = parser.parse_args()

    matrices, truths = [], []
    with tempfile.TemporaryDirectory() as root:
        for spec in synthetic.plan(per_category=args.per_category, seed=args.seed):
            directory = synthetic.write_shape(synthetic.generate_shape(spec), root)
            shape = load_partnet_shape(directory)
            truth = constructed_groups(directory, shape.part_ids)
            matrix = icp_distance_matrix(sample_part_clouds(shape, 1024, seed=0), n_jobs=2)
            scores = pair_scores(threshold_groups(matrix, args.delta), truth)
            print(
                f"{spec.anno_id:26s} parts {len(shape.part_ids):3d}  "
                f"precision {scores.precision:.2f}  recall {scores.recall:.2f}"
            )
            matrices.append(matrix)
            truths.append(truth)
    threshold, sweep = calibrate_threshold(matrices, truths, np.geomspace(5e-4, 5e-2, 25))
    best = next(row for row in sweep if row["threshold"] == threshold)
    print(
        f"best pooled F1 {best['f1']:.2f} at delta {threshold:.4f} "
        f"(precision {best['precision']:.2f}, recall {best['recall']:.2f})"
    )


if __name__ == "__main__":
    main()
