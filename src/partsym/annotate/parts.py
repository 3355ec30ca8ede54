"""Part clouds and part d_ICP of one shape (the ``parts`` step of the ``annotate`` stage).

The ground truth follows the SymPartNet protocol (docs/design.md §5): two leaf parts
are symmetric when their d_ICP is at most a per-category threshold δ_sym
(:mod:`partsym.annotate.groups`). This module computes what that relation needs.
:func:`sample_part_clouds` samples every leaf part on its own, area-uniformly (so a
handle gets as many points as a seat); :func:`annotate_parts` returns a
:class:`PartSet` with the part clouds ``(P, n, 3)``, the part d_ICP matrix ``(P, P)``
(not computed for shapes with more than ``max_parts`` parts, which are skipped)
and, on the synthetic dataset, the generator's constructed groups
(:func:`constructed_groups`, from ``gt_groups.json``). The part store is written and
read by :mod:`partsym.io.artefacts`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from partsym.errors import InputError
from partsym.io.mesh import Shape


def sample_part_clouds(
    shape: Shape, points_per_part: int = 4096, *, seed: int = 0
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
    if shape.faces is None or not shape.part_names:  # not shape.is_mesh, spelt to narrow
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
    points_per_part: int = 4096,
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
    from partsym.icp.align import icp_distance_matrix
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
