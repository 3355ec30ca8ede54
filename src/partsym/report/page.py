"""The benchmark report page: ``report.md`` and ``report.html``.

:func:`write_report` gathers what the benchmark stage produced (per-category PSPSB
and PSB tables, threshold sweeps, figures, a per-rule runtime table) into
``report.md`` (figures linked, copied to ``figures/``) and a self-contained
``report.html`` (figures embedded); :func:`markdown_table` formats a DataFrame as
Markdown. Sweep plots come from :mod:`.figures`, runtime tables from
:mod:`.runtimes`.
"""

from __future__ import annotations

import base64
import html
import math
import os
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from partsym.io.store import atomic_path
from partsym.report.figures import plot_sweep


def _format_cell(value, float_format: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, (float, np.floating)):
        return _format_float(float(value), float_format)
    return str(value)


def _format_float(value: float, float_format: str) -> str:
    # small values (d_ICP, thresholds such as 0.00025) keep 4 significant digits
    if value != 0.0 and abs(value) < 0.1:
        return format(value, ".4g")
    return format(value, float_format)


def markdown_table(frame: pd.DataFrame, float_format: str = ".4f") -> str:
    """A GitHub-flavoured Markdown table of a DataFrame (NaN shown as "–")."""
    columns = [str(c) for c in frame.columns]
    escape = lambda text: text.replace("|", "\\|")  # noqa: E731
    lines = [
        "| " + " | ".join(escape(c) for c in columns) + " |",
        "|" + "|".join("---" for _ in columns) + "|",
    ]
    for row in frame.itertuples(index=False):
        cells = [escape(_format_cell(v, float_format)) for v in row]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _html_table(frame: pd.DataFrame, float_format: str = ".4f") -> str:
    return frame.to_html(
        index=False,
        border=0,
        na_rep="–",
        float_format=lambda v: _format_float(v, float_format),
        classes="table",
    )


def _sweep_summary(sweeps: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    rows = []
    for name, sweep in sweeps.items():
        chosen = sweep[sweep["chosen"].astype(bool)] if "chosen" in sweep else sweep.iloc[:0]
        row = chosen.iloc[0] if len(chosen) else None
        rows.append(
            {
                "sweep": name,
                "criterion": sweep.attrs.get("criterion", ""),
                "candidates": len(sweep),
                "δ_sym": row["threshold"] if row is not None else math.nan,
                "IoU": row["IoU"] if row is not None else math.nan,
                "COV": row["COV"] if row is not None else math.nan,
                "#Models": int(row["n_models"]) if row is not None else 0,
            }
        )
    return pd.DataFrame(rows)


_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em; }
table.table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }
table.table th, table.table td { border-bottom: 1px solid #ccc; padding: 0.25em 0.7em; text-align: right; }
table.table th:first-child, table.table td:first-child { text-align: left; }
figure { margin: 1em 0 2em; } figure img { max-width: 100%; }
figcaption { font-size: 0.9em; color: #444; }
"""


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in str(text)).strip("_") or "x"


def write_report(
    out_dir: str | os.PathLike,
    *,
    pspsb_tables: Mapping[str, pd.DataFrame] | None = None,
    psb_tables: Mapping[str, pd.DataFrame] | None = None,
    psb_grown_tables: Mapping[str, pd.DataFrame] | None = None,
    table1: pd.DataFrame | None = None,
    table1_category: str | None = None,
    all_categories: pd.DataFrame | None = None,
    sweeps: Mapping[str, pd.DataFrame] | None = None,
    runtimes: pd.DataFrame | None = None,
    figures: Mapping[str, str | os.PathLike] | Sequence[tuple[str, str | os.PathLike]] = (),
    title: str = "partsym benchmark report",
    notes: str | None = None,
    params: Mapping | None = None,
) -> dict[str, Any]:
    """Write ``report.md`` and ``report.html`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if needed; figures are copied to ``out_dir/figures/``.
    pspsb_tables, psb_tables : mapping of str to DataFrame, optional
        Category -> per-model summary (:func:`partsym.bench.summarize`); PSB on
        the verified hypotheses (the paper's protocol).
    psb_grown_tables : mapping of str to DataFrame, optional
        The same for PSB on the grown regions (ours).
    table1 : DataFrame, optional
        One category in the paper's Table 1 layout (:func:`partsym.bench.tables.table1`),
        of ``table1_category``.
    all_categories : DataFrame, optional
        :func:`partsym.bench.tables.all_categories`.
    sweeps : mapping of str to DataFrame, optional
        Name (e.g. ``"symcl / chair"``) -> threshold sweep
        (:func:`partsym.bench.sweep_thresholds`); each is plotted and its choice
        tabulated.
    runtimes : DataFrame, optional
        Per-rule runtimes (:func:`runtime_table`).
    figures : mapping of caption to PNG path, or sequence of (caption, path)
        Further figures (group renders, growth curves, ...), in order.
    title : str
    notes : str, optional
        A Markdown paragraph placed under the title (plain text in HTML).
    params : mapping, optional
        Run parameters listed at the end (e.g. thresholds, config subset).

    Returns
    -------
    dict
        ``{"markdown": path, "html": path, "figures": [paths]}``.
    """
    out_dir = Path(out_dir)
    figure_dir = out_dir / "figures"
    figure_dir.mkdir(parents=True, exist_ok=True)
    sections: list[tuple[str, list]] = []  # (heading, [("table", df) | ("figure", caption, path)])
    items: list[tuple[Any, ...]]

    if table1 is not None and len(table1):
        sections.append((f"Table 1 layout ({table1_category})",
                         [("table", table1.reset_index())]))  # fmt: skip
    for heading, tables in (
        ("PSPSB (pre-segmented)", pspsb_tables),
        ("PSB (full shape, verified hypotheses: the paper's protocol)", psb_tables),
        ("PSB on the grown regions (ours)", psb_grown_tables),
    ):
        items = []
        for category, table in (tables or {}).items():
            items.append(("subheading", str(category)))
            items.append(("table", table))
        if items:
            sections.append((heading, items))
    if all_categories is not None and len(all_categories):
        sections.append(("All categories", [("table", all_categories)]))

    if sweeps:
        items = [("table", _sweep_summary(sweeps))]
        for name, sweep in sweeps.items():
            png = figure_dir / f"sweep_{_slug(name)}.png"
            plot_sweep(sweep, png, title=f"PSPSB threshold sweep: {name}")
            items.append(("figure", f"Threshold sweep {name}", png))
        sections.append(("PSPSB threshold selection (calibration shapes)", items))

    figure_list = list(figures.items()) if isinstance(figures, Mapping) else list(figures)
    if figure_list:
        items = []
        for caption, source in figure_list:
            source = Path(source)
            if not source.is_file():
                raise FileNotFoundError(f"figure {caption!r}: no file {source}")
            target = figure_dir / source.name
            if source.resolve() != target.resolve():
                if target.exists():  # two figures with one name: keep both
                    target = figure_dir / f"{_slug(caption)}_{source.name}"
                shutil.copyfile(source, target)
            items.append(("figure", caption, target))
        sections.append(("Figures", items))

    if runtimes is not None:
        sections.append(("Runtimes (Snakemake benchmark files)", [("table", runtimes)]))
    if params:
        frame = pd.DataFrame(
            {"parameter": list(params), "value": [str(v) for v in params.values()]}
        )
        sections.append(("Parameters", [("table", frame)]))

    markdown, body = [f"# {title}", ""], [f"<h1>{html.escape(title)}</h1>"]
    if notes:
        markdown += [notes, ""]
        body.append(f"<p>{html.escape(notes)}</p>")
    written: list[Path] = []
    for heading, items in sections:
        markdown += [f"## {heading}", ""]
        body.append(f"<h2>{html.escape(heading)}</h2>")
        for item in items:
            if item[0] == "subheading":
                markdown += [f"### {item[1]}", ""]
                body.append(f"<h3>{html.escape(item[1])}</h3>")
            elif item[0] == "table":
                markdown += [markdown_table(item[1]), ""]
                body.append(_html_table(item[1]))
            else:
                _, caption, path = item
                written.append(path)
                relative = path.relative_to(out_dir).as_posix()
                markdown += [f"![{caption}]({relative})", "", f"*{caption}*", ""]
                data = base64.b64encode(path.read_bytes()).decode("ascii")
                body.append(
                    f'<figure><img alt="{html.escape(caption)}" src="data:image/png;base64,{data}">'
                    f"<figcaption>{html.escape(caption)}</figcaption></figure>"
                )
    page = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head>\n<body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )
    md_path, html_path = out_dir / "report.md", out_dir / "report.html"
    with atomic_path(md_path) as tmp:
        tmp.write_text("\n".join(markdown).rstrip() + "\n", encoding="utf-8")
    with atomic_path(html_path) as tmp:
        tmp.write_text(page, encoding="utf-8")
    return {"markdown": md_path, "html": html_path, "figures": written}
