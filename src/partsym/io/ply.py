"""Writing point clouds as binary PLY (for viewers such as MeshLab or CloudCompare)."""

from __future__ import annotations

import os

import numpy as np

from partsym.io.store import atomic_path

__all__ = ["write_points_ply"]


def write_points_ply(
    path: str | os.PathLike,
    points: np.ndarray,
    *,
    normals: np.ndarray | None = None,
    colors: np.ndarray | None = None,
    labels: np.ndarray | None = None,
) -> None:
    """Write points (and optional normals, RGB colours, integer labels) as binary PLY.

    Parameters
    ----------
    path : path
    points : (n, 3) float
    normals : (n, 3) float, optional
    colors : (n, 3) uint8, optional
    labels : (n,) int, optional
        Written as an ``int label`` property (e.g. the part or region of each point).
    """
    points = np.asarray(points, dtype=np.float32)
    n = len(points)
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if normals is not None:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if colors is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    if labels is not None:
        fields += [("label", "<i4")]
    rows = np.empty(n, dtype=fields)
    rows["x"], rows["y"], rows["z"] = points.T
    if normals is not None:
        rows["nx"], rows["ny"], rows["nz"] = np.asarray(normals, dtype=np.float32).T
    if colors is not None:
        rows["red"], rows["green"], rows["blue"] = np.asarray(colors, dtype=np.uint8).T
    if labels is not None:
        rows["label"] = np.asarray(labels, dtype=np.int32)
    ply_types = {"<f4": "float", "u1": "uchar", "<i4": "int"}
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {n}"]
    header += [f"property {ply_types[dtype]} {name}" for name, dtype in fields]
    header.append("end_header")
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(("\n".join(header) + "\n").encode("ascii"))
            handle.write(rows.tobytes())
