"""Geometry of one shape: area-uniform sampling and FPS, geodesic distances, clouds, patches.

Stage order: ``sample`` (:mod:`.cloud`, :mod:`.sampling`) -> ``patches``
(:mod:`.patches` over :mod:`.geodesic`).
"""

from partsym.geometry.cloud import (
    Cloud,
    sample_shape,
)
from partsym.geometry.geodesic import (
    GeodesicSolver,
    Nearest,
    NearestTask,
    knn_graph,
    smallest_k,
)
from partsym.geometry.patches import (
    PAPER_SIZES,
    PATCH_POINTS,
    PatchSet,
    compute_patches,
    euclidean_nearest,
    patch_fps,
)
from partsym.geometry.sampling import (
    farthest_point_sampling,
    farthest_point_sampling_reference,
    normalize,
)

__all__ = [
    "Cloud",
    "GeodesicSolver",
    "Nearest",
    "NearestTask",
    "PAPER_SIZES",
    "PATCH_POINTS",
    "PatchSet",
    "compute_patches",
    "euclidean_nearest",
    "farthest_point_sampling",
    "farthest_point_sampling_reference",
    "knn_graph",
    "normalize",
    "patch_fps",
    "sample_shape",
    "smallest_k",
]
