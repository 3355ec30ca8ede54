"""Generation-time check that the constructed groups are separable by d_ICP.

The benchmarks' ground truth groups parts whose d_ICP (docs/design.md §3) is at most
a per-category threshold δ_sym (:mod:`partsym.annotate.groups`). For that protocol to
reproduce the constructed groups, copies of one template must stay below δ_sym with
their perturbations, and parts of different groups (or single parts) must lie well
above it, even though d_ICP is scale invariant and thin parts of different lengths
look alike once normalised.

:func:`separation_distances` measures, on one drawn shape, the d_ICP of two copies
of every group (*within*) and of every pair of *representatives* (the first copy of
each group, every single part; *between*), sampling parts like the ``annotate``
stage does. :func:`check_separation` compares them with the limits of
:data:`SEPARATION_LIMITS` and the builder re-draws the shape when a limit is broken.
Pairs whose scale-free second moments differ clearly cannot be close in d_ICP and are
not aligned (:data:`PREFILTER_MOMENT_GAP`), which keeps the check to a few dozen
alignments per draw.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from partsym.datasets.meshes import TriMesh

__all__ = [
    "SEPARATION_LIMITS",
    "SeparationLimits",
    "SeparationReport",
    "between_distances",
    "check_separation",
    "cross_section_scaling",
    "elongation",
    "normalized_moments",
    "sample_surface",
    "spanned_pairs",
    "violations",
    "within_distances",
]

#: Points sampled per part, area-uniformly (as ``annotate.points_per_part``);
#: d_ICP reduces them to 512 by farthest point sampling.
SAMPLE_POINTS = 4096
#: Two parts whose scale-free principal moments (:func:`normalized_moments`) differ
#: by more than this in some component are far apart in d_ICP; they are not aligned.
PREFILTER_MOMENT_GAP = 0.25
#: A part whose middle principal extent is below this fraction of its largest is a
#: rod (leg, rail, stretcher, slat seen end-on); rods too close in d_ICP to another
#: part get their cross-section rescaled (:func:`cross_section_scaling`).
ROD_RATIO = 0.3
#: Cross-section factor for the thinner rod of a close pair ...
THIN_FACTOR = 0.6
#: ... unless it is already this slender (relative), then the thicker one grows.
MIN_ROD_RATIO = 0.04
THICKEN_FACTOR = 1.5
#: Rounds of rescaling before the shape is measured again with its perturbation.
ADJUST_ROUNDS = 4


@dataclass(frozen=True)
class SeparationLimits:
    """d_ICP limits of one category (normalised clouds, squared Chamfer units).

    Attributes
    ----------
    within : float
        Largest d_ICP allowed between two copies of one group.
    between : float
        Smallest d_ICP allowed between parts of different groups or single parts.
    near_miss : float
        Smallest d_ICP allowed between the groups of a declared near-miss (they are
        meant to look alike, so the bound may be lower than ``between``, but it stays
        above ``within``).
    """

    within: float
    between: float
    near_miss: float


#: Limits per PartNet root name. The resampling floor of d_ICP (two samples of one
#: surface, :data:`SAMPLE_POINTS` each) grows with a part's normalised area: about
#: 0.001 for legs, rails and pinned compact parts (``parts.stem``), 0.002-0.003 for
#: shelves, drawer fronts and pillows (measured with
#: ``scripts/annotation_agreement.py --explain``). ``within`` sits above that floor;
#: ``between`` is at least 1.5 ``within``, so that a δ_sym between them has room for the
#: annotate stage's own resampling.
SEPARATION_LIMITS: dict[str, SeparationLimits] = {
    "chair": SeparationLimits(within=0.002, between=0.0035, near_miss=0.0035),
    "table": SeparationLimits(within=0.002, between=0.0035, near_miss=0.0035),
    "storage_furniture": SeparationLimits(within=0.0035, between=0.0055, near_miss=0.0055),
    "bed": SeparationLimits(within=0.0032, between=0.0048, near_miss=0.0048),
    "lamp": SeparationLimits(within=0.0022, between=0.0038, near_miss=0.0038),
}


def sample_surface(mesh: TriMesh, n: int, rng: np.random.Generator) -> np.ndarray:
    """Area-uniform random points on a triangle mesh.

    Parameters
    ----------
    mesh : TriMesh
    n : int
    rng : numpy.random.Generator

    Returns
    -------
    (n, 3) float64
    """
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    faces = rng.choice(len(areas), size=n, p=areas / areas.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1.0  # fold the unit square onto the triangle
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    return a[faces] + u[:, None] * (b[faces] - a[faces]) + v[:, None] * (c[faces] - a[faces])


def normalized_moments(points: np.ndarray) -> np.ndarray:
    """Square roots of the principal second moments of a cloud normalised like d_ICP.

    The cloud is centred and scaled so that its largest norm is 1 (as d_ICP does),
    so the result is scale invariant like d_ICP itself.

    Parameters
    ----------
    points : (n, 3) float

    Returns
    -------
    (3,) float
        Descending.
    """
    centred = points - points.mean(axis=0)
    centred /= np.max(np.linalg.norm(centred, axis=1))
    eigenvalues = np.linalg.eigvalsh(centred.T @ centred / len(centred))
    return np.sqrt(np.clip(eigenvalues, 0.0, None))[::-1]


@dataclass(frozen=True)
class SeparationReport:
    """d_ICP of one drawn shape's copies and representatives.

    Attributes
    ----------
    within : (g,) float
        d_ICP of the first two copies of each group.
    between : (r, r) float
        d_ICP of the representatives (groups first, then single parts); ``inf``
        where the prefilter skipped a pair, 0 on the diagonal.
    near_miss : (r, r) bool
        Pairs of representatives that a declared near-miss spans.
    """

    within: np.ndarray
    between: np.ndarray
    near_miss: np.ndarray


def between_distances(
    representatives: Sequence[TriMesh], *, seed: int = 0, n_jobs: int = 1
) -> np.ndarray:
    """d_ICP of every pair of parts whose scale-free moments are close.

    Parameters
    ----------
    representatives : sequence of r TriMesh
    seed : int
        Seeds the surface samples.
    n_jobs : int

    Returns
    -------
    (r, r) float
        Symmetric; ``inf`` where the moments differ by more than
        :data:`PREFILTER_MOMENT_GAP` (no alignment run), 0 on the diagonal.
    """
    from partsym.icp.align import icp_distance, prepare

    rng = np.random.default_rng(seed)
    clouds = [prepare(sample_surface(mesh, SAMPLE_POINTS, rng)) for mesh in representatives]
    n = len(clouds)
    moments = np.array([normalized_moments(cloud.points) for cloud in clouds])
    close = [
        (i, j)
        for i in range(n)
        for j in range(i + 1, n)
        if np.max(np.abs(moments[i] - moments[j])) <= PREFILTER_MOMENT_GAP
    ]

    def distance(pair: tuple[int, int]) -> float:
        # The lower index onto the higher, as icp_distance_matrix (the annotate stage) does.
        return icp_distance(clouds[pair[0]], clouds[pair[1]])

    if n_jobs > 1 and len(close) > 1:
        with ThreadPoolExecutor(max_workers=n_jobs) as pool:  # the kernels release the GIL
            values = list(pool.map(distance, close))
    else:
        values = [distance(pair) for pair in close]
    between = np.full((n, n), np.inf)
    np.fill_diagonal(between, 0.0)
    for (i, j), value in zip(close, values, strict=True):
        between[i, j] = between[j, i] = value
    return between


def within_distances(copies: Sequence[tuple[TriMesh, TriMesh]], *, seed: int = 0) -> np.ndarray:
    """d_ICP of two copies of each group, ``(g,)`` float."""
    from partsym.icp.align import icp_distance

    rng = np.random.default_rng(seed)
    return np.array(
        [
            icp_distance(
                sample_surface(first, SAMPLE_POINTS, rng),
                sample_surface(second, SAMPLE_POINTS, rng),
            )
            for first, second in copies
        ]
    )


def spanned_pairs(n: int, near_misses: Sequence[Sequence[int]]) -> np.ndarray:
    """``(n, n)`` bool: pairs of representatives that one declared near-miss spans."""
    spanned = np.zeros((n, n), dtype=bool)
    for members in near_misses:
        for i in members:
            for j in members:
                spanned[i, j] = i != j
    return spanned


def violations(
    between: np.ndarray, spanned: np.ndarray, limits: SeparationLimits
) -> list[tuple[int, int]]:
    """Pairs of representatives closer than their limit, closest first."""
    bound = np.where(spanned, limits.near_miss, limits.between)
    i, j = np.nonzero(np.triu(between < bound, 1))
    order = np.argsort(between[i, j], kind="stable")
    return [(int(i[k]), int(j[k])) for k in order]


def elongation(mesh: TriMesh) -> tuple[float, np.ndarray, np.ndarray]:
    """How rod-like a surface is, with its principal frame.

    Returns
    -------
    ratio : float
        Middle over largest principal extent (square roots of the surface's second
        moments); small for rods.
    centroid : (3,) float
    axes : (3, 3) float
        Principal axes as columns, the largest first.
    """
    a, b, c = (mesh.vertices[mesh.faces[:, k]] for k in range(3))
    areas = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    centroid = (areas[:, None] * (a + b + c) / 3.0).sum(axis=0) / areas.sum()
    a, b, c = a - centroid, b - centroid, c - centroid
    s = a + b + c
    weights = areas[:, None] / 12.0
    second = sum((weights * v).T @ v for v in (s, a, b, c))
    eigenvalues, axes = np.linalg.eigh(second)
    eigenvalues, axes = eigenvalues[::-1], axes[:, ::-1]
    extents = np.sqrt(np.clip(eigenvalues, 0.0, None))
    return float(extents[1] / max(extents[0], 1e-12)), centroid, axes


def cross_section_scaling(mesh: TriMesh, factor: float) -> np.ndarray:
    """``(4, 4)`` affine map scaling a rod's cross-section by ``factor`` about its axis.

    The two smaller principal axes are scaled about the centroid; the length (the
    largest axis), hence where the rod meets other parts, is kept.
    """
    _, centroid, axes = elongation(mesh)
    linear = axes @ np.diag([1.0, factor, factor]) @ axes.T
    matrix = np.eye(4)
    matrix[:3, :3] = linear
    matrix[:3, 3] = centroid - linear @ centroid
    return matrix


def check_separation(
    report: SeparationReport, limits: SeparationLimits, names: Sequence[str] | None = None
) -> str | None:
    """The first broken limit of a drawn shape, or ``None`` when it is separable.

    Parameters
    ----------
    report : SeparationReport
    limits : SeparationLimits
    names : sequence of str, optional
        The representatives' part names, for the reason (which templates to change).

    Returns
    -------
    str or None
        A reason, for the re-draw's log.
    """

    def label(i: int) -> str:
        return f"{i} ({names[i]})" if names is not None else str(i)

    for g, value in enumerate(report.within):
        if value > limits.within:
            return f"copies of group {label(g)} at d_ICP {value:.4f} > {limits.within}"
    n = len(report.between)
    for i in range(n):
        for j in range(i + 1, n):
            bound = limits.near_miss if report.near_miss[i, j] else limits.between
            if report.between[i, j] < bound:
                return (
                    f"representatives {label(i)} and {label(j)} at d_ICP "
                    f"{report.between[i, j]:.4f} < {bound}"
                )
    return None
