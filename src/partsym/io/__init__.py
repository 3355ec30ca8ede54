"""Input and output: shapes, point clouds and artefacts.

Shapes are read by :mod:`.mesh` (meshes and point files; :func:`load_any` also takes
a PartNet shape folder) and :mod:`.partnet` (the PartNet layout); :mod:`.ply` writes
point clouds; :mod:`.store` holds atomic writing, digests and failure records;
:mod:`.artefacts` (not imported here: it sits above the algorithm packages) the
stores of every stage's artefacts.
"""

from partsym.io.mesh import Shape, load_shape, shape_from_arrays
from partsym.io.partnet import index_partnet, leaf_parts, load_partnet_shape, read_hierarchy
from partsym.io.ply import write_points_ply


def load_any(path) -> Shape:
    """Load a shape file, or a PartNet shape folder (``data_v0/{anno_id}``) with its parts.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Shape
    """
    import os

    if os.path.isdir(path) and os.path.exists(os.path.join(path, "result_after_merging.json")):
        return load_partnet_shape(path)
    return load_shape(path)


__all__ = [
    "Shape",
    "index_partnet",
    "leaf_parts",
    "load_any",
    "load_partnet_shape",
    "load_shape",
    "read_hierarchy",
    "shape_from_arrays",
    "write_points_ply",
]
