"""Figures and the report page: point renders, growth curves and sweep plots
(:mod:`.figures`), the detection preview (:mod:`.preview`, mesh views drawn by
:mod:`.render`), the HTML viewer of a detection (:mod:`.viewer`), rule runtimes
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
    class_palette,
    colour_classes,
    region_colours,
    write_mesh_preview,
    write_preview,
)
from partsym.report.render import (
    render_views,
)
from partsym.report.runtimes import (
    BENCHMARK_COLUMNS,
    read_benchmark_tsv,
    runtime_table,
)
from partsym.report.viewer import (
    write_viewer,
)

__all__ = [
    "BENCHMARK_COLUMNS",
    "GREY",
    "class_palette",
    "colour_classes",
    "markdown_table",
    "plot_group_panels",
    "plot_growth_curves",
    "read_benchmark_tsv",
    "region_colours",
    "render_views",
    "runtime_table",
    "write_mesh_preview",
    "write_preview",
    "write_report",
    "write_viewer",
]
