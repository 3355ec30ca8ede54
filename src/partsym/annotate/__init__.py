"""Part-level ground truth (docs/design.md §5): part clouds and part d_ICP (:mod:`.parts`),
threshold groups, delta_sym calibration and agreement scores (:mod:`.groups`).
"""

from partsym.annotate.groups import (
    PairScores,
    calibrate_threshold,
    choose_delta_sym,
    ground_truth,
    pair_scores,
    threshold_groups,
)
from partsym.annotate.parts import (
    PartSet,
    annotate_parts,
    constructed_groups,
    sample_part_clouds,
)

__all__ = [
    "PairScores",
    "PartSet",
    "annotate_parts",
    "calibrate_threshold",
    "choose_delta_sym",
    "constructed_groups",
    "ground_truth",
    "pair_scores",
    "sample_part_clouds",
    "threshold_groups",
]
