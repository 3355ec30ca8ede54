"""Symmetry detection (paper §3.4-3.5), in stage order.

:mod:`.embedding` (patch features: an encoder or
:mod:`partsym.geometry.descriptors`) -> :mod:`.cluster`
(HDBSCAN) -> :mod:`.regions` (hypotheses) -> :mod:`.verify` (ICP check) ->
:mod:`.grow` (region growing); :mod:`.detector` runs the chain for one shape,
:mod:`.records` is the ``symmetries.json`` schema, :mod:`.output` writes the
files of ``partsym detect``, :mod:`.recall` scores detections against groups.
"""

from partsym.detect.cluster import (
    cluster_distances,
    cluster_embeddings,
    cosine_distance_matrix,
)
from partsym.detect.detector import (
    DEFAULT_PARAMS,
    Detection,
    Symmetry,
    detect,
    detection_params,
    drop_covered_groups,
    find_symmetries,
    grow_symmetries,
)
from partsym.detect.embedding import (
    DESCRIPTOR,
    Embedder,
    embed_patches,
    gather_patches,
    patch_rows,
    resolve_embedder,
)
from partsym.detect.grow import (
    Growth,
    GrowthField,
    grow_regions,
    growth_field,
)
from partsym.detect.output import (
    FaceLabels,
    face_labels,
    write_detection,
)
from partsym.detect.recall import (
    claimed_groups,
    group_recall,
    gt_part_groups,
)
from partsym.detect.records import (
    SYMMETRIES_FORMAT,
    detection_record,
    growth_record,
    symmetry_record,
)
from partsym.detect.regions import (
    CentreNeighbourhood,
    Hypothesis,
    Refiner,
    centre_neighbourhood,
    hypotheses_from_labels,
    merge_duplicates,
    point_spacing,
)
from partsym.detect.verify import (
    REASONS,
    Verification,
    split_regions,
    verify_regions,
)
from partsym.geometry.descriptors import (
    BLOCK_WEIGHTS,
    DESCRIPTOR_DIM,
    describe,
)

__all__ = [
    "BLOCK_WEIGHTS",
    "CentreNeighbourhood",
    "DEFAULT_PARAMS",
    "DESCRIPTOR",
    "DESCRIPTOR_DIM",
    "Detection",
    "Embedder",
    "FaceLabels",
    "Growth",
    "GrowthField",
    "Hypothesis",
    "REASONS",
    "Refiner",
    "SYMMETRIES_FORMAT",
    "Symmetry",
    "Verification",
    "centre_neighbourhood",
    "cluster_distances",
    "cluster_embeddings",
    "cosine_distance_matrix",
    "describe",
    "detect",
    "detection_params",
    "detection_record",
    "drop_covered_groups",
    "embed_patches",
    "face_labels",
    "find_symmetries",
    "gather_patches",
    "claimed_groups",
    "group_recall",
    "grow_regions",
    "grow_symmetries",
    "growth_field",
    "growth_record",
    "gt_part_groups",
    "hypotheses_from_labels",
    "merge_duplicates",
    "patch_rows",
    "point_spacing",
    "resolve_embedder",
    "split_regions",
    "symmetry_record",
    "verify_regions",
    "write_detection",
]
