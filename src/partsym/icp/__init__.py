"""The ICP distance d_ICP between patches (docs/design.md §3): public API in :mod:`.align`,
the compiled k-d tree, cell-table and solver kernels in :mod:`.kernels`.
"""

from partsym.icp.align import (
    DELTA_SIM,
    ICP_POINTS,
    SIGN_MATRICES,
    Alignment,
    PreparedCloud,
    chamfer_distance,
    icp_align,
    icp_cross,
    icp_distance,
    icp_distance_matrix,
    icp_rows,
    initial_matrices,
    prepare,
    validate_cloud,
)

__all__ = [
    "Alignment",
    "DELTA_SIM",
    "ICP_POINTS",
    "PreparedCloud",
    "SIGN_MATRICES",
    "chamfer_distance",
    "icp_align",
    "icp_cross",
    "icp_distance",
    "icp_distance_matrix",
    "icp_rows",
    "initial_matrices",
    "prepare",
    "validate_cloud",
]
