"""Whole symmetries: accepted hypotheses that describe one symmetry, merged.

HDBSCAN often splits the copies of one symmetry over several clusters (a cow's
flank, legs and neck come out as separate reflection pairs), and each cluster that
passes verification is one "symmetry". :func:`merge_symmetries` links hypotheses
that share a copy — at least ``min_overlap`` of the smaller of a region of one and
a region of the other lying in the larger — or that are disjoint, touching parts
of the same copies, one's transforms carrying the other's regions onto each other
(:func:`_correspondence`). Greedily, hypotheses with more regions first, each
joins the first linked group whose merge holds, else starts its own: the copies
are the unions of linked regions, every copy is reached from the reference copy
by composing the members' verified transforms (``0 → a`` of one, then ``a → c``
of another), a member's part missing from a copy is carried there along them
(:func:`_complete_copies`), and each composed transform must map the reference
onto its copy within ``delta_sim`` (the Chamfer residual in the normalised
frames, as d_ICP measures it; an upper bound on the copy's d_ICP, no ICP is run).
Pairs of the merged copies that no member verified get that composed residual in
``pairwise``.

:func:`describe_transform` names one affine map ``x -> s R x + t`` (rotation by an
angle about an axis line, reflection in a plane, translation, improper rotation,
with its scale); :mod:`partsym.detect.groups` names a symmetry's group from its
copies. Tolerances are in :data:`ANGLE_TOL`, :data:`DISTANCE_TOL` and :data:`SCALE_TOL`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from itertools import combinations
from typing import Any

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from partsym.detect.regions import region_overlap
from partsym.geometry.nearest import NearestPoints
from partsym.geometry.patches import WORKER_STATE, run_tasks, worker_pool
from partsym.geometry.pieces import PieceSampler
from partsym.icp.align import DELTA_SIM, Alignment, PreparedCloud, chamfer_distance, prepare

#: A :class:`partsym.detect.detector.Symmetry` (not imported: the detector imports
#: this module).
Symmetry = Any

#: Angles (radians) below which a rotation counts as the identity, and within
#: which two axes are parallel or an angle is a multiple of 2π/n.
ANGLE_TOL = np.deg2rad(5.0)
#: Distances (in the cloud's normalised units, the shape in the unit ball) within
#: which axis lines, planes or translation steps agree.
DISTANCE_TOL = 0.03
#: A scale within this relative tolerance of 1 counts as 1. A transform's scale is the
#: ratio of the two regions' extents, and detected copies differ in extent: the true
#: copies of the real-mesh set's detections (a spider's legs) have ratios 0.86-1.16.
SCALE_TOL = 0.25


# ---------------------------------------------------------------- affine algebra
def _affine(alignment: Alignment) -> np.ndarray:
    """The 4 x 4 matrix of ``x -> scale * matrix @ x + translation``."""
    m = np.eye(4)
    m[:3, :3] = alignment.scale * np.asarray(alignment.matrix, dtype=np.float64)
    m[:3, 3] = alignment.translation
    return m


def region_transforms(alignments: list[Alignment]) -> np.ndarray:
    """(R, 4, 4): the identity, then each alignment of region 0 onto region ``j``."""
    return np.stack([np.eye(4)] + [_affine(alignment) for alignment in alignments])


def affine_matrix(alignment: Alignment) -> list[list[float]]:
    """The alignment as a 4 x 4 homogeneous matrix (rows), for ``symmetries.json``."""
    return _affine(alignment).tolist()


def _split_affine(m: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    linear = m[:3, :3]
    scale = float(np.cbrt(abs(np.linalg.det(linear))))
    rotation = linear / scale
    # Re-orthogonalise: composition accumulates rounding.
    u, _, vt = np.linalg.svd(rotation)
    return scale, u @ vt, m[:3, 3].copy()


def composed_alignment(
    points: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    m: np.ndarray,
    prepared: tuple[PreparedCloud, PreparedCloud] | None = None,
    pieces: PieceSampler | None = None,
):
    """The affine map ``m`` (region ``a`` onto region ``b``) as an Alignment with its residual.

    ``prepared``: the two regions' :func:`~partsym.icp.align.prepare` results, when
    the caller has them (preparing costs more than the residual). ``pieces``: a
    region made of whole mesh pieces is compared by their subdivision samples, as
    in verification (:mod:`partsym.geometry.pieces`).
    """
    scale, rotation, translation = _split_affine(m)
    if prepared is None:
        prepared = (prepare(_region_cloud(points, a, pieces)), prepare(_region_cloud(points, b, pieces)))
    pa, pb = prepared
    # In the normalised frames: b_n ≈ k a_n R^T + t_n, k = scale * s_a / s_b (≈ 1).
    k = scale * pa.scale / pb.scale
    normalized = (scale * rotation @ pa.centre + translation - pb.centre) / pb.scale
    mapped = k * pa.points @ rotation.T + normalized
    return Alignment(
        distance=chamfer_distance(mapped, pb.points),
        matrix=rotation,
        reflection=bool(np.linalg.det(rotation) < 0),
        translation=translation,
        scale=scale,
        normalized_translation=normalized,
        centre_a=pa.centre,
        centre_b=pb.centre,
        scale_a=pa.scale,
        scale_b=pb.scale,
    )


def _region_cloud(points: np.ndarray, region: np.ndarray, pieces: PieceSampler | None) -> np.ndarray:
    """The points d_ICP compares for a region: its pieces' samples where it is made of
    whole pieces (and ``pieces`` is given), else its cloud points."""
    found = None if pieces is None else pieces.samples(region)
    return points[region] if found is None else found


# ------------------------------------------------------------------------ merging
class _UnionFind:
    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, i: int, j: int) -> None:
        ri, rj = self.find(i), self.find(j)
        if ri != rj:
            self.parent[max(ri, rj)] = min(ri, rj)


def merge_symmetries(
    points: np.ndarray,
    symmetries: Sequence[Symmetry],
    *,
    min_overlap: float = 0.5,
    delta_sim: float = DELTA_SIM,
    n_jobs: int = 1,
    pieces: PieceSampler | None = None,
) -> tuple[list[Symmetry], dict[str, int]]:
    """Merge hypotheses that share a copy and whose transforms compose.

    Parameters
    ----------
    points : (n, 3) float
        The cloud.
    symmetries : sequence of Symmetry
        Verified, not grown (``alignments`` map region 0 onto region j).
    min_overlap : float
        Two regions are (parts of) the same copy when this fraction of the smaller
        lies in the larger.
    delta_sim : float
        Bound on the composed transforms' residual.
    n_jobs : int
        Worker processes (the result does not depend on it).
    pieces : PieceSampler, optional
        Residuals of regions made of whole mesh pieces on their subdivision
        samples, as verification computed them.

    Returns
    -------
    symmetries : list of Symmetry
        Merged ones replace their members, at the position of the first member;
        their ``merged_from`` lists the members' clusters, one list per member.
    counts : dict
        ``merged`` (symmetries that became part of a larger one), ``groups``
        (merged symmetries made), ``refused`` (attempts to join a linked group that
        failed a check: a composed transform or a carried part off ``delta_sim``).
    """
    points = np.asarray(points, dtype=np.float64)
    symmetries = list(symmetries)
    nodes = [(s, r) for s, sym in enumerate(symmetries) for r in range(len(sym.regions))]
    cloud = _CloudIndex(points)
    _ = cloud.spacing  # built (with the tree) before the workers fork, which inherit it
    state = {
        "points": points,
        "symmetries": symmetries,
        "shapes": [[_RegionShape(points[r]) for r in sym.regions] for sym in symmetries],
        "nodes": nodes,
        "node_of": {node: i for i, node in enumerate(nodes)},
        "cloud": cloud,
        "min_overlap": min_overlap,
        "delta_sim": delta_sim,
        "pieces": pieces,
    }
    # forked workers (the symmetries inherited) find the links, a row of pairs each,
    # then try the groups each hypothesis may join, all of them at once; the first
    # that holds, in order, is taken, so the result is the sequential greedy's
    with worker_pool(n_jobs, state) as run:
        # Links (i, region of i, j, region of j): the same copy (overlap), else parts
        # of one copy carried onto each other by one hypothesis's transforms.
        links: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for row in run(_links_task, list(range(len(symmetries)))):
            links.update(row)
        # Greedy: hypotheses with more regions first; each joins the first group it
        # is linked to whose merge with it stays consistent, else starts its own.
        # One bad link then costs only that hypothesis, not its whole neighbourhood.
        order = sorted(
            range(len(symmetries)),
            key=lambda s: (-len(symmetries[s].regions), float(np.nanmax(symmetries[s].pairwise)), s),
        )
        groups: list[tuple[list[int], Symmetry]] = []
        refused = 0
        for s in order:
            linked = [
                index
                for index, (members, _) in enumerate(groups)
                if any((min(s, m), max(s, m)) in links for m in members)
            ]
            trials = []
            for index in linked:
                trial = sorted([*groups[index][0], s])
                among = {pair: links[pair] for pair in combinations(trial, 2) if pair in links}
                trials.append((trial, among))
            outcomes = run(_trial_task, trials)
            first = next((k for k, merged in enumerate(outcomes) if merged is not None), None)
            if first is None:
                refused += len(trials)
                groups.append(([s], symmetries[s]))
            else:
                refused += first
                groups[linked[first]] = (trials[first][0], outcomes[first])
    groups.sort(key=lambda group: group[0][0])
    merged_groups = [g for g in groups if len(g[0]) > 1]
    counts = {
        "merged": sum(len(g[0]) for g in merged_groups),
        "groups": len(merged_groups),
        "refused": refused,
    }
    return [symmetry for _, symmetry in groups], counts


def _links_task(i: int) -> dict[tuple[int, int], list[tuple[int, int]]]:
    """The links of hypothesis ``i`` with every later one (a ``worker_pool`` task)."""
    state = WORKER_STATE
    points, symmetries, shapes = state["points"], state["symmetries"], state["shapes"]
    min_overlap, delta_sim = state["min_overlap"], state["delta_sim"]
    links = {}
    for j in range(i + 1, len(symmetries)):
        matched = [
            (ri, rj)
            for ri, a in enumerate(symmetries[i].regions)
            for rj, b in enumerate(symmetries[j].regions)
            if region_overlap(a, b) >= min_overlap
        ]
        if not matched:
            matched = _correspondence(points, symmetries, shapes, i, j, delta_sim, state["pieces"])
        if not matched:
            reverse = _correspondence(points, symmetries, shapes, j, i, delta_sim, state["pieces"])
            matched = [(ri, rj) for rj, ri in reverse]
        if matched:
            links[(i, j)] = matched
    return links


def _trial_task(task: tuple[list[int], dict]) -> Symmetry | None:
    """One group with one more hypothesis merged, or None where it does not hold.

    ``task``: the members (sorted) and the links among them (found after the
    workers were forked, so passed along).
    """
    trial, links = task
    state = WORKER_STATE
    nodes, node_of = state["nodes"], state["node_of"]
    copies = _UnionFind(len(nodes))
    for a_index, a in enumerate(trial):
        for b in trial[a_index + 1 :]:
            for ra, rb in links.get((a, b), []):
                copies.union(node_of[(a, ra)], node_of[(b, rb)])
    return _merge_component(
        state["points"], state["symmetries"], trial, nodes, node_of, copies,
        state["delta_sim"], state["cloud"], state["pieces"],
    )  # fmt: skip


#: A member's part carried to a copy that lacks it is taken from the cloud when 90 % of
#: the carried points have a cloud point within this many median point spacings.
TRANSFER_SPACINGS = 2.0


def _complete_copies(cloud, symmetries, component, nodes, classes, copy_ids, regions, to_copy):
    """Carry each member's part to the copies that lack it, along the composed maps.

    Copies joined from disjoint parts (tips from one hypothesis, bases from another)
    are congruent only when every copy has every part. A part present in copy ``a``
    and missing from copy ``b`` is mapped by ``0 -> b`` after ``a -> 0`` and the cloud
    points near the mapped points (within ``TRANSFER_SPACINGS`` spacings,
    :func:`_points_near`) join copy ``b``; if the mapped part does not lie on the
    cloud (fewer than :data:`ON_CLOUD_SHARE` of its points near a cloud point) the
    symmetry does not hold there and ``(None, None)`` is returned.

    Returns
    -------
    regions : list of (m_k,) int64, or None
    completed : list of bool
        Which copies gained points.
    """
    owner = {}  # (member, copy) -> that member's region in that copy
    for k, c in enumerate(copy_ids):
        for node in classes[c]:
            s, r = nodes[node]
            owner[(s, k)] = symmetries[s].regions[r]
    missing = [(s, k) for s in component for k in range(len(copy_ids)) if (s, k) not in owner]
    completed = [False] * len(copy_ids)
    if not missing:
        return regions, completed
    points, tree = cloud.points, cloud.tree
    radius = TRANSFER_SPACINGS * cloud.spacing
    regions = list(regions)
    for s, k in missing:
        a = min(kk for (ss, kk) in owner if ss == s)
        m = to_copy[k] @ np.linalg.inv(to_copy[a])
        carried = points[owner[(s, a)]] @ m[:3, :3].T + m[:3, 3]
        taken = _points_near(tree, carried, radius)
        if taken is None:
            return None, None
        regions[k] = np.union1d(regions[k], taken)
        completed[k] = True
    return regions, completed


#: Share of carried points that must have a cloud point within the transfer radius
#: for the carried part to lie on the shape.
ON_CLOUD_SHARE = 0.9
#: Cloud points taken per carried point for a carried part or a new copy
#: (:func:`_points_near`): a disc of about 2.3 spacings' radius, so the carried
#: region's points, at the same density, cover it without gaps.
TAKEN_NEIGHBOURS = 16


def _on_cloud(tree: cKDTree, carried: np.ndarray, radius: float) -> bool:
    """Whether :data:`ON_CLOUD_SHARE` of the ``carried`` points have a cloud point within ``radius``.

    The query is bounded by the radius: most compositions tried while completing
    orbits fall off the shape, and an unbounded nearest-point search pays most for
    the points far from every cloud point.
    """
    distance, _ = tree.query(carried, distance_upper_bound=radius)
    return bool(np.count_nonzero(np.isfinite(distance)) >= ON_CLOUD_SHARE * len(carried))


def _points_near(tree: cKDTree, carried: np.ndarray, radius: float) -> np.ndarray | None:
    """The cloud points near a carried part, or None where it is off the shape.

    Each carried point's nearest :data:`TAKEN_NEIGHBOURS` cloud points within
    ``radius`` (an array, where a ball query's lists of lists cost most of the
    completion); off the shape when fewer than :data:`ON_CLOUD_SHARE` of the
    carried points have one.

    Returns
    -------
    (m,) int64 or None
        Sorted cloud indices.
    """
    gap, near = tree.query(carried, k=TAKEN_NEIGHBOURS, distance_upper_bound=radius)
    if np.count_nonzero(np.isfinite(gap[:, 0])) < ON_CLOUD_SHARE * len(carried):
        return None
    # sorted and distinct by a mask over the cloud: cheaper than np.unique's sort
    taken = np.zeros(tree.n, dtype=bool)
    taken[near[np.isfinite(gap)]] = True
    return np.flatnonzero(taken)


#: Rounds of composing a symmetry's transforms in search of the copies it lacks
#: (each round composes every pair of the copies found so far).
ORBIT_ROUNDS = 3
#: A composed copy is new when at most this fraction of it (or of an existing copy)
#: lies in an existing copy, or 1.1 times the most that two existing copies share.
NEW_COPY_OVERLAP = 0.1


def complete_orbits(
    points: np.ndarray,
    symmetries: Sequence[Symmetry],
    *,
    delta_sim: float = DELTA_SIM,
    max_regions: int = 30,
    n_jobs: int = 1,
    pieces: PieceSampler | None = None,
) -> tuple[list[Symmetry], int]:
    """Add the copies that a symmetry's transforms imply but no cluster found.

    A gear's rotation by one tooth, composed with itself, reaches every tooth;
    HDBSCAN often leaves one or two teeth out (7 regions for 8 teeth), and growing
    then splits the missing tooth between its neighbours. For every pair of
    transforms ``T_j``, ``T_k`` of equal-size copies (scale within ``SCALE_TOL`` of
    1), the composition ``T_j T_k`` carries region 0 somewhere; where that is not an
    existing copy (its centroid farther than half region 0's RMS radius from every
    copy's), 90 % of the carried points have a cloud point within
    ``TRANSFER_SPACINGS`` spacings (after :data:`ORBIT_REFINE_ITERATIONS` nearest-point
    iterations against the cloud: two alignments' errors add up), the cloud points
    there overlap no copy by more than :data:`NEW_COPY_OVERLAP` (or 1.1 times the
    most two existing copies share), and the residual under the composition is
    within ``delta_sim``, those cloud points become a new copy with that transform.
    Repeated for :data:`ORBIT_ROUNDS` rounds or until nothing is added, up to
    ``max_regions`` copies. A translation row's compositions past its ends fall off
    the shape and are not added.

    Parameters
    ----------
    points : (n, 3) float
    symmetries : sequence of Symmetry
        Verified (``alignments``: region 0 onto region j).
    delta_sim : float
    max_regions : int
    n_jobs : int
        Worker processes (symmetries complete independently).
    pieces : PieceSampler, optional
        As for :func:`merge_symmetries`.

    Returns
    -------
    symmetries : list of Symmetry
        Completed ones replace their originals (new copies appended; their
        pairwise d_ICP to copies other than region 0 is NaN, not computed).
    added : int
        Copies added over all symmetries.
    """
    points = np.asarray(points, dtype=np.float64)
    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points[:: max(1, len(points) // 4096)], k=2)[0][:, 1]))
    # symmetries complete independently: one per forked worker (the tree inherited),
    # results in order, so n_jobs changes nothing
    state = {
        "points": points,
        "tree": tree,
        "nearest": NearestPoints(points),
        "radius": TRANSFER_SPACINGS * spacing,
        "symmetries": list(symmetries),
        "delta_sim": delta_sim,
        "max_regions": max_regions,
        "pieces": pieces,
    }
    out = run_tasks(_complete_orbit_task, range(len(symmetries)), n_jobs, state)
    added = sum(len(c.regions) - len(s.regions) for c, s in zip(out, symmetries, strict=True))
    return out, added


def _complete_orbit_task(index: int):
    """:func:`_complete_orbit` of symmetry ``index`` (a ``run_tasks`` worker)."""
    state = WORKER_STATE
    return _complete_orbit(
        state["points"], state["tree"], state["nearest"], state["radius"], state["symmetries"][index],
        state["delta_sim"], state["max_regions"], state["pieces"],
    )  # fmt: skip


#: Nearest-point iterations that refine a composed transform on the cloud.
ORBIT_REFINE_ITERATIONS = 10


#: Points of region 0 that refine a composed transform (an even stride through it).
ORBIT_REFINE_POINTS = 256


def _refine_on_cloud(points, nearest: NearestPoints, base, m):
    """Point-to-point ICP of ``base`` mapped by ``m`` against the whole cloud (scale kept).

    On an even stride of at most :data:`ORBIT_REFINE_POINTS` points of ``base``:
    twelve parameters need far fewer, and the whole region cost most of the
    orbit completion on large copies. ``nearest`` is the cloud's (the compiled
    grid answers as the k-d tree did, about three times faster).
    """
    base = base[:: max(1, -(-len(base) // ORBIT_REFINE_POINTS))]
    linear = m[:3, :3]
    determinant = float(np.linalg.det(linear))
    scale = float(np.cbrt(abs(determinant)))
    for _ in range(ORBIT_REFINE_ITERATIONS):
        index = nearest.query(apply_affine(m, base))
        m = fit_similarity(base, points[index], determinant < 0, scale)
    return m


def _complete_orbit(points, tree, nearest, radius, symmetry, delta_sim, max_regions, pieces=None):
    """One symmetry of :func:`complete_orbits` (the same object when nothing is added)."""
    regions = list(symmetry.regions)
    alignments = list(symmetry.alignments)
    maps = list(region_transforms(alignments))
    base = points[regions[0]]
    shape = _RegionShape(base)
    centres = [apply_affine(m, shape.centroid) for m in maps]
    # detected copies can overlap their neighbours (a gear's teeth regions reach into
    # the next sectors): a new copy may overlap as much as they do, a little more
    among = [region_overlap(a, b) for i, a in enumerate(regions) for b in regions[i + 1 :]]
    limit = max(NEW_COPY_OVERLAP, 1.1 * max(among, default=0.0))
    for _ in range(ORBIT_ROUNDS):
        scales = [float(np.cbrt(abs(np.linalg.det(m[:3, :3])))) for m in maps]
        equal = [k for k in range(1, len(maps)) if abs(scales[k] - 1.0) < SCALE_TOL]
        found = False
        for j in equal:
            for k in equal:
                if len(regions) >= max_regions:
                    break
                m = maps[j] @ maps[k]
                centre = apply_affine(m, shape.centroid)
                if np.linalg.norm(np.asarray(centres) - centre, axis=1).min() < 0.5 * shape.radius:
                    continue  # an existing copy
                # two seed alignments' errors add up: refine on the cloud before judging
                m = _refine_on_cloud(points, nearest, base, m)
                # off the shape: judged on the refinement's stride first (cheap), then all
                sample = apply_affine(m, base[:: max(1, -(-len(base) // ORBIT_REFINE_POINTS))])
                if not _on_cloud(tree, sample, radius):
                    continue
                taken = _points_near(tree, apply_affine(m, base), radius)
                if taken is None:
                    continue
                if any(region_overlap(taken, r) > limit for r in regions):
                    continue  # not a copy of its own
                alignment = composed_alignment(points, regions[0], taken, m, pieces=pieces)
                if alignment.distance > delta_sim:
                    continue
                regions.append(taken)
                alignments.append(alignment)
                maps.append(m)
                centres.append(centre)
                found = True
        if not found:
            break
    if len(regions) == len(symmetry.regions):
        return symmetry
    n_old, n = len(symmetry.regions), len(regions)
    pairwise = np.full((n, n), np.nan)
    pairwise[:n_old, :n_old] = symmetry.pairwise
    np.fill_diagonal(pairwise, 0.0)
    for k in range(n_old, n):
        pairwise[0, k] = pairwise[k, 0] = alignments[k - 1].distance
    return replace(symmetry, regions=regions, alignments=alignments, pairwise=pairwise)


def fit_similarity(
    source: np.ndarray, target: np.ndarray, reflection: bool, scale: float | None
) -> np.ndarray:
    """Least-squares ``target ≈ s R source + t`` (Umeyama), ``det R`` of the given sign.

    Parameters
    ----------
    source, target : (m, 3) float
        Corresponding points.
    reflection : bool
        Whether ``R`` is a reflection (kept from the transform being refined).
    scale : float or None
        Fixed ``s``; None estimates it.

    Returns
    -------
    (4, 4) float64
    """
    mu_s, mu_t, covariance, variance = _pair_moments(
        np.ascontiguousarray(source, dtype=np.float64), np.ascontiguousarray(target, dtype=np.float64)
    )
    u, sigma, vt = np.linalg.svd(covariance)
    signs = np.ones(3)
    if (np.linalg.det(u @ vt) < 0) != reflection:
        signs[2] = -1.0
    rotation = (u * signs) @ vt
    if scale is None:
        scale = float(np.sum(sigma * signs) / variance) if variance > 0 else 1.0
    m = np.eye(4)
    m[:3, :3] = scale * rotation
    m[:3, 3] = mu_t - scale * rotation @ mu_s
    return m


@njit(cache=True, nogil=True)
def _pair_moments(source, target):  # pragma: no cover - compiled
    """Means, cross-covariance ``E[(t - mu_t)(s - mu_s)^T]`` and ``E|s - mu_s|^2`` of pairs.

    One compiled pass: local ICP fits thousands of times per shape, and the
    NumPy version, with its temporaries, took about two and a half times as long
    (``benchmarks/bench_nearest.py``, its last row). The moments are
    taken about the first source point (coordinates are in the unit ball; this
    keeps the cancellation of the one-pass formula far below the fit's noise).
    """
    n = source.shape[0]
    origin = source[0].copy()
    mean_s = np.zeros(3)
    mean_t = np.zeros(3)
    cross = np.zeros((3, 3))
    square = 0.0
    for i in range(n):
        for a in range(3):
            sa = source[i, a] - origin[a]
            ta = target[i, a] - origin[a]
            mean_s[a] += sa
            mean_t[a] += ta
            square += sa * sa
            for b in range(3):
                cross[a, b] += ta * (source[i, b] - origin[b])
    mean_s /= n
    mean_t /= n
    for a in range(3):
        for b in range(3):
            cross[a, b] = cross[a, b] / n - mean_t[a] * mean_s[b]
    variance = square / n - (mean_s**2).sum()
    return mean_s + origin, mean_t + origin, cross, variance


#: :func:`refine_symmetric` stops once no point moves by more than this share of the
#: source's RMS radius in an iteration (a thousandth: far below a sample spacing).
REFINE_STILL = 1e-3
#: Points of each set that :func:`refine_symmetric` pairs (an even stride through it).
SYMMETRIC_REFINE_POINTS = 1024


def refine_symmetric(
    source: np.ndarray,
    target: np.ndarray,
    m: np.ndarray,
    *,
    scale: float | None,
    iterations: int = 100,
) -> np.ndarray:
    """Local symmetric ICP: refine ``m`` (``source`` onto ``target``) by nearest points both ways.

    Every iteration pairs each source point mapped by ``m`` with its nearest
    target point *and* each target point with the nearest mapped source point,
    and refits ``m`` to both sets of pairs at once (:func:`fit_similarity`, the
    determinant's sign kept). The second direction is what pins a copy that can
    slide along a flat or round surface: one-way nearest points of a smaller
    region inside a larger one exert no force, but the target's points beyond
    the mapped source's rim pull it back into place.

    Parameters
    ----------
    source : (n, 3) float
    target : (m, 3) float
        Both subsampled to :data:`SYMMETRIC_REFINE_POINTS` by stride.
    m : (4, 4) float
        The starting map.
    scale : float or None
        Fixed scale, or None to estimate it.
    iterations : int

    Returns
    -------
    (4, 4) float64
    """
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    source = source[:: max(1, -(-len(source) // SYMMETRIC_REFINE_POINTS))]
    target = target[:: max(1, -(-len(target) // SYMMETRIC_REFINE_POINTS))]
    reflection = bool(np.linalg.det(m[:3, :3]) < 0)
    # exact nearest points on a compiled grid: the k-d tree's queries were most of
    # region growing's time (benchmarks/bench_nearest.py)
    target_tree, source_tree = NearestPoints(target), NearestPoints(source)
    m = np.array(m, dtype=np.float64)
    # converged when no source point moves by more than this between two iterations
    still = REFINE_STILL * float(np.sqrt(((source - source.mean(axis=0)) ** 2).sum(axis=1).mean()))
    mapped = apply_affine(m, source)
    for _ in range(iterations):
        forward = target_tree.query(mapped)
        # the mapped source point nearest to each target point: m is a similarity,
        # so it is the source point nearest to the target point's preimage (one
        # tree for all iterations instead of one per iteration)
        backward = source_tree.query(apply_affine(np.linalg.inv(m), target))
        m = fit_similarity(
            np.concatenate([source, source[backward]]),
            np.concatenate([target[forward], target]),
            reflection,
            scale,
        )
        moved, mapped = mapped, apply_affine(m, source)
        if np.abs(mapped - moved).max() < still:
            break
    return m


def apply_affine(m: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(..., 3)`` points mapped by the 4 x 4 affine matrix ``m``."""
    return points @ m[:3, :3].T + m[:3, 3]


class _RegionShape:
    """Centroid and RMS radius of a region: the cheap test before a Chamfer residual."""

    def __init__(self, points: np.ndarray):
        self.centroid = points.mean(axis=0)
        self.radius = float(np.sqrt(((points - self.centroid) ** 2).sum(axis=1).mean()))


#: Two regions touch when their closest points are this many of the regions' median
#: point spacings apart, or fewer.
TOUCH_SPACINGS = 3.0


def _touching(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two point sets touch (closest points within TOUCH_SPACINGS spacings)."""
    spacing = max(float(np.median(cKDTree(cloud).query(cloud, k=2)[0][:, 1])) for cloud in (a, b))
    gap = float(cKDTree(b).query(a, k=1)[0].min())
    return gap <= TOUCH_SPACINGS * spacing


def _correspondence(points, symmetries, shapes, i, j, delta_sim, pieces=None) -> list[tuple[int, int]]:
    """Pairs (region of i, region of j) that are parts of one copy under i's transforms.

    The part of copy 0 in ``j`` is ``b0``, the region of ``j`` nearest (by centroid) to
    region 0 of ``i``, nearer to it than to any other region of ``i``, and touching
    it (the pieces a person calls one copy are next to each other). Every transform ``0 -> k`` of
    ``i`` must then carry ``b0`` onto a distinct region of ``j`` (its centroid within
    half the region's RMS radius, then the Chamfer residual within ``delta_sim``):
    that region is the part of copy ``k`` in ``j``. Empty when any of it fails.
    """
    a, b = symmetries[i], symmetries[j]
    if not a.alignments:
        return []
    centroids_a = np.array([shape.centroid for shape in shapes[i]])
    centroids_b = np.array([shape.centroid for shape in shapes[j]])
    b0 = int(np.argmin(np.linalg.norm(centroids_b - centroids_a[0], axis=1)))
    if int(np.argmin(np.linalg.norm(centroids_a - centroids_b[b0], axis=1))) != 0:
        return []
    if not _touching(points[a.regions[0]], points[b.regions[b0]]):
        return []
    pairs, used = [(0, b0)], {b0}
    for k, alignment in enumerate(a.alignments, start=1):
        m = _affine(alignment)
        moved = m[:3, :3] @ centroids_b[b0] + m[:3, 3]
        distance = np.linalg.norm(centroids_b - moved, axis=1)
        hit = int(np.argmin(distance))
        if hit in used or distance[hit] >= 0.5 * shapes[j][hit].radius:
            return []
        residual = composed_alignment(points, b.regions[b0], b.regions[hit], m, pieces=pieces)
        if residual.distance > delta_sim:
            return []
        pairs.append((k, hit))
        used.add(hit)
    return pairs


class _CloudIndex:
    """The cloud's k-d tree and median point spacing, built on first use and shared
    by every merge attempt (a tree of a 16k-point cloud costs tens of milliseconds,
    and merging tries tens of components)."""

    def __init__(self, points: np.ndarray) -> None:
        self.points = points
        self._tree: cKDTree | None = None
        self._spacing: float | None = None

    @property
    def tree(self) -> cKDTree:
        if self._tree is None:
            self._tree = cKDTree(self.points)
        return self._tree

    @property
    def spacing(self) -> float:
        if self._spacing is None:
            probe = self.points[:: max(1, len(self.points) // 4096)]
            self._spacing = float(np.median(self.tree.query(probe, k=2)[0][:, 1]))
        return self._spacing


def _merge_component(points, symmetries, component, nodes, node_of, copies, delta_sim, cloud,
                     pieces=None):  # fmt: skip
    # The copies: classes of matched regions (the same copy, or parts of one copy).
    classes: dict[int, list[int]] = {}
    for s in component:
        for r in range(len(symmetries[s].regions)):
            classes.setdefault(copies.find(node_of[(s, r)]), []).append(node_of[(s, r)])
    if any(len({nodes[n][0] for n in group}) < len(group) for group in classes.values()):
        return None  # two regions of one hypothesis in one copy: not one symmetry
    copy_ids = sorted(classes)
    region_of = {
        c: np.unique(np.concatenate([symmetries[s].regions[r] for s, r in map(nodes.__getitem__,
                                                                              classes[c])]))
        for c in copy_ids
    }  # fmt: skip
    # Reference: the copy with the smallest point index (as regions are ordered).
    copy_ids.sort(key=lambda c: int(region_of[c][0]))
    index = {c: k for k, c in enumerate(copy_ids)}
    # Known maps between copies (from each member: 0 -> a and 0 -> b give a -> b), and
    # the d_ICP each member verified between its regions (kept for copies that are
    # exactly one member region).
    edges: dict[int, list[tuple[int, np.ndarray]]] = {k: [] for k in range(len(copy_ids))}
    known = np.full((len(copy_ids), len(copy_ids)), np.nan)
    single = [len(classes[c]) == 1 for c in copy_ids]
    for s in component:
        symmetry = symmetries[s]
        maps = [np.eye(4)] + [_affine(a) for a in symmetry.alignments]
        ks = [index[copies.find(node_of[(s, r)])] for r in range(len(symmetry.regions))]
        for ra, ka in enumerate(ks):
            for rb, kb in enumerate(ks):
                if ra != rb:
                    edges[ka].append((kb, maps[rb] @ np.linalg.inv(maps[ra])))
                    value = float(symmetry.pairwise[ra, rb])
                    if single[ka] and single[kb] and np.isfinite(value):
                        known[ka, kb] = (
                            min(value, known[ka, kb]) if np.isfinite(known[ka, kb]) else value
                        )
    # Breadth-first from the reference: the map 0 -> k along the first path found.
    to_copy: dict[int, np.ndarray] = {0: np.eye(4)}
    queue = [0]
    while queue:
        k = queue.pop(0)
        for other, m in edges[k]:
            if other not in to_copy:
                to_copy[other] = m @ to_copy[k]
                queue.append(other)
    regions = [region_of[c] for c in copy_ids]
    regions, completed = _complete_copies(cloud, symmetries, component, nodes, classes,
                                          copy_ids, regions, to_copy)  # fmt: skip
    if regions is None:
        return None
    single = [one and not done for one, done in zip(single, completed, strict=True)]
    known[~np.outer(single, single)] = np.nan
    alignments = []
    for k in range(1, len(regions)):
        alignment = composed_alignment(points, regions[0], regions[k], to_copy[k], pieces=pieces)
        if alignment.distance > delta_sim:
            return None
        alignments.append(alignment)
    pairwise = np.zeros((len(regions), len(regions)))
    for a in range(len(regions)):
        for b in range(a + 1, len(regions)):
            given = [v for v in (known[a, b], known[b, a]) if np.isfinite(v)]
            value = min(given) if given else np.nan
            if not given:
                m = to_copy[b] @ np.linalg.inv(to_copy[a])
                value = composed_alignment(points, regions[a], regions[b], m, pieces=pieces).distance
                if value > delta_sim:
                    return None
            pairwise[a, b] = pairwise[b, a] = value
    first = symmetries[component[0]]
    return replace(
        first,
        regions=regions,
        pairwise=pairwise,
        alignments=alignments,
        clusters=sorted({c for s in component for c in symmetries[s].clusters}),
        growth=None,
        merged_from=[sorted(int(c) for c in symmetries[s].clusters) for s in component],
    )


# ---------------------------------------------------------------------- structure
def describe_transform(alignment: Alignment) -> dict[str, Any]:
    """Name the map ``x -> scale * matrix @ x + translation`` of one alignment.

    Returns
    -------
    dict
        ``kind``: ``identity``, ``translation``, ``rotation`` (``angle_deg``,
        ``axis`` unit vector, ``point`` on the axis line nearest the origin,
        ``slide``: translation along the axis, 0 for a pure rotation),
        ``reflection`` (``normal``, ``offset``: the plane ``normal . x = offset``,
        ``slide``: the glide in the plane's direction), ``improper rotation``
        (``angle_deg``, ``axis``); with ``scale`` and ``translation`` always.
    """
    rotation = np.asarray(alignment.matrix, dtype=np.float64)
    translation = np.asarray(alignment.translation, dtype=np.float64)
    out: dict[str, Any] = {
        "scale": float(alignment.scale),
        "translation": translation.tolist(),
    }
    if np.linalg.det(rotation) > 0:
        angle = float(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1.0, 1.0)))
        if angle < ANGLE_TOL:
            out["kind"] = (
                "identity" if np.linalg.norm(translation) < DISTANCE_TOL else "translation"
            )
            return out
        values, vectors = np.linalg.eig(rotation)
        axis = np.real(vectors[:, np.argmin(np.abs(values - 1))])
        axis /= np.linalg.norm(axis)
        axis = axis if axis[np.argmax(np.abs(axis))] > 0 else -axis
        slide = float(axis @ translation)
        # Points p with (R - I) p = -(t - slide * axis), the one nearest the origin.
        point = np.linalg.lstsq(rotation - np.eye(3), -(translation - slide * axis), rcond=None)[0]
        point -= (point @ axis) * axis
        out.update(kind="rotation", angle_deg=float(np.rad2deg(angle)), axis=axis.tolist(),
                   point=point.tolist(), slide=slide)  # fmt: skip
        return out
    values, vectors = np.linalg.eig(rotation)
    normal = np.real(vectors[:, np.argmin(np.abs(values + 1))])
    normal /= np.linalg.norm(normal)
    normal = normal if normal[np.argmax(np.abs(normal))] > 0 else -normal
    householder = np.eye(3) - 2 * np.outer(normal, normal)
    # Orthogonal matrices a rotation by θ apart differ by 2√2 sin(θ/2) (Frobenius).
    if np.linalg.norm(rotation - householder) < 2 * np.sqrt(2) * np.sin(ANGLE_TOL / 2):
        offset = float(normal @ translation) / 2
        glide = translation - 2 * offset * normal
        out.update(kind="reflection", normal=normal.tolist(), offset=offset,
                   slide=float(np.linalg.norm(glide)))  # fmt: skip
        return out
    proper = -rotation
    angle = float(np.arccos(np.clip((np.trace(proper) - 1) / 2, -1.0, 1.0)))
    out.update(kind="improper rotation", angle_deg=float(np.rad2deg(angle)), axis=normal.tolist())
    return out
