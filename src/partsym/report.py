"""The benchmark report: tables, figures and runtimes as Markdown and HTML.

:func:`write_report` gathers what the benchmark stage produced (per-category
PSPSB and PSB tables, threshold sweeps, figures, Snakemake ``benchmark:``
runtimes) into ``report.md`` (figures linked, in ``figures/``) and a
self-contained ``report.html`` (figures embedded). The figure helpers render
with Matplotlib's Agg backend, so no display is needed.
"""

from __future__ import annotations

import base64
import html
import math
import os
import shutil
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from partsym.bench import plot_sweep
from partsym.io.store import atomic_path

__all__ = [
    "BENCHMARK_COLUMNS",
    "markdown_table",
    "plot_group_panels",
    "plot_growth_curves",
    "read_benchmark_tsv",
    "runtime_table",
    "write_report",
]

BENCHMARK_COLUMNS = ("s", "h:m:s", "max_rss", "max_vms", "max_uss", "max_pss", "io_in", "io_out")
"""Leading columns of a Snakemake ``benchmark:`` file (MB for memory and I/O)."""

# Tab10 without grey, which marks the points of no group.
_GROUP_COLOURS = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
)
_UNGROUPED = "#d0d0d0"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | os.PathLike) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    _pyplot().close(fig)
    return Path(path)


# --------------------------------------------------------------------------- runtimes


def read_benchmark_tsv(path: str | os.PathLike) -> pd.DataFrame:
    """Read one Snakemake ``benchmark:`` file.

    Parameters
    ----------
    path : path
        Tab-separated, one header line then one row per repeat; columns
        ``s, h:m:s, max_rss, max_vms, max_uss, max_pss, io_in, io_out,
        mean_load, cpu_time`` (newer Snakemake adds ``rule_name`` and more).

    Returns
    -------
    DataFrame
        Numeric columns as float (``NA`` / ``-`` become NaN), plus ``path``.
    """
    frame = pd.read_csv(path, sep="\t", na_values=["NA", "-", ""])
    if "s" not in frame.columns:
        raise ValueError(f"{path}: not a Snakemake benchmark file (no 's' column)")
    for column in frame.columns:
        if column not in ("h:m:s", "rule_name", "wildcards", "params", "resources", "jobid"):
            frame[column] = pd.to_numeric(frame[column], errors="coerce")
    frame["path"] = str(path)
    return frame


def _rule_from_path(path: Path) -> str:
    # Convention: .../benchmarks/<rule>/<wildcards>.tsv; otherwise the folder name.
    parts = path.parts
    if "benchmarks" in parts[:-1]:
        after = parts[parts.index("benchmarks") + 1 :]
        return after[0] if len(after) > 1 else path.stem
    return path.parent.name or path.stem


def runtime_table(
    paths: Iterable[str | os.PathLike] | str | os.PathLike,
    *,
    rule_of: Callable[[Path], str] | None = None,
) -> pd.DataFrame:
    """Aggregate Snakemake benchmark files per rule.

    Parameters
    ----------
    paths : iterable of path, or a folder
        Benchmark ``.tsv`` files, or a folder searched recursively for them.
    rule_of : callable(Path) -> str, optional
        Names the rule of a file. Default: the file's ``rule_name`` column when
        Snakemake wrote one, else the folder below ``benchmarks/`` in its path
        (``.../benchmarks/<rule>/<wildcards>.tsv``), else its parent folder.

    Returns
    -------
    DataFrame
        One row per rule, slowest total first: ``rule, jobs, total_s, mean_s,
        max_s, max_rss_mb, cpu_s`` (a job's repeats are averaged first).
    """
    if isinstance(paths, (str, os.PathLike)) and Path(paths).is_dir():
        files = sorted(Path(paths).rglob("*.tsv"))
    elif isinstance(paths, (str, os.PathLike)):
        files = [Path(paths)]
    else:
        files = [Path(p) for p in paths]
    rows = []
    for file in files:
        frame = read_benchmark_tsv(file)
        if rule_of is not None:
            rule = rule_of(file)
        elif "rule_name" in frame and frame["rule_name"].notna().any():
            rule = str(frame["rule_name"].dropna().iloc[0])
        else:
            rule = _rule_from_path(file)
        rows.append(
            {
                "rule": rule,
                "s": frame["s"].mean(),
                "max_rss": frame["max_rss"].max() if "max_rss" in frame else math.nan,
                "cpu_time": frame["cpu_time"].mean() if "cpu_time" in frame else math.nan,
            }
        )
    columns = ["rule", "jobs", "total_s", "mean_s", "max_s", "max_rss_mb", "cpu_s"]
    if not rows:
        return pd.DataFrame(columns=columns)
    jobs = pd.DataFrame(rows)
    table = (
        jobs.groupby("rule", sort=False)
        .agg(
            jobs=("s", "size"),
            total_s=("s", "sum"),
            mean_s=("s", "mean"),
            max_s=("s", "max"),
            max_rss_mb=("max_rss", "max"),
            cpu_s=("cpu_time", lambda v: v.sum(min_count=1)),
        )
        .reset_index()
        .sort_values(["total_s", "rule"], ascending=[False, True], kind="stable")
        .reset_index(drop=True)
    )
    return table[columns]


# --------------------------------------------------------------------------- figures


def _view_coordinates(points: np.ndarray, up: str) -> np.ndarray:
    # Matplotlib's 3D axes have z up; PartNet and the synthetic set have y up.
    order = {"x": (1, 2, 0), "y": (0, 2, 1), "z": (0, 1, 2)}[up]
    return points[:, order]


def _point_colours(n: int, groups: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Per point a colour index (-1: no group); a point in several groups takes the first."""
    label = np.full(n, -1, dtype=np.int64)
    for g, members in enumerate(groups):
        members = np.asarray(members, dtype=np.int64).reshape(-1)
        members = members[(members >= 0) & (members < n)]
        free = members[label[members] < 0]
        label[free] = g
    colours = np.array([_UNGROUPED, *_GROUP_COLOURS], dtype=object)
    return label, colours[np.where(label < 0, 0, 1 + label % len(_GROUP_COLOURS))]


def plot_group_panels(
    points: np.ndarray,
    panels: Mapping[str, Sequence],
    path: str | os.PathLike,
    *,
    title: str | None = None,
    up: str = "y",
    elevation: float = 20.0,
    azimuth: float = -60.0,
    max_points: int = 4096,
    point_size: float = 2.0,
) -> Path:
    """Render one cloud several times, coloured by the groups of each panel.

    For the "GT vs SymCL vs SymML" figures: every panel shows the same points
    from the same fixed oblique view, each group in its own colour, points of
    no group in light grey. Overlapping groups (allowed in predictions) show
    the first group's colour.

    Parameters
    ----------
    points : (n, 3) float
        The evaluation cloud (IoU points for PSPSB, the sampled cloud for PSB).
    panels : mapping of str to sequence of (k_i,) int
        Panel title -> groups as point indices, e.g. ``{"GT": ..., "SymCL": ...}``.
    path : path
        Output ``.png``.
    title : str, optional
    up : {"x", "y", "z"}
        The shape's up axis (PartNet: ``y``).
    elevation, azimuth : float
        Camera angles in degrees (fixed, so figures are comparable).
    max_points : int
        Points drawn at most (an evenly strided subset, the same for all panels).
    point_size : float

    Returns
    -------
    Path
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {points.shape}")
    if up not in ("x", "y", "z"):
        raise ValueError(f"up must be x, y or z, got {up!r}")
    if not panels:
        raise ValueError("need at least one panel")
    plt = _pyplot()
    shown = np.arange(len(points))
    if len(points) > max_points:
        shown = np.linspace(0, len(points) - 1, max_points).astype(np.int64)
    xyz = _view_coordinates(points, up)
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 1e-9)
    fig = plt.figure(figsize=(3.2 * len(panels), 3.4), dpi=110)
    for k, (name, groups) in enumerate(panels.items()):
        ax = fig.add_subplot(1, len(panels), k + 1, projection="3d")
        label, colours = _point_colours(len(points), groups)
        # grey first so that grouped points are drawn on top
        order = shown[np.argsort(label[shown] >= 0, kind="stable")]
        ax.scatter(*xyz[order].T, c=list(colours[order]), s=point_size, depthshade=False, lw=0)
        ax.view_init(elev=elevation, azim=azimuth)
        for axis, c in zip("xyz", centre, strict=True):
            getattr(ax, f"set_{axis}lim")(c - half, c + half)
        ax.set_box_aspect((1, 1, 1), zoom=1.3)
        ax.set_axis_off()
        count = f"{len(groups)} group" + ("" if len(groups) == 1 else "s")
        ax.set_title(f"{name} ({count})", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def plot_growth_curves(
    curves: Mapping[str, Sequence[float]] | Sequence[Sequence[float]],
    path: str | os.PathLike,
    *,
    bound: float = 0.01,
    steps: Mapping[str, Sequence[float]] | Sequence[Sequence[float]] | None = None,
    chosen: Mapping[str, float] | Sequence[float] | None = None,
    xlabel: str = "growth step",
    title: str = "Region growing",
) -> Path:
    """d_ICP of each symmetry over the region-growing steps (paper Fig. 6).

    Parameters
    ----------
    curves : mapping of str to (k,) float, or sequence of them
        Per symmetry, the largest pairwise d_ICP of its regions at each
        evaluated step (``partsym.grow.Growth.curve``).
    path : path
        Output ``.png``.
    bound : float
        The growth bound (``detect.grow_delta``, paper 0.01), drawn dashed.
    steps : like ``curves``, optional
        The x value of each curve point (``Growth.evaluated``, or δ_d);
        default ``0 .. k-1``.
    chosen : mapping of str to float, or sequence, optional
        Per symmetry the chosen step (``Growth.step``), marked with a dot;
        default the last point within ``bound``.
    xlabel, title : str

    Returns
    -------
    Path
    """
    if not isinstance(curves, Mapping):
        curves = {f"Symmetry {i + 1}": c for i, c in enumerate(curves)}
    names = list(curves)
    if steps is not None and not isinstance(steps, Mapping):
        steps = dict(zip(names, steps, strict=True))
    if chosen is not None and not isinstance(chosen, Mapping):
        chosen = dict(zip(names, chosen, strict=True))
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.8), dpi=110)
    for k, name in enumerate(names):
        values = np.asarray(curves[name], dtype=np.float64)
        x = np.arange(len(values)) if steps is None else np.asarray(steps[name], float)
        if x.shape != values.shape:
            raise ValueError(f"{name}: {len(x)} steps for {len(values)} curve values")
        colour = _GROUP_COLOURS[k % len(_GROUP_COLOURS)]
        ax.plot(x, values, "-", marker=".", color=colour, lw=1.2, ms=4, label=name)
        if chosen is not None and name in chosen:
            at = np.flatnonzero(x == chosen[name])
        else:
            at = np.flatnonzero(values <= bound)[-1:]
        if len(at):
            ax.plot(x[at[-1]], values[at[-1]], "o", color=colour, ms=6)
    ax.axhline(bound, color="black", ls="--", lw=0.8, label=f"bound {bound:g}")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("max pairwise d_ICP")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


# --------------------------------------------------------------------------- tables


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


# --------------------------------------------------------------------------- report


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
    sweeps: Mapping[str, pd.DataFrame] | None = None,
    runtimes: pd.DataFrame | None = None,
    figures: Mapping[str, str | os.PathLike] | Sequence[tuple[str, str | os.PathLike]] = (),
    title: str = "partsym benchmark report",
    notes: str | None = None,
    params: Mapping | None = None,
) -> dict[str, Path]:
    """Write ``report.md`` and ``report.html`` into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if needed; figures are copied to ``out_dir/figures/``.
    pspsb_tables, psb_tables : mapping of str to DataFrame, optional
        Category -> per-model summary (:func:`partsym.bench.summarize`).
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

    for heading, tables in (
        ("PSPSB (pre-segmented)", pspsb_tables),
        ("PSB (full shape)", psb_tables),
    ):
        items = []
        for category, table in (tables or {}).items():
            items.append(("subheading", str(category)))
            items.append(("table", table))
        if items:
            sections.append((heading, items))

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
    written = []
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
