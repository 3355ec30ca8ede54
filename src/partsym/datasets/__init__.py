"""Datasets: the embedded synthetic generator (PartNet layout with exact symmetry GT).

The generator's public API lives in :mod:`partsym.datasets.synthetic` and is
re-exported here.
"""

from partsym.datasets.synthetic import (
    CATEGORIES,
    EXTRA_CATEGORIES,
    ShapeSpec,
    SyntheticShape,
    generate_shape,
    plan,
    write_dataset,
    write_shape,
)

__all__ = [
    "CATEGORIES",
    "EXTRA_CATEGORIES",
    "ShapeSpec",
    "SyntheticShape",
    "generate_shape",
    "plan",
    "write_dataset",
    "write_shape",
]
