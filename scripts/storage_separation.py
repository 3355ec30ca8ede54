"""Why storage furniture fails the d_ICP separation check (issue 19, WIP branch).

Two tables, printed in one run:

* every pair of part templates that breaks the storage limits, over the first
  ``--attempts`` draws of ``--shapes`` storage shapes (count, smallest and largest
  d_ICP), and how many draws passed;
* plain boards (4096 area-uniform points, as the check samples): the resampling
  floor of a 1 x 0.5 board and its d_ICP against boards of other aspect and
  thickness, to size the differences a generator must build in;
* an aspect grid: boards 1 x r against 1 x f·r for r from 0.08 to 0.6. d_ICP is
  normalised by the largest extent, so narrow boards barely differ: at r <= 0.12
  even twice the width stays below the between limit (0.0055), at r = 0.2 it
  takes ~1.75x, at r >= 0.45 ~1.5x.

    .venv/bin/python scripts/storage_separation.py --shapes 4 --attempts 6
"""

from __future__ import annotations

import argparse
import collections

import trimesh

import partsym.datasets.assembly as assembly
from partsym.datasets import synthetic
from partsym.icp.align import icp_distance


def failing_pairs(shapes: int, attempts: int) -> None:
    fails: collections.Counter = collections.Counter()
    values: dict = collections.defaultdict(list)
    draws = {"all": 0, "passed": 0}
    check = assembly.check_separation

    def recording(report, limits, names=None):
        draws["all"] += 1
        broken = False
        for g, value in enumerate(report.within):
            if value > limits.within:
                fails[("copies", names[g])] += 1
                values[("copies", names[g])].append(value)
                broken = True
        n = len(report.between)
        for i in range(n):
            for j in range(i + 1, n):
                bound = limits.near_miss if report.near_miss[i, j] else limits.between
                if report.between[i, j] < bound:
                    key = tuple(sorted((names[i], names[j])))
                    fails[key] += 1
                    values[key].append(report.between[i, j])
                    broken = True
        draws["passed"] += not broken
        return check(report, limits, names)

    assembly.check_separation = recording
    synthetic._MAX_ATTEMPTS = attempts
    for spec in synthetic.plan(["StorageFurniture"], shapes, seed=0):
        try:
            synthetic.generate_shape(spec)
            print(f"{spec.anno_id}: drawn")
        except RuntimeError:
            print(f"{spec.anno_id}: no draw passed in {attempts}")
    print(f"passed {draws['passed']} of {draws['all']} draws; failing pairs:")
    for key, count in fails.most_common():
        print(f"  {count:3d}  {' ~ '.join(key)}  d_ICP {min(values[key]):.4f}-{max(values[key]):.4f}")


def boards() -> None:
    def sample(mesh, seed):
        return trimesh.sample.sample_surface(mesh, 4096, seed=seed)[0]

    base = trimesh.creation.box((1.0, 0.5, 0.02))
    print(f"\nplain boards: floor of 1 x 0.5 x 0.02 {icp_distance(sample(base, 1), sample(base, 2), seed=0):.4f}")
    for side in (0.55, 0.6, 0.65, 0.7, 0.8, 1.0):
        other = trimesh.creation.box((1.0, side, 0.02))
        print(f"  against 1 x {side} x 0.02: {icp_distance(sample(base, 1), sample(other, 2), seed=0):.4f}")
    for thickness in (0.03, 0.04, 0.06):
        other = trimesh.creation.box((1.0, 0.5, thickness))
        print(f"  against 1 x 0.5 x {thickness}: {icp_distance(sample(base, 1), sample(other, 2), seed=0):.4f}")


def aspect_grid() -> None:
    """d_ICP of a 1 x r x 0.02 board against 1 x f·r x 0.02, and its own floor: how
    far apart in aspect two board templates must be to clear the between limit."""

    def sample(mesh, seed):
        return trimesh.sample.sample_surface(mesh, 4096, seed=seed)[0]

    factors = (1.3, 1.5, 1.7, 2.0)
    print("\naspect grid: r   floor  " + "  ".join(f"x{f:<5}" for f in factors))
    for r in (0.08, 0.12, 0.2, 0.3, 0.45, 0.6):
        board = trimesh.creation.box((1.0, r, 0.02))
        row = [icp_distance(sample(board, 1), sample(board, 2), seed=0)]
        for f in factors:
            other = trimesh.creation.box((1.0, min(r * f, 1.0), 0.02))
            row.append(icp_distance(sample(board, 1), sample(other, 2), seed=0))
        print(f"             {r:<4} " + "  ".join(f"{v:.4f}" for v in row), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--shapes", type=int, default=4)
    parser.add_argument("--attempts", type=int, default=6)
    args = parser.parse_args()
    failing_pairs(args.shapes, args.attempts)
    boards()
    aspect_grid()


if __name__ == "__main__":
    main()
