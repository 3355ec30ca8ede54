"""Farthest point sampling: 2^11 centres of 2^16 points, fpsample versus a NumPy loop.

Run: .venv/bin/python benchmarks/bench_fps.py [--points 65536] [--samples 2048] [--repeats 3]

Prints the time of each implementation, their ratio, and whether they chose the
same indices. fpsample's bucket variants are timed too: they are faster but, in
fpsample 1.0.2, ignore ``start_idx`` and return a different (approximate) sample,
so partsym lets them pick their own first point and checks that the sequence is
the textbook FPS from that point.
"""

from __future__ import annotations

import argparse
import time

import fpsample
import numpy as np
import trimesh

from partsym.geometry.sampling import (
    default_start,
    farthest_point_sampling,
    farthest_point_sampling_reference,
)


def best_time(function, repeats: int) -> tuple[float, np.ndarray]:
    best, result = np.inf, None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=2**16)
    parser.add_argument("--samples", type=int, default=2**11)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    # A smooth closed surface sampled area-uniformly.
    mesh = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=128, minor_sections=64)
    points, _ = trimesh.sample.sample_surface(mesh, args.points, seed=0)
    points = points.astype(np.float32)
    start = default_start(points)

    t_numpy, ref = best_time(lambda: farthest_point_sampling_reference(points, args.samples, start=start), args.repeats)
    t_exact, exact = best_time(
        lambda: fpsample.fps_sampling(points, args.samples, start_idx=start), args.repeats
    )
    t_partsym, ours = best_time(lambda: farthest_point_sampling(points, args.samples), args.repeats)
    # The bucket variant picks its own start; the reference from that start must match.
    ref_same_start = farthest_point_sampling_reference(points, args.samples, start=int(ours[0]))
    print(f"FPS of {args.samples} from {args.points} points (best of {args.repeats})")
    print(f"  numpy loop (baseline)                 {t_numpy * 1e3:9.1f} ms")
    print(f"  fpsample.fps_sampling (explicit start) {t_exact * 1e3:8.1f} ms   ratio {t_numpy / t_exact:6.1f}x   "
          f"identical to baseline: {bool(np.array_equal(ref, exact))}")
    print(f"  partsym default (fpsample bucket)     {t_partsym * 1e3:9.1f} ms   ratio {t_numpy / t_partsym:6.1f}x   "
          f"identical to baseline from its start: {bool(np.array_equal(ref_same_start, ours))}")


if __name__ == "__main__":
    main()
