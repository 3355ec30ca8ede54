"""Part-level symmetry ground truth (the SymPartNet protocol, DESIGN §5).

Two leaf parts are symmetric when their d_ICP is at most a per-category
threshold δ_sym; the ground-truth groups are the connected components with at
least two parts of that relation. On the synthetic dataset the constructed groups
(``gt_groups.json``) are known too, so δ_sym can be calibrated against them on a
calibration split and the two ground truths compared on the test split.

The ``annotate`` workflow stage runs in three steps: :func:`annotate_parts` (per
shape: part clouds and their d_ICP matrix, stored with :func:`save_part_set`),
:func:`choose_delta_sym` (per category, on the calibration shapes only) and
:func:`ground_truth` (per shape: the groups at that threshold).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from partsym.errors import InputError
from partsym.io.mesh import Shape
from partsym.io.store import FAILED_KEY, ShapeFailed, array_digest, atomic_path

__all__ = [
    "PARTS_FORMAT",
    "PairScores",
    "PartSet",
    "annotate_parts",
    "calibrate_threshold",
    "choose_delta_sym",
    "constructed_groups",
    "ground_truth",
    "load_part_set",
    "pair_scores",
    "sample_part_clouds",
    "save_part_set",
    "save_part_set_failure",
    "threshold_groups",
]

PARTS_FORMAT = "partsym-parts/1"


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


# ------------------------------------------------------------------ the stage
@dataclass
class PartSet:
    """The leaf parts of one shape, sampled, with their pairwise d_ICP.

    Attributes
    ----------
    part_ids : (P,) int64
        Leaf node ids, in the order of the loaded shape's parts (the cloud's
        ``part`` labels index this order).
    part_names : list of str
    clouds : (P, n, 3) float32
        Area-uniform samples of each part, in input coordinates.
    matrix : (P, P) float64 or None
        Part d_ICP matrix; ``None`` when the shape was skipped.
    constructed : list of list of int or None
        The generator's groups (indices into ``part_ids``); ``None`` for real data.
    skipped : str or None
        Why the matrix was not computed (more than ``max_parts`` parts).
    params : dict
    """

    part_ids: np.ndarray
    part_names: list[str]
    clouds: np.ndarray
    matrix: np.ndarray | None
    constructed: list[list[int]] | None
    skipped: str | None = None
    params: dict = field(default_factory=dict)


def annotate_parts(
    shape_dir: str | os.PathLike,
    *,
    points_per_part: int = 1024,
    max_parts: int = 30,
    seed: int = 0,
    icp: dict | None = None,
    n_jobs: int = 1,
) -> PartSet:
    """Sample every leaf part of a PartNet-layout shape and compute the part d_ICP matrix.

    Shapes with more than ``max_parts`` parts are skipped (the SymPartNet
    protocol): their clouds are kept, the matrix is not computed.

    Parameters
    ----------
    shape_dir : path
        ``data_v0/{anno_id}``.
    icp : dict, optional
        ``restarts``, ``max_iter``, ``method``, ``seed`` for
        :func:`partsym.icp.icp_distance_matrix`.
    """
    from partsym.icp import icp_distance_matrix
    from partsym.io.partnet import load_partnet_shape

    shape = load_partnet_shape(shape_dir)
    icp = dict(icp or {})
    clouds = sample_part_clouds(shape, points_per_part, seed=seed)
    # Real PartNet shapes have no constructed groups; a broken gt_groups.json is an error.
    has_constructed = (Path(shape_dir) / "gt_groups.json").exists()
    constructed = constructed_groups(shape_dir, list(shape.part_ids)) if has_constructed else None
    params = {
        "points_per_part": points_per_part,
        "max_parts": max_parts,
        "seed": seed,
        "icp": {k: icp[k] for k in ("restarts", "max_iter", "method", "seed") if k in icp},
    }
    skipped, matrix = None, None
    if len(clouds) > max_parts:
        skipped = f"{len(clouds)} parts > max_parts {max_parts}"
    elif len(clouds) >= 2:
        matrix = icp_distance_matrix(
            clouds,
            restarts=icp.get("restarts", 30),
            max_iter=icp.get("max_iter", 100),
            seed=icp.get("seed", 0),
            method=icp.get("method", "fast"),
            n_jobs=n_jobs,
        )
    else:
        matrix = np.zeros((len(clouds), len(clouds)))
    return PartSet(
        part_ids=np.asarray(shape.part_ids, dtype=np.int64),
        part_names=list(shape.part_names),
        clouds=np.stack(clouds).astype(np.float32),
        matrix=matrix,
        constructed=constructed,
        skipped=skipped,
        params=params,
    )


def save_part_set(parts: PartSet, path: str | os.PathLike) -> None:
    """Write a :class:`PartSet` atomically as ``.npz`` with a digest of its arrays."""
    arrays = {
        "part_ids": np.ascontiguousarray(parts.part_ids, dtype=np.int64),
        "clouds": np.ascontiguousarray(parts.clouds, dtype=np.float32),
    }
    if parts.matrix is not None:
        arrays["matrix"] = np.ascontiguousarray(parts.matrix, dtype=np.float64)
    meta = {
        "format": PARTS_FORMAT,
        "part_names": parts.part_names,
        "constructed": parts.constructed,
        "skipped": parts.skipped,
        "params": parts.params,
        "digest": array_digest(arrays),
    }
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)


def save_part_set_failure(path: str | os.PathLike, message: str) -> None:
    """Record at ``path`` that the shape's parts could not be annotated, and why."""
    from partsym.cloud import save_cloud_failure  # the same .npz failure record

    save_cloud_failure(path, message)


def load_part_set(path: str | os.PathLike) -> PartSet:
    """Read a part store written by :func:`save_part_set`, checking its digest.

    Raises
    ------
    ShapeFailed
        The file is a failure record.
    InputError
        Missing, truncated, or altered.
    """
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if FAILED_KEY in data.files:
                raise ShapeFailed(path, str(data[FAILED_KEY]))
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in data.files if name != "meta"}
    except FileNotFoundError:
        raise InputError(path, "no such part store") from None
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as error:
        raise InputError(
            path, f"part store is truncated or corrupt ({type(error).__name__})"
        ) from None
    if meta.get("format") != PARTS_FORMAT:
        raise InputError(path, f"not a part store (format {meta.get('format')!r})")
    if meta.get("digest") != array_digest(arrays):
        raise InputError(path, "part store arrays do not match their digest (corrupt file)")
    return PartSet(
        part_ids=arrays["part_ids"],
        part_names=list(meta["part_names"]),
        clouds=arrays["clouds"],
        matrix=arrays.get("matrix"),
        constructed=meta["constructed"],
        skipped=meta["skipped"],
        params=meta["params"],
    )


def choose_delta_sym(
    category: str,
    part_sets: list[PartSet],
    *,
    given: float | None = None,
    grid: dict | None = None,
) -> dict:
    """δ_sym of one category: the configured value, or calibrated on ``part_sets``.

    Calibration (:func:`calibrate_threshold`) needs the generator's constructed
    groups, so it works on the synthetic dataset only; callers pass the
    calibration split (train + val) and never the test split.

    Returns
    -------
    dict
        ``category, delta_sym, source ("config" | "calibrated"), shapes, sweep``.
    """
    if given is not None:
        return {
            "category": category,
            "delta_sym": float(given),
            "source": "config",
            "shapes": 0,
            "sweep": [],
        }
    usable = [p for p in part_sets if p.matrix is not None and p.skipped is None]
    if not usable:
        raise InputError(None, f"{category}: no calibration shapes with a part d_ICP matrix")
    if any(p.constructed is None for p in usable):
        raise InputError(
            None,
            f"{category}: delta_sym cannot be calibrated without constructed groups "
            "(real data): set annotate.delta_sym for this category in the config",
        )
    grid = {"start": 5e-4, "stop": 5e-2, "num": 25} | dict(grid or {})
    candidates = np.geomspace(grid["start"], grid["stop"], int(grid["num"]))
    threshold, sweep = calibrate_threshold(
        [p.matrix for p in usable], [p.constructed for p in usable], candidates
    )
    return {
        "category": category,
        "delta_sym": threshold,
        "source": "calibrated",
        "shapes": len(usable),
        "sweep": sweep,
    }


def ground_truth(parts: PartSet, delta_sym: float, *, sid: str = "", category: str = "") -> dict:
    """The ground-truth record of one shape (``gt/{sid}.json``).

    Returns
    -------
    dict
        ``sid, category, delta_sym, part_ids, part_names, groups`` (indices into
        ``part_ids``), ``group_icp`` (max pairwise d_ICP per group), ``skipped``,
        and for synthetic shapes ``constructed`` with the pairwise ``precision`` and
        ``recall`` of ``groups`` against it.
    """
    record = {
        "sid": sid,
        "category": category,
        "delta_sym": float(delta_sym),
        "part_ids": [int(i) for i in parts.part_ids],
        "part_names": parts.part_names,
        "skipped": parts.skipped,
        "groups": [],
        "group_icp": [],
        "constructed": parts.constructed,
    }
    if parts.skipped is not None or parts.matrix is None:
        return record
    groups = threshold_groups(parts.matrix, delta_sym)
    record["groups"] = groups
    record["group_icp"] = [float(parts.matrix[np.ix_(g, g)].max()) for g in groups]
    if parts.constructed is not None:
        scores = pair_scores(groups, parts.constructed)
        record |= {
            "precision": scores.precision,
            "recall": scores.recall,
            "true_positive": scores.true_positive,
            "false_positive": scores.false_positive,
            "false_negative": scores.false_negative,
        }
    return record
