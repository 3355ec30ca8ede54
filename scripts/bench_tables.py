"""The benchmark tables of one or more runs as Markdown, from their result files.

    .venv/bin/python scripts/bench_tables.py furniture                     # results/furniture/
    .venv/bin/python scripts/bench_tables.py furniture furniture_no_merge --bench psb
    .venv/bin/python scripts/bench_tables.py bench --categories chair table

Reads ``results/<run>/all_categories.csv`` (written with ``report.md``; every
category's rows and the pooled rows) and prints, per benchmark (``pspsb``, ``psb``:
PSB on the verified hypotheses, the paper's; ``psb_grown``: on the grown regions),
one table with a row per category, run and model: IoU, COV and, for PSB, the group
recall, each with its bootstrap 95 % interval over shapes, ICP, #Models of the
shapes evaluated, and the number of true groups. The figures in the docs are
printed by this script.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
BENCHMARKS = {"pspsb": "PSPSB", "psb": "PSB", "psb_grown": "PSB grown"}


def interval(row: pd.Series, metric: str, digits: int = 3) -> str:
    """``0.512 [0.401, 0.633]``, or ``–`` when the value is missing."""
    value = row.get(metric, math.nan)
    if value is None or pd.isna(value):
        return "–"
    lo, hi = row.get(f"{metric}_lo", math.nan), row.get(f"{metric}_hi", math.nan)
    bounds = "" if pd.isna(lo) else f" [{lo:.{digits}f}, {hi:.{digits}f}]"
    return f"{value:.{digits}f}{bounds}"


def run_table(run: str) -> pd.DataFrame:
    folder = REPO / "results" if run == "default" else REPO / "results" / run
    path = folder / "all_categories.csv"
    if not path.exists():
        raise SystemExit(f"{path}: no such file (run the workflow's report target of {run} first)")
    return pd.read_csv(path).assign(run=run)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "runs", nargs="+", help="run names (results/<run>/; 'default' for results/)"
    )
    parser.add_argument("--bench", nargs="+", default=list(BENCHMARKS), choices=list(BENCHMARKS))
    parser.add_argument("--categories", nargs="+", help="category slugs or names (default: all)")
    parser.add_argument("--models", nargs="+", help="models (default: all)")
    parser.add_argument("--pooled-only", action="store_true", help="only the pooled rows")
    args = parser.parse_args()
    frame = pd.concat([run_table(run) for run in args.runs], ignore_index=True)
    frame = frame[frame["category"] != "All (mean)"]
    if args.categories:
        wanted = {c.lower().replace("_", "") for c in args.categories}
        frame = frame[
            frame["category"].str.lower().str.replace("_", "").isin(wanted)
            | (frame["category"] == "All (pooled)")
        ]
    if args.models:
        frame = frame[frame["model"].isin(args.models)]
    if args.pooled_only:
        frame = frame[frame["category"] == "All (pooled)"]
    names = {name.lower().replace(" ", "_"): name for name in frame["benchmark"].unique()}
    for bench in args.bench:
        label = BENCHMARKS[bench]
        rows = frame[frame["benchmark"] == names.get(bench, label)]
        if rows.empty:
            rows = frame[frame["benchmark"].str.lower().str.replace(" ", "_") == bench]
        if rows.empty:
            continue
        recall = "group_recall" in rows and rows["group_recall"].notna().any()
        header = "| category | run | model | IoU [95 %] | COV [95 %] |"
        header += " group recall [95 %] | groups |" if recall else ""
        header += " ICP | #M / shapes |"
        print(f"{label}\n")
        print(header)
        print("|" + "---|" * (header.count("|") - 1))
        for _, row in rows.iterrows():
            cells = [str(row["category"]), str(row["run"]), str(row["model"])]
            cells += [interval(row, "IoU"), interval(row, "COV")]
            if recall:
                groups = row.get("n_groups", math.nan)
                cells += [
                    interval(row, "group_recall"),
                    "–" if pd.isna(groups) else str(int(groups)),
                ]
            icp = row.get("ICP", math.nan)
            cells += [
                "–" if pd.isna(icp) else f"{icp:.4f}",
                f"{int(row['#Models'])} / {int(row['n_shapes'])}",
            ]
            print("| " + " | ".join(cells) + " |")
        print()


if __name__ == "__main__":
    main()
