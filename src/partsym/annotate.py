"""Part-level symmetry ground truth (the SymPartNet protocol, DESIGN §5).

Two leaf parts are symmetric when their d_ICP is at most a per-category
threshold δ_sym; the ground-truth groups are the connected components with at
least two parts of that relation. On the synthetic dataset the constructed groups
(``gt_groups.json``) are known too, so δ_sym can be calibrated against them on a
calibration split and the two ground truths compared on the test split.

This module holds the building blocks; the workflow stage that runs them per
shape is still to come.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from partsym.errors import InputError
from partsym.io.mesh import Shape

__all__ = [
    "PairScores",
    "calibrate_threshold",
    "constructed_groups",
    "pair_scores",
    "sample_part_clouds",
    "threshold_groups",
]


def sample_part_clouds(
    shape: Shape, points_per_part: int = 1024, *, seed: int = 0
) -> list[np.ndarray]:
    """Area-uniform samples of every part, each part sampled on its own.

    Sampling parts separately (rather than splitting one cloud of the shape)
    gives small parts such as handles as many points as large ones.

    Parameters
    ----------
    shape : Shape
        A segmented mesh (``face_part`` indexes ``part_names``).
    points_per_part : int
    seed : int

    Returns
    -------
    list of (points_per_part, 3) float64
        One cloud per part, in ``shape.part_names`` order, in input coordinates.
    """
    if not shape.is_mesh or not shape.part_names:
        raise InputError(shape.source, "part annotation needs a segmented mesh")
    rng = np.random.default_rng(seed)
    clouds = []
    for part in range(len(shape.part_names)):
        faces = shape.faces[shape.face_part == part]
        if len(faces) == 0:
            raise InputError(
                shape.source, f"part {shape.part_ids[part]} has no triangles left after cleaning"
            )
        mesh = trimesh.Trimesh(shape.vertices, faces, process=False, validate=False)
        points, _ = trimesh.sample.sample_surface(mesh, points_per_part, seed=rng)
        clouds.append(np.asarray(points, dtype=np.float64))
    return clouds


def threshold_groups(distances: np.ndarray, threshold: float) -> list[list[int]]:
    """Connected components (≥ 2 members) of the relation ``distances <= threshold``.

    Parameters
    ----------
    distances : (n, n) float
        Symmetric pairwise distances (the diagonal is ignored).
    threshold : float

    Returns
    -------
    list of list of int
        Sorted members of each group, groups sorted by their first member.
    """
    distances = np.asarray(distances, dtype=np.float64)
    if distances.ndim != 2 or distances.shape[0] != distances.shape[1]:
        raise ValueError(f"distances must be square, got {distances.shape}")
    n = len(distances)
    related = (distances <= threshold) | (distances.T <= threshold)
    np.fill_diagonal(related, False)
    _, labels = connected_components(csr_matrix(related), directed=False)
    groups = [sorted(np.flatnonzero(labels == label).tolist()) for label in np.unique(labels)]
    return sorted((g for g in groups if len(g) >= 2), key=lambda g: g[0]) if n else []


def _pairs(groups: list[list[int]]) -> set[tuple[int, int]]:
    return {
        (a, b)
        for group in groups
        for i, a in enumerate(sorted(group))
        for b in sorted(group)[i + 1 :]
    }


@dataclass(frozen=True)
class PairScores:
    """Pairwise agreement of two groupings of the same parts.

    A pair of parts counts as positive when both parts are in one group.
    Precision is 1 when nothing is predicted, recall is 1 when nothing is true.
    """

    true_positive: int
    false_positive: int
    false_negative: int

    @property
    def precision(self) -> float:
        predicted = self.true_positive + self.false_positive
        return self.true_positive / predicted if predicted else 1.0

    @property
    def recall(self) -> float:
        actual = self.true_positive + self.false_negative
        return self.true_positive / actual if actual else 1.0

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r else 0.0

    def __add__(self, other: PairScores) -> PairScores:
        return PairScores(
            self.true_positive + other.true_positive,
            self.false_positive + other.false_positive,
            self.false_negative + other.false_negative,
        )


def pair_scores(predicted: list[list[int]], truth: list[list[int]]) -> PairScores:
    """Pairwise true/false positives and false negatives of ``predicted`` against ``truth``."""
    predicted_pairs, true_pairs = _pairs(predicted), _pairs(truth)
    return PairScores(
        len(predicted_pairs & true_pairs),
        len(predicted_pairs - true_pairs),
        len(true_pairs - predicted_pairs),
    )


def calibrate_threshold(
    matrices: list[np.ndarray], truths: list[list[list[int]]], candidates: np.ndarray
) -> tuple[float, list[dict]]:
    """Choose δ_sym maximising the pooled pairwise F1 over calibration shapes.

    Parameters
    ----------
    matrices : list of (p, p) float
        Part d_ICP matrices of the calibration shapes.
    truths : list of groups
        Constructed groups (part indices) of the same shapes.
    candidates : (t,) float
        Thresholds to try.

    Returns
    -------
    threshold : float
        The best candidate; ties go to the smallest (the stricter relation).
    sweep : list of dict
        ``threshold, precision, recall, f1`` per candidate.
    """
    if len(matrices) != len(truths) or not matrices:
        raise ValueError("need one truth per matrix and at least one shape")
    sweep = []
    for threshold in np.sort(np.asarray(candidates, dtype=np.float64)):
        total = PairScores(0, 0, 0)
        for matrix, truth in zip(matrices, truths, strict=True):
            total = total + pair_scores(threshold_groups(matrix, threshold), truth)
        sweep.append(
            {
                "threshold": float(threshold),
                "precision": total.precision,
                "recall": total.recall,
                "f1": total.f1,
            }
        )
    best = max(sweep, key=lambda row: (row["f1"], -row["threshold"]))
    return best["threshold"], sweep


def constructed_groups(shape_dir: str | os.PathLike, part_ids: list[int]) -> list[list[int]]:
    """The synthetic generator's groups, as indices into ``part_ids``.

    Parameters
    ----------
    shape_dir : path
        ``data_v0/{anno_id}`` holding ``gt_groups.json``.
    part_ids : list of int
        Leaf node ids in the order of the loaded shape's parts.
    """
    path = Path(shape_dir) / "gt_groups.json"
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(path, "no constructed ground truth (not a synthetic shape?)") from None
    except json.JSONDecodeError as error:
        raise InputError(path, f"not valid JSON ({error})") from None
    position = {int(node): i for i, node in enumerate(part_ids)}
    groups = []
    for group in record.get("groups", []):
        missing = [node for node in group["parts"] if int(node) not in position]
        if missing:
            raise InputError(
                path, f"group names leaf ids {missing} that the hierarchy does not have"
            )
        groups.append(sorted(position[int(node)] for node in group["parts"]))
    return sorted(groups, key=lambda g: g[0])
