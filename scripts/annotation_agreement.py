"""Agreement of the d_ICP part ground truth with the generator's constructed groups.

Run: .venv/bin/python scripts/annotation_agreement.py [--per-category 2] [--seed 0] [--delta D]

For each synthetic shape: sample every leaf part (``annotate.points_per_part``
points, the config default), compute the part d_ICP matrix, group parts at
``--delta`` (connected components, docs/design.md §5; default δ_sim,
:data:`partsym.constants.DELTA_SIM`) and print pairwise precision/recall against
``gt_groups.json``; then the threshold of a sweep over the config's
``annotate.calibration_grid`` that maximises the pooled F1 over all shapes printed.
"""

from __future__ import annotations

import argparse
import tempfile

import numpy as np

from partsym.annotate.groups import calibrate_threshold, pair_scores, threshold_groups
from partsym.annotate.parts import constructed_groups, sample_part_clouds
from partsym.constants import DELTA_SIM, config_defaults
from partsym.datasets import synthetic
from partsym.icp.align import icp_distance_matrix
from partsym.io import load_partnet_shape


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-category", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--delta", type=float, default=DELTA_SIM)
    args = parser.parse_args()
    annotate = config_defaults("annotate")
    grid = annotate["calibration_grid"]

    matrices, truths = [], []
    with tempfile.TemporaryDirectory() as root:
        for spec in synthetic.plan(per_category=args.per_category, seed=args.seed):
            directory = synthetic.write_shape(synthetic.generate_shape(spec), root)
            shape = load_partnet_shape(directory)
            truth = constructed_groups(directory, shape.part_ids)
            clouds = sample_part_clouds(shape, annotate["points_per_part"], seed=0)
            matrix = icp_distance_matrix(clouds, n_jobs=2)
            scores = pair_scores(threshold_groups(matrix, args.delta), truth)
            print(
                f"{spec.anno_id:26s} parts {len(shape.part_ids):3d}  "
                f"precision {scores.precision:.2f}  recall {scores.recall:.2f}"
            )
            matrices.append(matrix)
            truths.append(truth)
    threshold, sweep = calibrate_threshold(
        matrices, truths, np.geomspace(grid["start"], grid["stop"], grid["num"])
    )
    best = next(row for row in sweep if row["threshold"] == threshold)
    print(
        f"best pooled F1 {best['f1']:.2f} at delta {threshold:.4f} "
        f"(precision {best['precision']:.2f}, recall {best['recall']:.2f})"
    )


if __name__ == "__main__":
    main()
