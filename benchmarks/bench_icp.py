"""Benchmark: a 64×64 d_ICP matrix by partsym against an Open3D loop of the definition.

Builds four furniture-like shapes from trimesh primitives (a chair, a table, a
three-legged stool, a shelf, all with repeated parts), samples each
area-uniformly, and cuts 64 patches of 1024 points (farthest-point centres,
their nearest neighbours). Half of each shape's centres are images of the
other half under a symmetry of the shape (a mirror plane or a 120° turn), so
many pairs are true copies up to resampling.

(a) partsym: :func:`partsym.icp.icp_distance_matrix` on all 2016 pairs, 2 threads.
(b) Open3D: docs/design.md §3 literally, on a random subset of the pairs (``--pairs``,
    or all with ``--full``) and extrapolated: the same 512-point normalised
    clouds and the same 30 initial matrices, each applied to A, then
    ``registration_icp`` point-to-point (rigid: the initial matrix supplies
    the reflection) with every point a correspondence and at most 100
    iterations, then the Chamfer distance of the result.

Run::

    .venv/bin/python benchmarks/bench_icp.py            # 300 Open3D pairs
    .venv/bin/python benchmarks/bench_icp.py --full     # all 2016 (about 20 min)

Prints both times, their ratio, the fraction of pairs where partsym <= Open3D
+ 1e-5, the median relative difference, and the true-copy distances.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from partsym import icp
from partsym.constants import ICP_MAX_ITER, ICP_RESTARTS
from partsym.geometry.sampling import farthest_point_sampling

PATCH_SIZE = 1024
CLOUD_POINTS = 16384
PATCHES_PER_SHAPE = 16


def _box(extents: list[float], centre: list[float]) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return mesh


def _cylinder(radius: float, height: float, centre: list[float], sections: int = 32):
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh.apply_translation(centre)
    return mesh


def _turn_about_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def chair() -> trimesh.Trimesh:
    """Seat, back and four cylindrical legs; mirror-symmetric in x."""
    parts = [_box([1.0, 0.08, 1.0], [0, 0.9, 0]), _box([1.0, 1.0, 0.08], [0, 1.44, -0.46])]
    parts += [
        _cylinder(0.05, 0.86, [0.42 * sx, 0.43, 0.42 * sz]).apply_transform(
            trimesh.transformations.rotation_matrix(
                np.pi / 2, [1, 0, 0], [0.42 * sx, 0.43, 0.42 * sz]
            )
        )
        for sx in (-1, 1)
        for sz in (-1, 1)
    ]
    return trimesh.util.concatenate(parts)


def table() -> trimesh.Trimesh:
    """Top, four square legs, two stretchers; mirror-symmetric in x."""
    parts = [_box([2.0, 0.06, 1.2], [0, 1.2, 0])]
    for sx in (-1, 1):
        parts += [_box([0.08, 1.17, 0.08], [0.9 * sx, 0.585, 0.5 * sz]) for sz in (-1, 1)]
        parts.append(_box([0.04, 0.06, 1.0], [0.9 * sx, 0.3, 0]))
    return trimesh.util.concatenate(parts)


def stool() -> trimesh.Trimesh:
    """Round seat and three splayed legs; symmetric under a 120° turn about y."""
    parts = [_cylinder(0.4, 0.06, [0, 0, 0], sections=48)]
    parts[0].apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    parts[0].apply_translation([0, 0.8, 0])
    for k in range(3):
        angle = 2 * np.pi * k / 3
        leg = _cylinder(0.035, 0.8, [0, 0, 0])
        leg.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2 + 0.12, [1, 0, 0]))
        leg.apply_translation([0, 0.4, 0.3])
        transform = np.eye(4)
        transform[:3, :3] = _turn_about_y(angle)
        parts.append(leg.apply_transform(transform))
    return trimesh.util.concatenate(parts)


def shelf() -> trimesh.Trimesh:
    """Two side panels and five equal shelves; mirror-symmetric in x."""
    parts = [_box([0.04, 1.8, 0.4], [-0.6, 0.9, 0]), _box([0.04, 1.8, 0.4], [0.6, 0.9, 0])]
    parts += [_box([1.16, 0.03, 0.38], [0, 0.1 + 0.4 * k, 0]) for k in range(5)]
    return trimesh.util.concatenate(parts)


def make_patches(seed: int = 0) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    """64 patches of 1024 points and the pairs built as copies of each other.

    Returns
    -------
    patches : list of (1024, 3) float64
    copies : list of (int, int)
        Patch index pairs whose centres are images of each other under the
        shape's symmetry (equal geometry up to resampling, unless the patch
        reaches asymmetric parts such as a chair back).
    """
    rng = np.random.default_rng(seed)
    mirror_x = np.diag([-1.0, 1.0, 1.0])
    shapes = [
        (chair(), mirror_x),
        (table(), mirror_x),
        (stool(), _turn_about_y(2 * np.pi / 3)),
        (shelf(), mirror_x),
    ]
    patches: list[np.ndarray] = []
    copies: list[tuple[int, int]] = []
    half = PATCHES_PER_SHAPE // 2
    for mesh, symmetry in shapes:
        points, _ = trimesh.sample.sample_surface(mesh, CLOUD_POINTS, seed=int(rng.integers(2**31)))
        points = np.asarray(points, dtype=np.float64)
        tree = cKDTree(points)
        centres = points[farthest_point_sampling(points, half, start=0)]
        base = len(patches)
        for centre in np.concatenate([centres, centres @ symmetry.T]):
            _, neighbours = tree.query(centre, k=PATCH_SIZE)
            patches.append(points[neighbours])
        copies += [(base + k, base + half + k) for k in range(half)]
    return patches, copies


def open3d_distance(
    a: icp.PreparedCloud, b: icp.PreparedCloud, initial: np.ndarray, max_iter: int = ICP_MAX_ITER
) -> float:
    """docs/design.md §3 with Open3D's point-to-point ICP (reflections via the initial matrix)."""
    import open3d as o3d

    registration = o3d.pipelines.registration
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(b.points))
    criteria = registration.ICPConvergenceCriteria(max_iteration=max_iter)
    estimation = registration.TransformationEstimationPointToPoint(with_scaling=False)
    # normalised clouds lie in the unit ball: a 10-unit radius makes every point a pair
    everything = 10.0
    best = np.inf
    for start in initial:
        started = a.points @ start.T
        source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(started))
        result = registration.registration_icp(
            source, target, everything, np.eye(4), estimation, criteria
        )
        transform = np.asarray(result.transformation)
        aligned = started @ transform[:3, :3].T + transform[:3, 3]
        best = min(best, icp.chamfer_distance(aligned, b.points))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pairs", type=int, default=300, help="Open3D pairs to run (default 300)")
    parser.add_argument("--full", action="store_true", help="run Open3D on all pairs")
    parser.add_argument("--n-jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--literal",
        action="store_true",
        help="also time partsym's literal method on the Open3D pairs",
    )
    parser.add_argument("--out", help="write the figures and both matrices' values as JSON")
    args = parser.parse_args()

    patches, copies = make_patches(args.seed)
    n = len(patches)
    # compile (or load from the cache) the kernels before any timing
    icp.icp_distance(patches[0], patches[1])

    started = time.perf_counter()
    cpu_started = time.process_time()
    matrix = icp.icp_distance_matrix(patches, n_jobs=args.n_jobs, seed=args.seed)
    partsym_wall = time.perf_counter() - started
    partsym_cpu = time.process_time() - cpu_started

    upper = [(i, j) for i in range(n) for j in range(i + 1, n)]
    rng = np.random.default_rng(args.seed)
    chosen = (
        upper
        if args.full
        else [upper[k] for k in sorted(rng.choice(len(upper), args.pairs, replace=False))]
    )
    prepared = [icp.prepare(p) for p in patches]
    initial = icp.initial_matrices(ICP_RESTARTS, args.seed)
    started = time.perf_counter()
    cpu_started = time.process_time()
    reference = np.array([open3d_distance(prepared[i], prepared[j], initial) for i, j in chosen])
    open3d_wall = time.perf_counter() - started
    open3d_cpu = time.process_time() - cpu_started
    open3d_matrix = open3d_wall / len(chosen) * len(upper)

    ours = np.array([matrix[i, j] for i, j in chosen])
    no_worse = float(np.mean(ours <= reference + 1e-5))
    relative = (ours - reference) / reference
    copy_values = np.array([matrix[i, j] for i, j in copies])

    print(f"patches: {n} x {PATCH_SIZE} points, {len(upper)} pairs, {len(copies)} built copies")
    print(
        f"threads: partsym n_jobs={args.n_jobs}; Open3D its own (OMP_NUM_THREADS="
        f"{os.environ.get('OMP_NUM_THREADS', 'unset')})"
    )
    print(
        f"(a) partsym 64x64 matrix: {partsym_wall:.1f} s wall, {partsym_cpu:.1f} s CPU "
        f"({partsym_wall / len(upper) * 1e3:.1f} ms/pair wall, "
        f"{partsym_cpu / len(upper) * 1e3:.1f} ms/pair CPU)"
    )
    extrapolated = "" if args.full else f" on {len(chosen)} pairs, extrapolated"
    print(
        f"(b) Open3D loop: {open3d_wall / len(chosen) * 1e3:.0f} ms/pair wall, "
        f"{open3d_cpu / len(chosen) * 1e3:.0f} ms/pair CPU -> "
        f"{open3d_matrix:.0f} s per matrix{extrapolated}"
    )
    # CPU seconds are less sensitive than wall time to other jobs on a shared machine
    cpu_ratio = (open3d_cpu / len(chosen)) / (partsym_cpu / len(upper))
    print(
        f"speed-up (b)/(a): {open3d_matrix / partsym_wall:.1f}x wall, "
        f"{cpu_ratio:.1f}x in CPU time per pair"
    )
    print(
        f"partsym <= Open3D + 1e-5 on {no_worse * 100:.1f} % of {len(chosen)} pairs; "
        f"median relative difference {np.median(relative) * 100:+.2f} %, "
        f"worst {relative.max() * 100:+.2f} %"
    )
    print(
        f"built copies: median d_ICP {np.median(copy_values):.5f}, "
        f"max {copy_values.max():.5f} (delta_sim {icp.DELTA_SIM})"
    )
    figures = {
        "partsym_wall_s": partsym_wall,
        "partsym_cpu_s": partsym_cpu,
        "open3d_ms_per_pair": open3d_wall / len(chosen) * 1e3,
        "open3d_matrix_s": open3d_matrix,
        "open3d_cpu_ms_per_pair": open3d_cpu / len(chosen) * 1e3,
        "cpu_speedup": cpu_ratio,
        "speedup": open3d_matrix / partsym_wall,
        "fraction_no_worse": no_worse,
        "median_relative_difference": float(np.median(relative)),
        "copy_median": float(np.median(copy_values)),
        "copy_max": float(copy_values.max()),
    }
    if args.literal:
        started = time.perf_counter()
        literal = np.array(
            [icp.icp_distance(prepared[i], prepared[j], method="literal") for i, j in chosen]
        )
        literal_wall = time.perf_counter() - started
        print(
            f"(c) partsym literal: {literal_wall / len(chosen) * 1e3:.0f} ms/pair; <= Open3D + "
            f"1e-5 on {np.mean(literal <= reference + 1e-5) * 100:.1f} %, median relative "
            f"{np.median((literal - reference) / reference) * 100:+.2f} %"
        )
        figures["literal_ms_per_pair"] = literal_wall / len(chosen) * 1e3
    if args.out:
        figures["pairs"] = chosen
        figures["open3d"] = reference.tolist()
        figures["partsym"] = ours.tolist()
        with open(args.out, "w") as handle:
            json.dump(figures, handle, indent=1)


if __name__ == "__main__":
    main()
