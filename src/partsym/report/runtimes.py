"""Rule runtimes from Snakemake ``benchmark:`` files.

:func:`read_benchmark_tsv` reads one file (columns :data:`BENCHMARK_COLUMNS` and
more, numeric ones as float); :func:`runtime_table` aggregates many files, or a
folder of them, per rule: ``rule, jobs, total_s, mean_s, max_s, max_rss_mb,
cpu_s``, slowest total first. A file's rule is what the caller says, Snakemake's
``rule_name`` column, or its path (``.../benchmarks/<rule>/<wildcards>.tsv``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path

import pandas as pd

BENCHMARK_COLUMNS = ("s", "h:m:s", "max_rss", "max_vms", "max_uss", "max_pss", "io_in", "io_out")
"""Leading columns of a Snakemake ``benchmark:`` file (MB for memory and I/O)."""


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
