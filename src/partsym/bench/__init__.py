"""The PSPSB and PSB benchmarks (paper §4.1): metrics (:mod:`.metrics`), the two
protocols (:mod:`.pspsb`, :mod:`.psb`), the threshold sweep (:mod:`.sweep`) and the
per-shape and summary tables (:mod:`.tables`).
"""

from partsym.bench.metrics import (
    ShapeMetrics,
    cosine_distances,
    group_max_distance,
    iou_matrix,
    iou_points,
    shape_metrics,
)
from partsym.bench.psb import (
    evaluate_psb_shape,
    psb_predicted_groups,
    psb_truth_groups,
)
from partsym.bench.pspsb import (
    evaluate_pspsb_shape,
    pspsb_point_groups,
    pspsb_predict,
)
from partsym.bench.sweep import (
    CRITERIA,
    PAPER_THRESHOLDS,
    CalibrationShape,
    candidate_thresholds,
    sweep_thresholds,
)
from partsym.bench.tables import (
    SHAPE_COLUMNS,
    SUMMARY_COLUMNS,
    read_per_shape,
    shape_record,
    summarize,
    write_per_shape,
    write_summary,
)

__all__ = [
    "CRITERIA",
    "CalibrationShape",
    "PAPER_THRESHOLDS",
    "SHAPE_COLUMNS",
    "SUMMARY_COLUMNS",
    "ShapeMetrics",
    "candidate_thresholds",
    "cosine_distances",
    "evaluate_psb_shape",
    "evaluate_pspsb_shape",
    "group_max_distance",
    "iou_matrix",
    "iou_points",
    "psb_predicted_groups",
    "psb_truth_groups",
    "pspsb_point_groups",
    "pspsb_predict",
    "read_per_shape",
    "shape_metrics",
    "shape_record",
    "summarize",
    "sweep_thresholds",
    "write_per_shape",
    "write_summary",
]
