"""Snakemake shim: the run's report (tables, threshold sweeps, renders, runtimes)."""

from partsym.workflow.bench_jobs import report_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
report_job(
    snakemake.params.out_dir,
    dict(snakemake.params.categories),
    logs=snakemake.params.logs,
    benchmarks=list(snakemake.params.benchmarks),
    params=dict(snakemake.params.settings),
    table1_path=snakemake.output.table1,
    all_categories_path=snakemake.output.all_categories,
)
