"""Recall of detected symmetries against ground-truth part groups.

:func:`group_recall` counts a ground-truth group as recovered when one detected
symmetry has regions in at least two distinct parts of the group, each region at
least ``purity`` (default one half) inside its part; it takes the regions of every
symmetry and the ``(n,)`` part label of every cloud point. :func:`claimed_groups` is the stricter count of the benchmarks: a group is found
when one symmetry claims at least three quarters of its parts, each part by a
distinct region holding most of it. :func:`gt_part_groups`
turns the generator's ``gt_groups.json`` (PartNet leaf ids) into part indices of a
cloud. See ``docs/detect.md``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

#: A true group is found when one symmetry claims at least this share of its parts.
CLAIM_SHARE = 0.75
#: A region claims a part when it holds more than this share of the part's points.
CLAIM_MAJORITY = 0.5


# ------------------------------------------------------------------ evaluation
def group_recall(
    regions_per_symmetry: list[list[np.ndarray]],
    part: np.ndarray,
    groups: list[list[int]],
    *,
    purity: float = 0.5,
) -> tuple[float, list[bool]]:
    """Fraction of ground-truth part groups that some detected symmetry recovers.

    A group is recovered when one symmetry has regions in at least two distinct
    parts of the group, each such region lying at least ``purity`` inside its
    part (majority part by point count).

    Parameters
    ----------
    regions_per_symmetry : list of list of (m,) int
        E.g. ``[s.regions for s in detection.symmetries]`` (or the grown regions).
    part : (n,) int
        Part index of every cloud point (``cloud.part``).
    groups : list of list of int
        Part indices of each ground-truth group (see :func:`gt_part_groups`).
    purity : float

    Returns
    -------
    recall : float
        NaN when there are no groups.
    recovered : list of bool
        Per group.
    """
    part = np.asarray(part)
    hits: list[set[int]] = []
    for regions in regions_per_symmetry:
        parts = set()
        for region in regions:
            labels = part[np.asarray(region, dtype=np.int64)]
            labels = labels[labels >= 0]
            if not len(labels):
                continue
            values, counts = np.unique(labels, return_counts=True)
            best = int(np.argmax(counts))
            if counts[best] >= purity * len(region):
                parts.add(int(values[best]))
        hits.append(parts)
    recovered = [any(len(set(g) & h) >= 2 for h in hits) for g in groups]
    recall = float(np.mean(recovered)) if groups else float("nan")
    return recall, recovered


def gt_part_groups(gt_groups: dict, part_ids: list[int]) -> list[list[int]]:
    """Ground-truth groups (``gt_groups.json``, PartNet leaf ids) as cloud part indices.

    Parameters
    ----------
    gt_groups : dict
        The parsed ``gt_groups.json``.
    part_ids : list of int
        ``cloud.meta["part_ids"]``: the leaf id of each part index.
    """
    position = {int(pid): i for i, pid in enumerate(part_ids)}
    return [
        [position[int(p)] for p in group["parts"] if int(p) in position]
        for group in gt_groups.get("groups", [])
    ]


def claimed_groups(
    regions_per_symmetry: list[list[np.ndarray]],
    part: np.ndarray,
    groups: list[list[int]],
    *,
    share: float = CLAIM_SHARE,
    majority: float = CLAIM_MAJORITY,
) -> list[bool]:
    """Which true part groups some one symmetry claims.

    A region claims a part when it holds more than ``majority`` of the part's
    points (area-uniform samples, so of its area). A symmetry claims the parts of a
    group that its regions claim with each part by a distinct region (a maximum
    matching of regions to parts, so one region over two legs claims one of them),
    and the group is found when some symmetry claims at least ``share`` of its parts.

    Parameters
    ----------
    regions_per_symmetry : list of list of (m,) int
        Point indices of every region of every detected symmetry.
    part : (n,) int
        Part index of every cloud point (-1 for none).
    groups : list of list of int
        Part indices of each true group.
    share, majority : float

    Returns
    -------
    list of bool
        Per group, in order.
    """
    part = np.asarray(part, dtype=np.int64).reshape(-1)
    # a part of a group may have no point in the cloud (too small to be sampled)
    n_parts = max(
        int(part.max()) + 1 if len(part) else 0,
        max((max(g) for g in groups if len(g)), default=-1) + 1,
    )
    part_size = np.bincount(part[part >= 0], minlength=n_parts)
    holds = []  # per symmetry: (regions, n_parts) bool, region holds most of the part
    for regions in regions_per_symmetry:
        table = np.zeros((len(regions), n_parts), dtype=bool)
        for r, region in enumerate(regions):
            labels = part[np.asarray(region, dtype=np.int64)]
            counts = np.bincount(labels[labels >= 0], minlength=n_parts)
            table[r] = counts > majority * np.maximum(part_size, 1)
        holds.append(table)
    found = []
    for group in groups:
        members = np.asarray(sorted(set(group)), dtype=np.int64)
        needed = math.ceil(share * len(members) - 1e-9)
        best = 0
        for table in holds:
            edges = table[:, members] if len(table) else np.zeros((0, len(members)), bool)
            if edges.sum() < needed:
                continue
            matching = maximum_bipartite_matching(csr_matrix(edges.astype(np.int8)), perm_type="column")
            best = max(best, int((matching >= 0).sum()))
        found.append(bool(len(members)) and best >= needed)
    return found
