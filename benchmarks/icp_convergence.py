"""d_ICP against the number of restarts N (the paper's Fig. 9), literal and fast, synthetic and real.

For a set of patch pairs, d_ICP is computed with N = 1, 2, 4, 8, 16, 30, 60 random
restarts by both methods (``"literal"``: the definition, one-sided ICP from each
start; ``"fast"``: the same starts plus the eight principal-axis ones, symmetric
ICP, coarse to fine). A start set of N contains the one of every smaller N (the
initial matrices are a prefix of one seeded sequence), so the literal curve falls
with N; the fast one nearly so (it refines only its best starts).
Every value is divided by the pair's reference, the smallest distance any method
found at any N, both directions (``d(A, B)`` and ``d(B, A)``, the reference
only), so that 1 means "as good as the best alignment anyone found".

Pairs: ``--pairs`` random pairs of 1024-point patches of the synthetic furniture of
``bench_icp.py`` (half of them true copies), and as many from the real-mesh set
(``results/cache/real``, built by ``benchmarks/bench_retrieval.py --real``): a few
meshes, 16 farthest-point patches each, pairs within one mesh.

    .venv/bin/python benchmarks/icp_convergence.py [--pairs 40] [--figure docs/images/icp_convergence.png]

Prints, per set, method and N, the median and 90th percentile of d / reference and
the share of pairs within 5 % of it, and the seconds per pair; writes the figure.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_icp import PATCH_SIZE, make_patches  # noqa: E402

from partsym import icp  # noqa: E402
from partsym.geometry.sampling import farthest_point_sampling  # noqa: E402

RESTARTS = (1, 2, 4, 8, 16, 30, 60)
METHODS = ("literal", "fast")
REPO = Path(__file__).resolve().parents[1]


def synthetic_pairs(count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` random pairs of the synthetic furniture patches (half true copies)."""
    patches, copies = make_patches(seed)
    rng = np.random.default_rng(seed)
    chosen = [copies[i] for i in rng.choice(len(copies), count // 2, replace=False)]
    while len(chosen) < count:
        i, j = (int(v) for v in rng.choice(len(patches), 2, replace=False))
        chosen.append((i, j))
    return [(patches[i], patches[j]) for i, j in chosen]


def real_pairs(count: int, seed: int, meshes: int = 6) -> list[tuple[np.ndarray, np.ndarray]]:
    """``count`` pairs of 1024-point patches within meshes of the real-mesh set."""
    from partsym.datasets.real import read_manifest
    from partsym.geometry.cloud import sample_shape
    from partsym.io import load_any

    cache = REPO / "results" / "cache" / "real"
    manifest = read_manifest(cache)
    rng = np.random.default_rng(seed)
    entries = [manifest.meshes[i] for i in rng.choice(len(manifest.meshes), meshes, replace=False)]
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    for k, entry in enumerate(entries):
        cloud = sample_shape(load_any(cache / entry["file"]), 16384, 16, seed=seed)
        points = np.asarray(cloud.points, dtype=np.float64)
        tree = cKDTree(points)
        centres = points[farthest_point_sampling(points, 16, start=0)]
        patches = [points[tree.query(c, k=PATCH_SIZE)[1]] for c in centres]
        share = count // meshes + (1 if k < count % meshes else 0)
        for _ in range(share):
            i, j = (int(v) for v in rng.choice(len(patches), 2, replace=False))
            pairs.append((patches[i], patches[j]))
    return pairs


def curves(pairs, seed: int) -> tuple[dict, dict, np.ndarray]:
    """``(values[method] (pairs, N), seconds[method] (N,), reference (pairs,))``."""
    values = {m: np.zeros((len(pairs), len(RESTARTS))) for m in METHODS}
    seconds = {m: np.zeros(len(RESTARTS)) for m in METHODS}
    for p, (a, b) in enumerate(pairs):
        prepared = icp.prepare(a), icp.prepare(b)
        for method in METHODS:
            for n, restarts in enumerate(RESTARTS):
                started = time.perf_counter()
                values[method][p, n] = icp.icp_distance(
                    *prepared, restarts=restarts, seed=seed, method=method
                )
                seconds[method][n] += time.perf_counter() - started
    reverse = np.array(
        [min(icp.icp_distance(b, a, restarts=RESTARTS[-1], seed=seed, method=m) for m in METHODS)
         for a, b in pairs]
    )  # fmt: skip
    reference = np.minimum(np.min([v.min(axis=1) for v in values.values()], axis=0), reverse)
    return values, {m: s / len(pairs) for m, s in seconds.items()}, reference


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=int, default=40, help="pairs per set")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--figure", type=Path, default=None, help="write the figure (PNG)")
    args = parser.parse_args()
    sets = {"synthetic": synthetic_pairs(args.pairs, args.seed)}
    try:
        sets["real"] = real_pairs(args.pairs, args.seed)
    except Exception as error:  # the real set is a cache that may not be built here
        print(f"real pairs skipped: {error}")
    results = {}
    print(f"{'set':10} {'method':8} " + " ".join(f"{'N=' + str(n):>17}" for n in RESTARTS))
    for name, pairs in sets.items():
        values, seconds, reference = curves(pairs, args.seed)
        results[name] = (values, reference)
        for method in METHODS:
            ratio = values[method] / np.maximum(reference, 1e-12)[:, None]
            cells = [
                f"{np.median(ratio[:, n]):.3f}/{np.quantile(ratio[:, n], 0.9):.3f}/"
                f"{np.mean(ratio[:, n] <= 1.05):.2f}"
                for n in range(len(RESTARTS))
            ]
            print(f"{name:10} {method:8} " + " ".join(f"{c:>17}" for c in cells))
            print(f"{'':10} {'s/pair':8} " + " ".join(f"{s:>17.4f}" for s in seconds[method]))
    print("cells: median / 90th percentile of d / reference / share within 5 % of it")
    if args.figure is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        figure, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 3.6), squeeze=False)
        for axis, (name, (values, reference)) in zip(axes[0], results.items(), strict=True):
            for method, colour in zip(METHODS, ("tab:orange", "tab:blue"), strict=True):
                ratio = values[method] / np.maximum(reference, 1e-12)[:, None]
                axis.plot(RESTARTS, np.median(ratio, axis=0), "o-", color=colour,
                          label=f"{method}, median")  # fmt: skip
                axis.plot(RESTARTS, np.quantile(ratio, 0.9, axis=0), "o--", color=colour,
                          label=f"{method}, 90th percentile")  # fmt: skip
            axis.axvline(30, color="grey", lw=0.8, ls=":")
            axis.set_xscale("log", base=2)
            axis.set_yscale("log")
            axis.set_xlabel("random restarts N")
            axis.set_ylabel("d_ICP / best found")
            axis.set_title(f"{name} pairs ({len(reference)})")
            axis.legend(fontsize=8)
        figure.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(args.figure, dpi=110)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
