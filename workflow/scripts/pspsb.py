"""Snakemake shim: the PSPSB table of one category (thresholds swept on train+val)."""

from partsym.workflow.bench_jobs import pspsb_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
pspsb_job(
    snakemake.params.category,
    dict(snakemake.params.models),
    list(snakemake.params.calibration),
    list(snakemake.params.test),
    params=dict(snakemake.params.bench),
    table=snakemake.output.table,
    per_shape=snakemake.output.per_shape,
    sweeps=snakemake.output.sweeps,
)
