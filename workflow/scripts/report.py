"""Snakemake shim: the run's report (tables, threshold sweeps, renders, runtimes)."""

from partsym.workflow.bench_jobs import report_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
# report_job takes each render as (sid, cloud, gt record, {model: detection record}).
categories = {
    category: dict(entry, renders=[(s.sid, s.cloud, s.gt, dict(s.detections))
                                   for s in entry["renders"]])
    for category, entry in snakemake.params.categories.items()
}  # fmt: skip
report_job(
    snakemake.params.out_dir,
    categories,
    logs=snakemake.params.logs,
    benchmarks=list(snakemake.params.benchmarks),
    params=dict(snakemake.params.settings),
)
