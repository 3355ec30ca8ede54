"""Sampled point clouds (the ``sample`` stage): :class:`Cloud` and :func:`sample_shape`.

:func:`sample_shape` samples a mesh area-uniformly (or subsamples a point file),
normalises the points into the unit ball (docs/design.md §3: mean 0, largest norm
1) and picks FPS patch centres. A :class:`Cloud` holds points ``(n, 3)``, normals
``(n, 3)``, the source face ``(n,)`` and part label ``(n,)`` of every point, the
centres ``(C,)`` in FPS order, the normalisation (``centre``, ``scale``) that maps
it back to input units, and a ``meta`` dict (source, parameters, part names and
ids). :func:`estimate_normals` gives normals to point files without them. The
``.npz`` cloud store is written and read by :mod:`partsym.io.artefacts`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from partsym import __version__
from partsym.errors import InputError
from partsym.geometry.sampling import farthest_point_sampling, normalize
from partsym.io.mesh import Shape

CLOUD_FORMAT = 1


@dataclass
class Cloud:
    """A normalised, sampled point cloud with patch centres.

    Attributes
    ----------
    points : (n, 3) float32
        Normalised points: mean 0, largest norm 1.
    normals : (n, 3) float32
        Unit normals (face normals for mesh input; given or estimated for points).
    face : (n,) int64
        Source face of each point, ``-1`` for point-file input.
    part : (n,) int32
        Part index of each point (into ``meta["part_names"]``), ``-1`` when unsegmented.
    centres : (c,) int64
        FPS indices of the patch centres, in FPS order.
    centre : (3,) float64
        Mean subtracted during normalisation, in input units.
    scale : float
        Divisor applied after centring; ``points * scale + centre`` gives input units.
    meta : dict
        Provenance: source, parameters, part names and ids, package version.
    """

    points: np.ndarray
    normals: np.ndarray
    face: np.ndarray
    part: np.ndarray
    centres: np.ndarray
    centre: np.ndarray
    scale: float
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.points)

    def to_input_units(self, points: np.ndarray | None = None) -> np.ndarray:
        """Undo the normalisation: ``(n, 3)`` points in the input's coordinates."""
        points = self.points if points is None else points
        return np.asarray(points, dtype=np.float64) * self.scale + self.centre


def sample_shape(shape: Shape, n_points: int, n_centres: int, *, seed: int = 0) -> Cloud:
    """Sample a cloud from a shape and choose its FPS patch centres.

    Parameters
    ----------
    shape : Shape
        A mesh (sampled area-uniformly) or a point set (subsampled uniformly at
        random without replacement; it must hold at least ``n_points`` points).
    n_points : int
        Points in the cloud (paper: 2^16).
    n_centres : int
        Patch centres chosen by FPS (paper: 2^11), ``<= n_points``.
    seed : int
        Seed of the sampler; the same shape and seed give the same cloud.

    Returns
    -------
    Cloud

    Raises
    ------
    InputError
        A point set with too few points, or invalid counts.
    """
    if n_points < 1:
        raise InputError(shape.source, f"n_points must be positive, got {n_points}")
    if not 1 <= n_centres <= n_points:
        raise InputError(shape.source, f"n_centres must be in [1, {n_points}], got {n_centres}")
    rng = np.random.default_rng(seed)
    if shape.is_mesh:
        mesh = trimesh.Trimesh(shape.vertices, shape.faces, process=False, validate=False)
        points, face = trimesh.sample.sample_surface(mesh, n_points, seed=rng)
        face = np.asarray(face, dtype=np.int64)
        normals = np.asarray(mesh.face_normals[face], dtype=np.float64)
        # A Shape built directly may have no face_part: unsegmented, like
        # shape_from_arrays's -1 for every face.
        part = (
            shape.face_part[face].astype(np.int32)
            if shape.face_part is not None
            else np.full(len(face), -1, dtype=np.int32)
        )
    else:
        available = len(shape.vertices)
        if available < n_points:
            raise InputError(
                shape.source,
                f"holds {available} points, fewer than the {n_points} requested (use --points {available} or fewer)",
            )
        chosen = np.sort(rng.choice(available, size=n_points, replace=False))
        points = shape.vertices[chosen]
        face = np.full(n_points, -1, dtype=np.int64)
        part = np.full(n_points, -1, dtype=np.int32)
        normals = (
            shape.point_normals[chosen]
            if shape.point_normals is not None
            else estimate_normals(points)
        )
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    normalized, centre, scale = normalize(np.asarray(points, dtype=np.float64))
    normalized = normalized.astype(np.float32)
    centres = farthest_point_sampling(normalized, n_centres)
    meta = {
        "format": CLOUD_FORMAT,
        "source": shape.source,
        "n_points": int(n_points),
        "n_centres": int(n_centres),
        "seed": int(seed),
        "kind": "mesh" if shape.is_mesh else "points",
        "part_names": list(shape.part_names),
        "part_ids": [int(i) for i in shape.part_ids],
        "partsym_version": __version__,
    }
    return Cloud(
        points=normalized,
        normals=normals.astype(np.float32),
        face=face,
        part=part,
        centres=centres,
        centre=np.asarray(centre, dtype=np.float64),
        scale=float(scale),
        meta=meta,
    )


def estimate_normals(points: np.ndarray, k: int = 24) -> np.ndarray:
    """Unoriented normals by PCA of the k nearest neighbours (Open3D).

    Parameters
    ----------
    points : (n, 3) float
    k : int

    Returns
    -------
    normals : (n, 3) float64
    """
    import open3d as o3d  # heavy import, only needed for point-file input

    cloud = o3d.geometry.PointCloud(
        o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64))
    )
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=min(k, max(len(points) - 1, 1))))
    return np.asarray(cloud.normals, dtype=np.float64)
