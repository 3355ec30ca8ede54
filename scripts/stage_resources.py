"""Resource use per stage and per shape from a run's Snakemake benchmark records.

    .venv/bin/python scripts/stage_resources.py                      # all of results/logs
    .venv/bin/python scripts/stage_resources.py results/logs/icp/<key> results/logs/patches/<key>

Each batch job's ``benchmark:`` file (``results/logs/<stage>/.../<batch>.benchmark.tsv``)
is matched with its batch manifest (``results/cache/<stage>/.../batches/<batch>.json``)
to count its shapes, so the table gives wall and CPU seconds per shape as well as
per job — the figures to size cluster limits with (docs/cluster.md). Jobs
without a manifest (training, benchmark tables) count as one unit.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))


def manifest_of(tsv: Path, logs: Path, cache: Path) -> Path:
    relative = tsv.relative_to(logs)
    batch = tsv.name.removesuffix(".benchmark.tsv")
    return cache / relative.parent / "batches" / f"{batch}.json"


def shapes_in(manifest: Path) -> int | None:
    try:
        return len(json.loads(manifest.read_text())["shapes"])
    except (OSError, ValueError, KeyError):
        return None


def stage_table(files: list[Path], logs: Path, cache: Path) -> pd.DataFrame:
    from partsym.report.runtimes import read_benchmark_tsv

    rows = []
    for tsv in files:
        frame = read_benchmark_tsv(tsv)
        shapes = shapes_in(manifest_of(tsv, logs, cache))
        rows.append({
            "stage": tsv.relative_to(logs).parts[0],
            "shapes": shapes or 1,
            "batched": shapes is not None,
            "wall_s": frame["s"].mean(),
            "cpu_s": frame["cpu_time"].mean() if "cpu_time" in frame else float("nan"),
            "max_rss_mb": frame["max_rss"].max() if "max_rss" in frame else float("nan"),
        })  # fmt: skip
    if not rows:
        return pd.DataFrame()
    jobs = pd.DataFrame(rows)
    table = jobs.groupby("stage").agg(
        jobs=("wall_s", "size"),
        shapes=("shapes", "sum"),
        wall_s=("wall_s", "sum"),
        cpu_s=("cpu_s", "sum"),
        max_job_wall_s=("wall_s", "max"),
        max_rss_mb=("max_rss_mb", "max"),
    )
    table["wall_s_per_shape"] = table["wall_s"] / table["shapes"]
    table["cpu_s_per_shape"] = table["cpu_s"] / table["shapes"]
    return table.sort_values("wall_s", ascending=False).round(1)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("places", nargs="*", type=Path,
                        help="benchmark files or folders below results/logs (default: all of it)")
    parser.add_argument("--results", type=Path, default=Path("results"),
                        help="the results folder holding logs/ and cache/")
    args = parser.parse_args()
    logs, cache = args.results / "logs", args.results / "cache"
    places = args.places or [logs]
    files = sorted({f for p in places
                    for f in ([p] if p.is_file() else p.rglob("*.benchmark.tsv"))})  # fmt: skip
    if not files:
        print(f"stage_resources: no benchmark files under {', '.join(map(str, places))}",
              file=sys.stderr)  # fmt: skip
        return 1
    table = stage_table([f.resolve() for f in files], logs.resolve(), cache.resolve())
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(table.to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
