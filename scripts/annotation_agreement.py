"""Agreement of the d_ICP part ground truth with the generator's constructed groups.

Run: .venv/bin/python scripts/annotation_agreement.py [--per-category 6] [--seed 0]
     [--categories Chair,Table] [--delta D] [--jobs 2] [--explain 3]

For each synthetic shape (generated with the d_ICP separation check where
``synthetic.SEPARATED_CATEGORIES`` asks for it; the draws and the seconds are printed):
sample every leaf part (``annotate.points_per_part``
points, the config default), compute the part d_ICP matrix and compare the
threshold groups (connected components, docs/design.md §5) with ``gt_groups.json``.
Per category, δ_sym is calibrated on the train + val shapes as the workflow does
(best pooled pairwise F1 over the config's ``annotate.calibration_grid``, or
``--delta`` for every category), and the pooled pairwise precision / recall are
printed per split, with the *margin*: the smallest between-group d_ICP minus the
largest within-group d_ICP over the split's shapes (positive: one threshold
separates every constructed group exactly). ``--explain K`` also names, per shape,
the K farthest pairs of one group and the K closest pairs of different groups (the
pairs that set the margin), by their PartNet names.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from partsym.annotate.groups import (
    PairScores,
    calibrate_threshold,
    pair_scores,
    separation_margin,
    threshold_groups,
)
from partsym.annotate.parts import constructed_groups, sample_part_clouds
from partsym.constants import config_defaults
from partsym.datasets import synthetic
from partsym.icp.align import icp_distance_matrix
from partsym.io import load_partnet_shape

SPLITS = ("train", "val", "test")


def margin_pairs(
    matrix: np.ndarray, truth: list[list[int]], names: list[str], count: int
) -> list[str]:
    """The ``count`` farthest same-group and closest other-group pairs, as lines.

    Parameters
    ----------
    matrix : (n, n) float
        Part d_ICP.
    truth : list of list of int
        Constructed groups.
    names : list of str
        Part names, for the lines.
    count : int
        Pairs of each kind; none when 0.

    Returns
    -------
    list of str
    """
    if count <= 0:
        return []
    n = len(matrix)
    label = -1 - np.arange(n)
    for g, members in enumerate(truth):
        label[members] = g
    i, j = np.triu_indices(n, 1)
    same = label[i] == label[j]
    lines = []
    for kind, mask, order in (("within", same, -1), ("between", ~same, 1)):
        picked = np.flatnonzero(mask)
        picked = picked[np.argsort(order * matrix[i[picked], j[picked]], kind="stable")][:count]
        lines += [
            f"{kind:7s} {matrix[i[k], j[k]]:.4f}  {names[i[k]]}[{i[k]}] ~ {names[j[k]]}[{j[k]}]"
            for k in picked
        ]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-category", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--categories", default=",".join(synthetic.CATEGORIES))
    parser.add_argument(
        "--delta", type=float, default=None, help="fixed δ_sym (default: calibrate)"
    )
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument(
        "--explain", type=int, default=0, help="name the K pairs per shape that set the margin"
    )
    args = parser.parse_args()
    annotate = config_defaults("annotate")
    grid = annotate["calibration_grid"]
    candidates = np.geomspace(grid["start"], grid["stop"], grid["num"])

    records: dict[str, list[tuple[str, np.ndarray, list[list[int]]]]] = {}
    with tempfile.TemporaryDirectory() as root:
        specs = synthetic.plan(
            args.categories.split(","), per_category=args.per_category, seed=args.seed
        )
        for spec in specs:
            started = time.perf_counter()
            generated = synthetic.generate_shape(spec)
            seconds = time.perf_counter() - started
            directory = synthetic.write_shape(generated, root)
            shape = load_partnet_shape(directory)
            truth = constructed_groups(directory, shape.part_ids)
            clouds = sample_part_clouds(shape, annotate["points_per_part"], seed=0)
            matrix = icp_distance_matrix(clouds, n_jobs=args.jobs)
            records.setdefault(spec.category, []).append((spec.split, matrix, truth))
            within, between = separation_margin(matrix, truth)
            print(
                f"{spec.anno_id:26s} {spec.split:5s} parts {len(shape.part_ids):3d}  "
                f"within max {within:.4f}  between min {between:.4f}  "
                f"(drawn {generated.attempts}x, {seconds:.1f} s)",
                flush=True,
            )
            for line in margin_pairs(matrix, truth, shape.part_names, args.explain):
                print("    " + line, flush=True)
    print()
    print("category          δ_sym   split  shapes precision recall  within  between  margin")
    for category, rows in records.items():
        calibration = [(m, t) for split, m, t in rows if split != "test"]
        if args.delta is not None:
            delta = args.delta
        elif calibration:
            delta, _ = calibrate_threshold(
                [m for m, _ in calibration], [t for _, t in calibration], candidates
            )
        else:
            delta = float("nan")
        for split in SPLITS:
            chosen = [(m, t) for s, m, t in rows if s == split]
            if not chosen:
                continue
            total = PairScores(0, 0, 0)
            for matrix, truth in chosen:
                total = total + pair_scores(threshold_groups(matrix, delta), truth)
            margins = [separation_margin(m, t) for m, t in chosen]
            within = max(w for w, _ in margins)
            between = min(b for _, b in margins)
            print(
                f"{category:17s} {delta:.4f}  {split:5s}  {len(chosen):6d} "
                f"{total.precision:9.2f} {total.recall:6.2f}  {within:.4f}  {between:.4f}  "
                f"{between - within:+.4f}"
            )


if __name__ == "__main__":
    main()
