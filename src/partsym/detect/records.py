"""The JSON records of a detection: the ``symmetries.json`` schema.

:func:`detection_record` is the whole ``symmetries.json`` of ``partsym detect``
(:data:`SYMMETRIES_FORMAT`, :data:`SYMMETRIES_VERSION`; input, model, parameters,
counts, symmetries), :func:`symmetry_record` one accepted symmetry (regions as
point indices into the cloud, the ``R x R`` pairwise d_ICP, the transforms from
region 0 onto each other region, its growth) and :func:`growth_record` one
symmetry's growth (grown regions, chosen step, d_ICP curve). The workflow's
``symmetries/{sid}.json`` and ``grown/{sid}.json`` are made of the same records.
Pairwise d_ICP values that were not computed are written as ``null``, and no
timings are recorded, so the same input and seed give the same bytes. The schema
is documented in ``docs/detect.md``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from partsym import __version__
from partsym.detect.detector import Detection, Symmetry, cloud_spacing
from partsym.detect.groups import identify_group
from partsym.detect.grow import Growth
from partsym.detect.merge import affine_matrix

SYMMETRIES_FORMAT = "partsym.symmetries"


#: 2: ``group`` names the symmetry's group from its copies (``name``, ``kind``
#: among :data:`partsym.detect.groups.KINDS`); the growth has no group of its own.
SYMMETRIES_VERSION = 2


# ------------------------------------------------------------------ records
def _number(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _matrix(values: np.ndarray) -> list[list[float | None]]:
    return [[_number(v) for v in row] for row in np.asarray(values, dtype=np.float64)]


def growth_record(growth: Growth) -> dict[str, Any]:
    """JSON record of one symmetry's growth (see docs/detect.md)."""
    scale = growth.d_geo_max / max(growth.steps - 1, 1)
    return {
        "regions": [region.astype(int).tolist() for region in growth.regions],
        "region_sizes": [int(len(region)) for region in growth.regions],
        "step": growth.step,
        "steps": growth.steps,
        "delta_d": growth.delta_d,
        "d_geo_max": growth.d_geo_max,
        "pairwise_d_icp": _matrix(growth.pairwise),
        "method": growth.method,
        "transforms4": None if growth.transforms is None else growth.transforms.tolist(),
        "curve": [
            {"step": int(s), "delta_d": float(s * scale), "d_icp": float(v), "complete": bool(c)}
            for s, v, c in zip(growth.evaluated, growth.curve, growth.complete, strict=True)
        ],
    }


def symmetry_record(
    symmetry: Symmetry, index: int, points: np.ndarray | None = None
) -> dict[str, Any]:
    """JSON record of one symmetry (see docs/detect.md).

    ``group`` is ``symmetry.group`` where it was named, else named here from the
    cloud ``points`` ((n, 3); None where neither: ``"group": null``).
    """
    group = symmetry.group
    if group is None and points is not None:
        group = identify_group(points, symmetry.copies, symmetry.transforms, cloud_spacing(points))
    return {
        "id": index,
        "clusters": [int(c) for c in symmetry.clusters],
        "split_from": symmetry.split_from,
        "merged_from": symmetry.merged_from,
        "whole_pieces": symmetry.whole_pieces,
        "group": None if group is None else group.record(),
        "significance": None if symmetry.significance is None else symmetry.significance.record(),
        "regions": [region.astype(int).tolist() for region in symmetry.regions],
        "region_sizes": [int(len(region)) for region in symmetry.regions],
        "pairwise_d_icp": _matrix(symmetry.pairwise),
        "max_d_icp": float(np.nanmax(symmetry.pairwise)),
        "transforms": [
            {
                "from": 0,
                "to": j + 1,
                "matrix": alignment.matrix.tolist(),
                "reflection": bool(alignment.reflection),
                "translation": alignment.translation.tolist(),
                "scale": float(alignment.scale),
                "matrix4": affine_matrix(alignment),
                "d_icp": float(alignment.distance),
            }
            for j, alignment in enumerate(symmetry.alignments)
        ],
        "grown": None if symmetry.growth is None else growth_record(symmetry.growth),
    }


def _mesh_record(shape) -> dict[str, Any] | None:
    """The input mesh that ``face_labels.npz`` labels; None for points or a bare cloud."""
    if shape is None or shape.faces is None:
        return None
    return {
        "n_vertices": int(len(shape.vertices)),
        "n_faces": int(len(shape.faces)),
        "face_labels": "face_labels.npz",
    }


def detection_record(detection: Detection) -> dict[str, Any]:
    """The ``symmetries.json`` content of a detection (deterministic, no timings)."""
    cloud, patches = detection.cloud, detection.patches
    meta = cloud.meta
    return {
        "format": SYMMETRIES_FORMAT,
        "version": SYMMETRIES_VERSION,
        "partsym_version": __version__,
        "input": {
            "source": meta.get("source"),
            "kind": meta.get("kind"),
            "n_points": int(len(cloud)),
            "n_centres": int(len(cloud.centres)),
            "sample_seed": meta.get("seed"),
            "sizes": [int(s) for s in patches.sizes],
            "patch_method": patches.method,
            "normalisation": {"centre": cloud.centre.tolist(), "scale": float(cloud.scale)},
            "cloud": "cloud.ply",
            "mesh": _mesh_record(detection.shape),
        },
        "model": detection.model,
        "parameters": detection.params,
        "counts": {k: v for k, v in detection.counts.items() if k != "centre_spacing"},
        "symmetries": [
            symmetry_record(s, i, cloud.points) for i, s in enumerate(detection.symmetries)
        ],
    }
