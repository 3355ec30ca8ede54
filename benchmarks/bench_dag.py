"""Time Snakemake's DAG construction for a whole dataset (a dry run).

    .venv/bin/python benchmarks/bench_dag.py                    # 5 x 2000 = 10 000 shapes
    .venv/bin/python benchmarks/bench_dag.py --per-category 200 --profile

A dry run (`snakemake -n`) of the per-category tables of every configured category
(clouds, patches, icp, annotate, and the pspsb/psb benchmark tables, which pull in
training and detection: the whole DAG), with an overlay that sets
dataset.per_category (synthetic ids are planned at parse time, nothing is
generated). The per-shape stages run one job per batch of
batching.shapes_per_job shapes (--shapes-per-job overrides it; 1 = a job per shape,
the layout before batching; --baseline times that in the same run). Prints the wall time, the job count per rule and the target (< 60 s
for 10 000 shapes). --profile reruns it under cProfile and prints where the time
goes (parse time: plan_dataset, input functions, expand; DAG: job creation).
"""

from __future__ import annotations

import argparse
import os
import pstats
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))
SNAKEMAKE = Path(sys.executable).parent / "snakemake"
TARGET_SECONDS = 60.0
RUN = "bench_dag"


def job_stats(output: str) -> dict[str, int]:
    if "Job stats:" not in output:
        return {}
    table = output.split("Job stats:")[-1].split("\n\n")[0]
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^(\w+)\s+(\d+)$", table, re.M)}


def targets(categories: list[str], tables: list[str]) -> list[str]:
    from partsym.datasets.index import category_slug

    return [f"results/{RUN}/{table}_{category_slug(c)}.csv" for c in categories for table in tables]


def available_tables(requested: list[str]) -> list[str]:
    """The requested per-category tables whose rule exists in workflow/rules today."""
    text = "\n".join(p.read_text() for p in (REPO / "workflow" / "rules").glob("*.smk"))
    return [t for t in requested if re.search(rf"^rule {t}(_table)?:", text, re.M)]


def command(workdir: Path, overlay: Path, goals: list[str]) -> list[str]:
    # --configfile takes several values: targets go before it, after '--' nothing else.
    return ["-s", str(REPO / "Snakefile"), "-d", str(workdir), "-n", "--quiet", "rules",
            "--workflow-profile", "none", "--cores", "1", *goals, "--configfile", str(overlay)]


def timed_dry_run(argv: list[str], workdir: Path) -> tuple[float, subprocess.CompletedProcess]:
    start = time.perf_counter()
    result = subprocess.run([str(SNAKEMAKE), *argv], capture_output=True, text=True, cwd=workdir)
    return time.perf_counter() - start, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-category", type=int, default=2000)
    parser.add_argument("--shapes-per-job", type=int, default=None,
                        help="batching.shapes_per_job of the run (default: the config's)")
    parser.add_argument("--tables", default="clouds,patches,icp,annotate,pspsb,psb",
                        help="per-category tables to target (those whose rule exists are used)")
    parser.add_argument("--categories", default=None,
                        help="comma-separated categories to target (default: all configured); "
                             "the dataset still holds every configured category")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--baseline", action="store_true",
                        help="also time the same dry run with a job per shape and stage "
                             "(shapes_per_job 1, detect_shapes_per_job 1) and print the ratio")
    parser.add_argument("--profile", action="store_true", help="also run once under cProfile")
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()

    from partsym.config import load_config

    # The default run: config/config.yaml over the schema's defaults.
    config = load_config(REPO / "config" / "config.yaml")
    categories = list(config.dataset.categories)
    tables = available_tables(args.tables.split(","))
    chosen = args.categories.split(",") if args.categories else categories
    goals = targets(chosen, tables)
    n_shapes = args.per_category * len(categories)

    with tempfile.TemporaryDirectory(prefix="partsym-dag-") as tmp:
        workdir = Path(tmp)
        overlay = workdir / "overlay.yaml"
        settings = {"run": RUN, "dataset": {"per_category": args.per_category}}
        if args.shapes_per_job is not None:
            settings["batching"] = {"shapes_per_job": args.shapes_per_job}
        overlay.write_text(yaml.safe_dump(settings))
        argv = command(workdir, overlay, goals)

        # Parse time alone: a dry run of the dataset index only (one job).
        start = time.perf_counter()
        subprocess.run([str(SNAKEMAKE), *command(workdir, overlay, ["--allowed-rules", "dataset"])],
                       capture_output=True, text=True, cwd=workdir)
        parse_only = time.perf_counter() - start

        times, stats = [], {}
        for _ in range(args.repeats):
            elapsed, result = timed_dry_run(argv, workdir)
            if result.returncode != 0:
                print(result.stdout[-3000:], result.stderr[-3000:], file=sys.stderr)
                return 1
            times.append(elapsed)
            stats = job_stats(result.stdout + result.stderr)

        best = min(times)
        per_job = args.shapes_per_job or config.batching.shapes_per_job
        print(f"bench_dag: {n_shapes} shapes ({len(categories)} categories x {args.per_category}), "
              f"{per_job} shapes per job, "
              f"targets: {', '.join(t + '_*' for t in tables)} tables of {', '.join(chosen)}")
        print(f"bench_dag: {stats.get('total', 0)} jobs: "
              + ", ".join(f"{k} {v}" for k, v in stats.items() if k != "total"))
        print(f"bench_dag: dry run {best:.1f} s (best of {len(times)}: "
              + ", ".join(f"{t:.1f}" for t in times) + f"); startup + parse + 1-job DAG {parse_only:.1f} s")
        print(f"bench_dag: target < {TARGET_SECONDS:.0f} s: {'met' if best < TARGET_SECONDS else 'NOT met'}")

        if args.baseline:
            per_shape = workdir / "per_shape.yaml"
            per_shape.write_text(yaml.safe_dump(dict(settings, batching={
                "shapes_per_job": 1, "detect_shapes_per_job": 1})))  # fmt: skip
            elapsed, result = timed_dry_run(command(workdir, per_shape, goals), workdir)
            if result.returncode != 0:
                print(result.stdout[-3000:], result.stderr[-3000:], file=sys.stderr)
                return 1
            jobs = job_stats(result.stdout + result.stderr).get("total", 0)
            print(f"bench_dag: baseline, a job per shape and stage: {jobs} jobs, dry run "
                  f"{elapsed:.1f} s; batched is {elapsed / best:.1f}x faster")

        if args.profile:
            out = workdir / "dag.prof"
            code = ("import sys; from snakemake.cli import main; sys.argv = ['snakemake'] + sys.argv[1:]; "
                    "main()")
            subprocess.run([sys.executable, "-m", "cProfile", "-o", str(out), "-c", code, *argv],
                           capture_output=True, text=True, cwd=workdir,
                           env=dict(os.environ, PYTHONHASHSEED="0"))
            if not out.exists():
                # Python < 3.12 has no `cProfile -c`: run the entry point as a script.
                script = workdir / "run_snakemake.py"
                script.write_text("import sys\nfrom snakemake.cli import main\nsys.exit(main())\n")
                subprocess.run([sys.executable, "-m", "cProfile", "-o", str(out), str(script), *argv],
                               capture_output=True, text=True, cwd=workdir)
            stats_out = pstats.Stats(str(out))
            print("\nbench_dag: cumulative time (cProfile):")
            stats_out.sort_stats("cumulative").print_stats(args.top)
            print("bench_dag: own time (cProfile):")
            stats_out.sort_stats("tottime").print_stats(args.top)
    return 0 if best < TARGET_SECONDS else 2


if __name__ == "__main__":
    sys.exit(main())
