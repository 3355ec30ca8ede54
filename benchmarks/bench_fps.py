"""Farthest point sampling: 2^11 centres of 2^16 points, fpsample versus a NumPy loop.

Run: .venv/bin/python benchmarks/bench_fps.py [--points 65536] [--samples 2048] [--repeats 3]

Prints the time of each implementation, their ratio, and whether they chose the
same indices. fpsample's bucket variants are timed too: they are faster but, in
fpsample 1.0.2, ignore ``start_idx`` and return a different (approximate) sample,
so partsym lets them pick their own first point and checks that the sequence is
the textbook FPS from that point. A second table times the explicit-start path
on region-sized clouds (512 of 1024-4096 points, as every ICP sample of a region
in detection): fpsample's plain loop against partsym's compiled one, both
checked against the NumPy loop.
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
    t_explicit, explicit = best_time(
        lambda: farthest_point_sampling(points, args.samples, start=start), args.repeats
    )
    # The bucket variant picks its own start; the reference from that start must match.
    ref_same_start = farthest_point_sampling_reference(points, args.samples, start=int(ours[0]))
    print(f"FPS of {args.samples} from {args.points} points (best of {args.repeats})")
    print(f"  numpy loop (baseline)                 {t_numpy * 1e3:9.1f} ms")
    print(f"  fpsample.fps_sampling (explicit start) {t_exact * 1e3:8.1f} ms   ratio {t_numpy / t_exact:6.1f}x   "
          f"identical to baseline: {bool(np.array_equal(ref, exact))}")
    print(f"  partsym default (fpsample bucket)     {t_partsym * 1e3:9.1f} ms   ratio {t_numpy / t_partsym:6.1f}x   "
          f"identical to baseline from its start: {bool(np.array_equal(ref_same_start, ours))}")
    print(f"  partsym explicit start (compiled)     {t_explicit * 1e3:9.1f} ms   ratio {t_numpy / t_explicit:6.1f}x   "
          f"identical to baseline: {bool(np.array_equal(ref, explicit))}   "
          f"fpsample.fps_sampling / compiled {t_exact / t_explicit:5.2f}")
    regions(args.repeats)


def regions(repeats: int) -> None:
    """Explicit-start FPS of 512 from region-sized clouds (ICP's samples in detection)."""
    mesh = trimesh.creation.box()
    print(f"FPS of 512 from a region, explicit start (best of {repeats}, mean over 20 clouds)")
    for n in (1024, 2048, 4096):
        clouds = [trimesh.sample.sample_surface(mesh, n, seed=s)[0].astype(np.float32) for s in range(20)]
        jobs = [(cloud, default_start(cloud)) for cloud in clouds]

        def library(jobs=jobs):
            return [fpsample.fps_sampling(cloud, 512, start_idx=start) for cloud, start in jobs]

        def compiled(jobs=jobs):
            return [farthest_point_sampling(cloud, 512, start=start) for cloud, start in jobs]

        t_lib, lib = best_time(library, repeats)
        t_ours, ours = best_time(compiled, repeats)
        refs = [farthest_point_sampling_reference(cloud, 512, start=start) for cloud, start in jobs]
        same_lib = sum(np.array_equal(a, r) for a, r in zip(lib, refs, strict=True))
        same_ours = sum(np.array_equal(a, r) for a, r in zip(ours, refs, strict=True))
        print(f"  {n:5d} points: fpsample {t_lib / 20 * 1e3:6.2f} ms, compiled {t_ours / 20 * 1e3:6.2f} ms, "
              f"ratio {t_lib / t_ours:5.2f}; identical to the reference: fpsample {same_lib}/20, "
              f"compiled {same_ours}/20")


if __name__ == "__main__":
    main()
