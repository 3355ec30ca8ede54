"""Snakemake shim: delta_sym of one category (configured, or calibrated on train+val)."""

from partsym.workflow.annotate_jobs import delta_sym_job
from partsym.workflow.logs import log_to_file

snakemake = globals()["snakemake"]
log_to_file(snakemake.log[0])
delta_sym_job(
    snakemake.params.category,
    list(snakemake.params.stores),
    snakemake.output.choice,
    given=snakemake.params.given,
    grid=snakemake.params.grid,
)
