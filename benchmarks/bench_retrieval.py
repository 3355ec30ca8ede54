"""Retrieval quality of the encoders and the descriptor on held-out synthetic shapes.

Builds a few shapes of several categories with a dataset seed the default run
does not use (so none of them was trained on), samples each, takes the patches of
size 1024 around its first 32 FPS centres, computes their d_ICP matrix, and
reports for each model the Spearman correlation between latent cosine distance
and d_ICP, and the AUROC of latent distance for the pairs with d_ICP <= delta_sim
(:func:`partsym.train.retrieval_metrics`), averaged over the shapes.

    .venv/bin/python benchmarks/bench_retrieval.py
    .venv/bin/python benchmarks/bench_retrieval.py --symcl results/cache/models/symcl/<key>/encoder.pt \
        --symml results/cache/models/symml/<key>/encoder.pt --cache /tmp/bench_retrieval

``--cache`` keeps the built patches and matrices (an .npz per shape) for reruns.
Models that are absent (e.g. no shipped weights yet) are skipped with a message.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from partsym.datasets.synthetic import generate_shape, plan, write_shape
from partsym.detect.descriptors import describe
from partsym.errors import InputError
from partsym.geometry.cloud import sample_shape
from partsym.geometry.patches import compute_patches
from partsym.icp.align import DELTA_SIM, icp_distance_matrix
from partsym.io import load_any
from partsym.nn.encoder import embed
from partsym.nn.weights import load_encoder
from partsym.train.loop import untrained_encoder
from partsym.train.metrics import retrieval_metrics


def build_shapes(args) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(sid, patches (n, 512, 3), d_ICP (n, n)) per held-out shape."""
    cache = Path(args.cache) if args.cache else None
    specs = plan(args.categories, per_category=args.per_category, seed=args.seed)
    shapes = []
    with tempfile.TemporaryDirectory() as root:
        for spec in specs:
            stored = (
                cache / f"{spec.anno_id}-{args.seed}-{args.patches}-{args.size}.npz"
                if cache
                else None
            )
            if stored is not None and stored.exists():
                data = np.load(stored)
                shapes.append((spec.anno_id, data["patches"], data["matrix"]))
                continue
            started = time.perf_counter()
            folder = write_shape(generate_shape(spec), root)
            cloud = sample_shape(load_any(folder), args.points, args.patches, seed=args.seed)
            patch_set = compute_patches(
                cloud.points, cloud.centres[: args.patches], [args.size], n_jobs=1
            )
            patches = cloud.points[patch_set.index[args.size]].astype(np.float32)
            matrix = icp_distance_matrix(list(patches.astype(np.float64)), n_jobs=args.threads)
            print(
                f"  {spec.anno_id} ({spec.category}): {len(patches)} patches, "
                f"{int((matrix[np.triu_indices(len(matrix), 1)] <= DELTA_SIM).sum())} pairs "
                f"<= {DELTA_SIM}, built in {time.perf_counter() - started:.0f} s",
                flush=True,
            )
            if stored is not None:
                stored.parent.mkdir(parents=True, exist_ok=True)
                np.savez(stored, patches=patches, matrix=matrix)
            shapes.append((spec.anno_id, patches, matrix))
    return shapes


def evaluate(name: str, describe_fn, shapes) -> None:
    metrics = [retrieval_metrics(describe_fn(patches), matrix) for _, patches, matrix in shapes]
    values = {}
    for key in ("spearman", "auroc"):
        finite = [m[key] for m in metrics if not math.isnan(m[key])]
        values[key] = float(np.mean(finite)) if finite else math.nan
    per_shape = " ".join(f"{m['auroc']:.2f}" for m in metrics)
    print(f"{name:<12} {values['spearman']:>9.3f} {values['auroc']:>7.3f}   ({per_shape})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--symcl", default="pretrained-symcl", help="encoder file or shipped name")
    parser.add_argument("--symml", default="pretrained-symml", help="encoder file or shipped name")
    parser.add_argument(
        "--categories", nargs="+", default=["Chair", "Table", "StorageFurniture", "Lamp"]
    )
    parser.add_argument("--per-category", type=int, default=1)
    parser.add_argument("--seed", type=int, default=20261213, help="dataset seed (default run: 0)")
    parser.add_argument("--points", type=int, default=16384)
    parser.add_argument("--patches", type=int, default=32)
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--cache", default=None, help="folder keeping the built shapes")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)

    print(f"building {len(args.categories) * args.per_category} held-out shapes (seed {args.seed})")
    shapes = build_shapes(args)
    print(f"\n{'model':<12} {'spearman':>9} {'auroc':>7}   (auroc per shape)")
    for name, source in (("symcl", args.symcl), ("symml", args.symml)):
        try:
            model = load_encoder(source)
        except InputError as error:
            print(f"{name:<12} skipped: {error}")
            continue
        evaluate(name, lambda patches, model=model: embed(patches, model), shapes)
    untrained = untrained_encoder({"seed": 0, "encoder": "fast"})
    evaluate("untrained", lambda patches: embed(patches, untrained), shapes)
    evaluate("descriptor", describe, shapes)


if __name__ == "__main__":
    main()
