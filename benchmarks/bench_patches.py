"""Geodesic patches at paper scale: local-region heat solves vs the straightforward method.

A chair of boxes and cylinders (trimesh primitives, overlapping like PartNet parts)
is sampled area-uniformly with a fixed seed and normalised; centres are its FPS.
The benchmark times :func:`partsym.patches.compute_patches` (geodesic, all sizes,
including the solver set-up and the FPS of every patch), times the straightforward
method -- potpourri3d's ``PointCloudHeatSolver`` on the whole cloud, one full solve
per centre -- on a random subset of centres and extrapolates it, and compares patch
membership (the ``s`` nearest points) with the straightforward method's by IoU.

Usage::

    python benchmarks/bench_patches.py            # paper scale: 2^16 points, 2^11 centres
    python benchmarks/bench_patches.py --quick    # 2^14 points, 256 centres, 3 sizes
"""

from __future__ import annotations

import argparse
import json
import resource
import time

import numpy as np
import potpourri3d as pp3d
import trimesh

from partsym.geometry.geodesic import GeodesicSolver, smallest_k
from partsym.geometry.patches import PAPER_SIZES, compute_patches, patch_fps
from partsym.geometry.sampling import farthest_point_sampling, normalize
from partsym.train.views import PAPER_VIEW_COUNTS, training_views


def chair_mesh() -> trimesh.Trimesh:
    """A slatted chair: seat, four legs, two stretchers, back posts, slats, top rail."""
    parts = []

    def box(extents, centre):
        part = trimesh.creation.box(extents=extents)
        part.apply_translation(centre)
        parts.append(part)

    def rod(radius, height, centre, axis=None):
        part = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
        if axis == "x":
            part.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
        part.apply_translation(centre)
        parts.append(part)

    box([1.0, 1.0, 0.08], [0, 0, 0.9])
    for x in (-0.42, 0.42):
        for y in (-0.42, 0.42):
            rod(0.04, 0.9, [x, y, 0.45])
    for y in (-0.42, 0.42):
        rod(0.02, 0.84, [0, y, 0.3], axis="x")
    for x in (-0.42, 0.42):
        box([0.06, 0.06, 0.9], [x, 0.45, 1.35])
    for z in (1.15, 1.35, 1.55):
        box([0.84, 0.04, 0.1], [0, 0.45, z])
    box([1.0, 0.08, 0.12], [0, 0.45, 1.8])
    return trimesh.util.concatenate(parts)


def chair_cloud(n_points: int, seed: int) -> np.ndarray:
    points, _ = trimesh.sample.sample_surface(chair_mesh(), n_points, seed=seed)
    return normalize(np.asarray(points, dtype=np.float64))[0].astype(np.float32)


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (robust to a busy machine)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def iou(a: np.ndarray, b: np.ndarray) -> float:
    overlap = len(np.intersect1d(a, b))
    return overlap / (len(a) + len(b) - overlap)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="2^14 points, 256 centres, 3 sizes")
    parser.add_argument("--points", type=int, help="cloud size (default 2^16; quick 2^14)")
    parser.add_argument("--centres", type=int, help="patch centres (default 2^11; quick 256)")
    parser.add_argument(
        "--baseline", type=int, help="centres timed straightforwardly (64; quick 24)"
    )
    parser.add_argument("--jobs", type=int, default=2, help="worker processes for the fast run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--views", action="store_true", help="also time the training views")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args()

    n_points = args.points or (2**14 if args.quick else 2**16)
    n_centres = args.centres or (256 if args.quick else 2**11)
    n_baseline = args.baseline or (24 if args.quick else 64)
    sizes = PAPER_SIZES[:3] if args.quick else PAPER_SIZES
    k = max(sizes)

    points = chair_cloud(n_points, args.seed)
    centres = farthest_point_sampling(points, n_centres)
    print(f"chair: {n_points} points, {n_centres} centres, sizes {list(sizes)}, jobs {args.jobs}")
    figures: dict[str, object] = {"points": n_points, "centres": n_centres, "sizes": list(sizes)}

    # ---- ours: set-up (graph, components, triangulation) + all patches, all sizes
    runs = [1] if args.jobs <= 1 else [1, args.jobs]
    for jobs in runs:
        start, cpu = time.perf_counter(), cpu_seconds()
        solver = GeodesicSolver(points)
        compute_patches(points, centres, sizes, solver=solver, n_jobs=jobs)
        elapsed, used = time.perf_counter() - start, cpu_seconds() - cpu
        figures[f"ours_s_jobs{jobs}"] = elapsed
        figures[f"ours_cpu_s_jobs{jobs}"] = used
        print(f"ours, {jobs} process(es): {elapsed:.1f} s wall, {used:.1f} s CPU")
    ours_serial = figures["ours_s_jobs1"]

    # ---- straightforward: one full PointCloudHeatSolver solve per centre
    rng = np.random.default_rng(args.seed + 1)
    subset = np.sort(rng.choice(n_centres, n_baseline, replace=False))
    start, cpu = time.perf_counter(), cpu_seconds()
    reference = pp3d.PointCloudHeatSolver(points.astype(np.float64))
    build, build_cpu = time.perf_counter() - start, cpu_seconds() - cpu
    reference_nearest = []
    start, cpu = time.perf_counter(), cpu_seconds()
    for centre in centres[subset]:
        distance = reference.compute_distance(int(centre))
        reference_nearest.append(smallest_k(distance, k))
    per_solve = (time.perf_counter() - start) / n_baseline
    per_solve_cpu = (cpu_seconds() - cpu) / n_baseline
    # the straightforward pipeline needs the same FPS of every patch
    start, cpu = time.perf_counter(), cpu_seconds()
    for members in reference_nearest:
        for size in sizes:
            patch_fps(points, members[:size])
    fps_per_centre = (time.perf_counter() - start) / n_baseline
    fps_cpu = (cpu_seconds() - cpu) / n_baseline
    straight_heat = build + per_solve * n_centres
    straight_total = straight_heat + fps_per_centre * n_centres
    straight_cpu = build_cpu + (per_solve_cpu + fps_cpu) * n_centres
    figures["straightforward_cpu_s"] = straight_cpu
    figures["speedup_cpu"] = straight_cpu / figures["ours_cpu_s_jobs1"]
    figures.update(
        straightforward_build_s=build,
        straightforward_solve_ms=per_solve * 1e3,
        straightforward_heat_s=straight_heat,
        fps_ms_per_centre=fps_per_centre * 1e3,
        straightforward_total_s=straight_total,
        speedup_serial=straight_total / ours_serial,
    )
    print(
        f"straightforward: build {build:.1f} s + {per_solve * 1e3:.0f} ms/centre "
        f"(measured on {n_baseline}) -> heat {straight_heat:.0f} s, "
        f"+ FPS {fps_per_centre * 1e3:.1f} ms/centre -> {straight_total:.0f} s"
    )
    print(
        f"ratio (both one process): {straight_total / ours_serial:.1f}x wall, "
        f"{figures['speedup_cpu']:.1f}x CPU (straightforward {straight_cpu:.0f} s CPU)"
    )
    if len(runs) > 1:
        ratio = straight_total / figures[f"ours_s_jobs{args.jobs}"]
        figures[f"speedup_vs_ours_jobs{args.jobs}"] = ratio
        print(f"ratio (ours on {args.jobs} processes): {ratio:.1f}x")

    # ---- membership IoU against the straightforward patches, same centres; the
    # local regions depend on the grouping, so replay exactly the tasks that
    # compute_patches solved for these centres
    ours_members = {}
    for task in solver.plan(centres, k):
        if not np.isin(task.positions, subset).any():
            continue
        for positions, block in solver.solve(task, k):
            for row, position in enumerate(positions):
                ours_members[int(position)] = block.index[row]
    print("size   median IoU   5th percentile   min")
    for size in sizes:
        values = np.array(
            [
                iou(ref[:size], ours_members[int(c)][:size])
                for ref, c in zip(reference_nearest, subset, strict=True)
            ]
        )
        stats = (np.median(values), np.percentile(values, 5), values.min())
        figures[f"iou_{size}"] = {"median": stats[0], "p5": stats[1], "min": stats[2]}
        print(f"{size:5d}   {stats[0]:.3f}        {stats[1]:.3f}            {stats[2]:.3f}")

    if args.views:
        counts = PAPER_VIEW_COUNTS[: len(sizes)]
        start = time.perf_counter()
        training_views(
            points, centres, sizes, counts, seed=args.seed, solver=solver, n_jobs=args.jobs
        )
        figures["views_s"] = time.perf_counter() - start
        print(f"training views {list(counts)} x 2: {figures['views_s']:.1f} s")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(figures, handle, indent=2, default=float)


if __name__ == "__main__":
    main()
