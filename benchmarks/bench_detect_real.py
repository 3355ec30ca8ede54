"""`partsym detect` on the real-mesh set: verified symmetries per mesh and model, previews kept.

For every mesh of the real-mesh set (:mod:`partsym.datasets.real`, built by
``benchmarks/bench_retrieval.py --real`` into ``results/cache/real``) and every
model asked for, runs the detection with the CLI's defaults (16384 points, 256
centres, sizes 512 1024 2048) and writes its outputs (``symmetries.json``, PLYs,
``preview.png``) to ``--out/<model>/<mesh>/``, so that the previews can be
opened. Prints per mesh the number of reference pairs within δ_sim (from the
retrieval cache, when built; "apart": those of two patches that share no point)
and per model the verified symmetries with at least two regions, and at the end
for each model on how many meshes *with* reference pairs within δ_sim (and with
such pairs apart) it found one, how many of its symmetries are likenesses or
continuous (:mod:`partsym.detect.significance`) and the group kinds of the others.

    .venv/bin/python benchmarks/bench_detect_real.py                       # the default model
    .venv/bin/python benchmarks/bench_detect_real.py --models descriptor pretrained-symml \
        --max-shapes 8
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch

from partsym.constants import DEFAULT_MODEL, DELTA_SIM
from partsym.datasets.real import read_manifest
from partsym.detect.detector import detect, verification_params
from partsym.detect.output import write_detection
from partsym.errors import InputError

REPO = Path(__file__).resolve().parents[1]


def reference_pairs(cache: Path, name: str) -> tuple[int, int] | None:
    """Pairs within δ_sim in the mesh's cached reference matrix, and how many of them
    are of two patches that share no point; None when the matrix is not built.

    Two overlapping patches within δ_sim (a patch and its neighbour on a plane or a
    cylinder) are one region to the detector, which joins neighbouring centres
    (``neighbourhood``), so only the disjoint pairs ask for two regions.
    """
    stored = cache / "retrieval" / f"{name}.npz"
    if not stored.exists():
        return None
    with np.load(stored) as data:
        matrix, patches = data["matrix"], data["patches"]
    rows, cols = np.triu_indices(len(matrix), 1)
    within = matrix[rows, cols] <= DELTA_SIM
    # the patches' points are rows of one cloud: a shared point is an equal row
    keys = [set(map(bytes, np.ascontiguousarray(p, dtype=np.float32))) for p in patches]
    pairs = zip(rows[within], cols[within], strict=True)
    apart = sum(keys[i].isdisjoint(keys[j]) for i, j in pairs)
    return int(within.sum()), int(apart)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--models", nargs="+", default=[DEFAULT_MODEL])
    parser.add_argument("--cache", default=str(REPO / "results/cache/real"))
    parser.add_argument("--out", default=str(REPO / "results/real_detect"))
    parser.add_argument("--max-shapes", type=int, default=None)
    parser.add_argument("--only", nargs="+", default=None, help="mesh names")
    parser.add_argument("--threads", type=int, default=2)
    rule = parser.add_mutually_exclusive_group()
    rule.add_argument(
        "--split", action="store_true", help="detect.split_rejected on (partsym detect --split)"
    )
    rule.add_argument(
        "--paper-rule",
        action="store_true",
        help="detect.split_fallback off (partsym detect --paper-rule)",
    )
    args = parser.parse_args()
    params = verification_params(args.split, args.paper_rule)
    torch.set_num_threads(args.threads)
    cache = Path(args.cache)
    entries = read_manifest(cache).meshes
    if args.only:
        entries = [e for e in entries if e["name"] in args.only]
    entries = entries[: args.max_shapes] if args.max_shapes else entries

    found: dict[str, list[tuple[tuple[int, int] | None, int]]] = {m: [] for m in args.models}
    # per model: symmetries, likenesses, continuous ones and the group kinds of the rest
    kinds: dict[str, Counter] = {m: Counter() for m in args.models}
    marked: dict[str, list[int]] = {m: [0, 0, 0, 0] for m in args.models}
    width = max(len(e["name"]) for e in entries)
    print(f"{'mesh':<{width}} {'ref':>4} {'apart':>5} "
          + " ".join(f"{m[:18]:>18}" for m in args.models))  # fmt: skip
    for entry in entries:
        pairs = reference_pairs(cache, entry["name"])
        cells = []
        for model in args.models:
            started = time.perf_counter()
            try:
                detection = detect(
                    cache / entry["file"], model=model, n_jobs=args.threads, params=params
                )
            except InputError as error:
                cells.append(f"{'failed':>18}")
                print(f"  {entry['name']} {model}: {error}")
                continue
            write_detection(detection, Path(args.out) / model / entry["name"])
            kept = sum(len(s.regions) >= 2 for s in detection.symmetries)
            found[model].append((pairs, kept))
            likenesses = [s for s in detection.symmetries if s.likeness]
            marked[model][0] += len(detection.symmetries)
            marked[model][1] += len(likenesses)
            marked[model][2] += bool(likenesses) and len(likenesses) == len(detection.symmetries)
            for s in detection.symmetries:
                if s.significance is not None and s.significance.continuous:
                    marked[model][3] += 1
                if not s.likeness and s.group is not None:
                    kinds[model][s.group.kind] += 1
            cells.append(f"{kept:>8} ({time.perf_counter() - started:>5.0f} s)")
        ref, apart = ("?", "?") if pairs is None else map(str, pairs)
        print(f"{entry['name']:<{width}} {ref:>4} {apart:>5} " + " ".join(cells), flush=True)
    print()
    for model, results in found.items():
        with_pairs = [kept for pairs, kept in results if pairs and pairs[0]]
        with_apart = [kept for pairs, kept in results if pairs and pairs[1]]
        print(f"{model}: symmetries on {sum(k > 0 for k in with_pairs)} of {len(with_pairs)} "
              f"meshes with reference pairs within delta_sim, "
              f"{sum(k > 0 for k in with_apart)} of {len(with_apart)} with such pairs of "
              f"disjoint patches; {sum(k > 0 for _, k in results)} of {len(results)} "
              f"meshes in all")  # fmt: skip
        total, alike, only, continuous = marked[model]
        print(f"  {total} symmetries, {alike} of them likenesses (ranked last; on {only} "
              f"meshes all are), {continuous} continuous; groups of the others: "
              + ", ".join(f"{k} {n}" for k, n in kinds[model].most_common()))  # fmt: skip


if __name__ == "__main__":
    main()
