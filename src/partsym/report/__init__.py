"""Figures and the report page: point renders, growth curves and sweep plots
(:mod:`.figures`), the detection preview (:mod:`.preview`), rule runtimes
(:mod:`.runtimes`), ``report.md`` / ``report.html`` (:mod:`.page`).
"""

from partsym.report.figures import (
    plot_group_panels,
    plot_growth_curves,
)
from partsym.report.page import (
    markdown_table,
    write_report,
)
from partsym.report.preview import (
    GREY,
    region_colours,
    write_preview,
)
from partsym.report.runtimes import (
    BENCHMARK_COLUMNS,
    read_benchmark_tsv,
    runtime_table,
)

__all__ = [
    "BENCHMARK_COLUMNS",
    "GREY",
    "markdown_table",
    "plot_group_panels",
    "plot_growth_curves",
    "read_benchmark_tsv",
    "region_colours",
    "runtime_table",
    "write_preview",
    "write_report",
]
