"""Recall of detected symmetries against ground-truth part groups.

:func:`group_recall` counts a ground-truth group as recovered when one detected
symmetry has regions in at least two distinct parts of the group, each region at
least ``purity`` (default one half) inside its part; it takes the regions of every
symmetry and the ``(n,)`` part label of every cloud point. :func:`gt_part_groups`
turns the generator's ``gt_groups.json`` (PartNet leaf ids) into part indices of a
cloud. See ``docs/detect.md``.
"""

from __future__ import annotations

import numpy as np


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
