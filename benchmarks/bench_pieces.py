"""Small separate pieces in `partsym detect`: what comparing them by their mesh costs and finds.

Two parts, both printed in one run:

* ``grid``: grids of N equal L brackets (the tests' ``l_bracket``), detected with the
  CLI's defaults from the mesh (pieces compared by their subdivision samples,
  :mod:`partsym.geometry.pieces`) and from the same cloud without its mesh (the
  baseline: cloud points only). Prints the seconds of each, their ratio, and the
  largest symmetry's region count.
* ``stars``: OpenSCAD's ``Old_example018`` from the real-mesh cache (built by
  ``benchmarks/bench_retrieval.py --real``): per object kind (by face count), the
  subdivision sample counts of its four copies and their pairwise d_ICP, which
  shows where differently triangulated copies sit.

    .venv/bin/python benchmarks/bench_pieces.py                  # grids of 20 60 100, stars
    .venv/bin/python benchmarks/bench_pieces.py --grid 60 200 --no-stars
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np
import torch
import trimesh

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from conftest import _l_bracket  # noqa: E402

from partsym.detect.detector import detect  # noqa: E402
from partsym.geometry.cloud import sample_shape  # noqa: E402
from partsym.geometry.pieces import PieceSampler  # noqa: E402
from partsym.icp.align import icp_distance  # noqa: E402
from partsym.io import load_any  # noqa: E402
from partsym.io.mesh import shape_from_arrays  # noqa: E402

EXAMPLE018 = REPO / "results/cache/real/meshes/openscad-Old_example018.stl"


def bracket_grid(n: int):
    """``n`` equal L brackets, ten to a row, 1.2 apart."""
    parts = [
        _l_bracket(0.6, 0.4, 0.3).apply_translation((1.2 * (i % 10), 1.2 * (i // 10), 0.0))
        for i in range(n)
    ]
    mesh = trimesh.util.concatenate(parts)
    return shape_from_arrays(mesh.vertices, mesh.faces, source=f"grid of {n} brackets")


def bench_grids(counts: list[int], jobs: int) -> None:
    print(f"{'brackets':>8} {'mesh s':>7} {'cloud s':>8} {'ratio':>6}  largest symmetry (mesh / cloud)")
    for n in counts:
        shape = bracket_grid(n)
        cloud = sample_shape(shape, 16384, 256, seed=0)
        results = []
        for source in (shape, cloud):  # the same cloud: detect samples the shape with seed 0
            started = time.perf_counter()
            found = detect(source, n_jobs=jobs)
            seconds = time.perf_counter() - started
            results.append((seconds, max((len(s.regions) for s in found.symmetries), default=0)))
        (with_mesh, largest), (alone, largest_alone) = results
        print(f"{n:>8} {with_mesh:>7.1f} {alone:>8.1f} {with_mesh / alone:>6.2f}  "
              f"{largest} / {largest_alone} regions", flush=True)  # fmt: skip


def bench_stars() -> None:
    if not EXAMPLE018.exists():
        print(f"stars: {EXAMPLE018} is not built (benchmarks/bench_retrieval.py --real)")
        return
    shape = load_any(EXAMPLE018)
    cloud = sample_shape(shape, 16384, 256, seed=0)
    started = time.perf_counter()
    sampler = PieceSampler.from_cloud(shape, cloud)
    assert sampler is not None
    print(f"\n{EXAMPLE018.name}: {sampler.n_pieces} pieces, sampler built in "
          f"{time.perf_counter() - started:.3f} s")  # fmt: skip
    faces = np.bincount(sampler.face_piece)
    for count in np.unique(faces):
        kind = np.flatnonzero(faces == count)
        samples = [sampler.samples(np.flatnonzero(sampler.point_piece == p)) for p in kind]
        distances = [icp_distance(samples[i], samples[j], seed=0)
                     for i, j in itertools.combinations(range(len(kind)), 2)]  # fmt: skip
        print(f"  {len(kind)} pieces of {count} faces: samples {[len(s) for s in samples]}, "
              f"pairwise d_ICP {' '.join(f'{d:.4f}' for d in distances)}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grid", type=int, nargs="*", default=[20, 60, 100])
    parser.add_argument("--no-stars", action="store_true")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(args.jobs)
    if args.grid:
        bench_grids(args.grid, args.jobs)
    if not args.no_stars:
        bench_stars()


if __name__ == "__main__":
    main()
